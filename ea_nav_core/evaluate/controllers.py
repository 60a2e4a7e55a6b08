"""Controllers the closed-loop evaluation compares, behind one ``reset()`` / ``act(obs)`` face.

- ``PolicyController``: the learned EA-Nav policy (with or without Risk-Aware Correction),
  through ``ea_nav_core.control``, the same decisions the ROS node takes.
- ``ExpertController``: the simulator's privileged planner + tracker (true map, true pose);
  the upper bound.
- ``ReactiveController`` (``reactive.py``): the depth-only baseline.
"""

from __future__ import annotations

import numpy as np

from ea_nav_core.control import (
    DEFAULT_CORRECTION_MIN_CLEARANCE_M,
    DEFAULT_GOAL_CAPTURE_RADIUS_M,
    DEFAULT_GOAL_TOLERANCE_M,
    DEFAULT_RISK_SPEED_FLOOR,
    DEFAULT_SPEED_LOOKAHEAD_STEPS,
    ControlDecision,
    ControlSettings,
    plan_and_decide,
)
from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.evaluate.reactive import ReactiveController
from ea_nav_core.heading_scan import DEFAULT_SCAN_ACCEPT_SCORE, HeadingScan, StallSettings
from ea_nav_core.sim.expert import Expert

__all__ = [
    'PolicyController',
    'ExpertController',
    'ReactiveController',
    'path_length_m',
    'simulated_camera',
    'simulated_depth_guard',
]


def path_length_m(path_xy) -> float:
    p = np.asarray(path_xy, np.float64)
    return float(np.sum(np.hypot(*np.diff(p, axis=0).T))) if len(p) > 1 else 0.0


def simulated_camera(profile: RobotProfile, image_size: int):
    """(K, mount) of the simulator's square ``image_size`` camera on ``profile``: the
    intrinsics of ``sim.camera``, the mount of ``closed_loop.camera_mount``."""
    from ea_nav_core.evaluate.closed_loop import camera_mount
    from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix

    K = intrinsics_matrix(CameraConfig(width=image_size, height=image_size))
    return K, camera_mount(profile)


def simulated_depth_guard(profile: RobotProfile, image_size: int, margin_m: float | None = None):
    """The node's depth guard (``ea_nav_core.safety``) on the simulator's camera; ``margin_m``:
    its clearance (the node's ``depth_guard_margin``), None: the default."""
    from ea_nav_core.safety import DepthGuard, guard_config

    K, mount = simulated_camera(profile, image_size)
    changes = {} if margin_m is None else {'margin_m': float(margin_m)}
    return DepthGuard(profile.embodiment, K, mount, guard_config(profile, **changes))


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
    """The policy as the robot runs it: each tick is ``ea_nav_core.control.plan_and_decide``,
    the decisions ``ea_nav_ros.decision`` takes for the node (hold still while the frame history
    fills, zero at the goal, no forward motion when no correction is feasible, one clamp to the
    limits).

    ``last_plan``: the tick's ``Plan`` (None when none was made, e.g. at the goal), for the
    plots; ``last_decision``: its ``ControlDecision``. The observations are simulated, so they
    are never stale; the goal tolerance is the simulator's arrival radius by default.
    ``correction_mode='stop_only'``: risky plans always stop and turn in place, never rotated
    (``Policy.step``'s ablation mode; with ``use_correction`` on).
    """

    def __init__(
        self,
        policy,
        profile: RobotProfile,
        use_correction: bool,
        name: str,
        *,
        goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M,
        correction_mode: str = 'full',
        goal_capture_radius_m: float = DEFAULT_GOAL_CAPTURE_RADIUS_M,
        correction_min_clearance_m: float | None = DEFAULT_CORRECTION_MIN_CLEARANCE_M,
        risk_speed_floor: float | None = DEFAULT_RISK_SPEED_FLOOR,
        speed_lookahead_steps: int = DEFAULT_SPEED_LOOKAHEAD_STEPS,
        guard=None,
        start_scan: bool = False,
        scan_goal_margin: float = 0.0,
        scan_accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE,
        stall_rescan: StallSettings | None = None,
    ):
        self.policy = policy
        self.profile = profile
        self.use_correction = use_correction
        self.name = name
        self.settings = ControlSettings(
            max_linear_speed=profile.max_linear_speed,
            max_angular_speed=profile.max_angular_speed,
            use_correction=use_correction,
            goal_tolerance_m=goal_tolerance_m,
            correction_mode=correction_mode,
            goal_capture_radius_m=goal_capture_radius_m,
            correction_min_clearance_m=correction_min_clearance_m,
            risk_speed_floor=risk_speed_floor,
            speed_lookahead_steps=speed_lookahead_steps,
        )
        self.guard = guard  # an ``ea_nav_core.safety.DepthGuard`` or None
        self.scan = None
        if start_scan:
            self.scan = HeadingScan.for_limits(
                profile.max_angular_speed,
                goal_margin=scan_goal_margin,
                accept_score=scan_accept_score,
                stall=stall_rescan,
            )
        self.last_plan = None
        self.last_decision: ControlDecision | None = None

    def reset(self) -> None:
        self.policy.reset()
        if self.guard is not None:
            self.guard.reset()
        if self.scan is not None:
            self.scan.reset()
        self.last_plan = None
        self.last_decision = None

    def act(self, obs) -> tuple[float, float]:
        def step(**kwargs):
            return self.policy.step(
                obs.rgb, obs.depth_m, obs.goal_base, self.profile.embodiment, obs.stamp_s, **kwargs
            )

        decision, plan = plan_and_decide(
            step,
            obs.goal_base,
            [],
            self.settings,
            scan=self.scan,
            yaw=obs.odom_pose[2],
            reset_history=self.policy.reset,
            xy=obs.odom_pose[:2],
        )
        if self.guard is not None:
            decision = self.guard.apply(decision, obs.depth_m, obs.odom_pose, obs.stamp_s)
        self.last_plan = plan
        self.last_decision = decision
        return decision.cmd
