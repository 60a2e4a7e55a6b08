"""Controllers the closed-loop evaluation compares, behind one ``reset()`` / ``act(obs)`` face.

- ``PolicyController``: the learned EA-Nav policy (with or without Risk-Aware Correction).
- ``ExpertController``: the simulator's privileged planner + tracker (true map, true pose);
  the upper bound.
- ``ReactiveController`` (``reactive.py``): the depth-only baseline.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.evaluate.reactive import ReactiveController
from ea_nav_core.sim.expert import Expert

__all__ = ['PolicyController', 'ExpertController', 'ReactiveController', 'path_length_m']


def path_length_m(path_xy) -> float:
    p = np.asarray(path_xy, np.float64)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0


class ExpertController:
    name = 'expert'

    def __init__(self, world, profile: RobotProfile, expert: Expert | None = None):
        self.world, self.profile = world, profile
        self.expert = expert if expert is not None else Expert(world, profile)

    def reset(self) -> None:
        self.expert = Expert(self.world, self.profile)

    def act(self, obs) -> tuple[float, float]:
        sim = obs.sim
        return self.expert.act(sim.x, sim.y, sim.yaw, sim.v, sim.w)


class PolicyController:
    """Calls ``Policy.step`` each tick; keeps the last ``Plan`` for the plots."""

    def __init__(self, policy, profile: RobotProfile, use_correction: bool, name: str):
        self.policy = policy
        self.profile = profile
        self.use_correction = use_correction
        self.name = name
        self.last_plan = None

    def reset(self) -> None:
        self.policy.reset()
        self.last_plan = None

    def act(self, obs) -> tuple[float, float]:
        plan = self.policy.step(
            obs.rgb,
            obs.depth_m,
            obs.goal_base,
            self.profile.embodiment,
            obs.stamp_s,
            use_correction=self.use_correction,
            max_linear_speed=self.profile.max_linear_speed,
            max_angular_speed=self.profile.max_angular_speed,
        )
        self.last_plan = plan
        v, w = plan.cmd
        if not (math.isfinite(v) and math.isfinite(w)):
            return 0.0, 0.0
        return float(v), float(w)
