"""Closed-loop episodes: a controller drives a body through a world in-process (no ROS).

Loop per 0.1 s tick: render RGB-D at the true pose, express the goal in the base frame from
odometry (the paper's g, as the node does), ask the controller for (v, w), step the simulator.
An episode ends on arrival (success), on the first collision (failure, counted by CR: the
simulator rejects the colliding move, so carrying on would only measure how it pushes against
the obstacle), or at the step limit (timeout). ``still_ticks`` counts the ticks that command
(almost) no motion while the goal is still far (``is_still``); a timeout that stood still for
half its ticks or more is ``stalled`` (Table 5 counts them).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.frames import base_to_odom, odom_to_base
from ea_nav_core.pointcloud import CameraMount
from ea_nav_core.sim.camera import CameraConfig
from ea_nav_core.sim.simulator import CONTROL_DT_S, Simulator
from ea_nav_core.sim.worlds import World, route_taken

__all__ = [
    'Observation',
    'EpisodeOutcome',
    'run_episode',
    'camera_mount',
    'is_still',
    'step_limit',
]

STILL_SPEED_MPS = 0.02  # |v| below this ...
STILL_TURN_RAD_S = 0.05  # ... and |w| below this: a command that does not move the robot
STILL_GOAL_M = 1.0  # counted only while the goal is farther than this


@dataclass
class Observation:
    rgb: np.ndarray  # (S, S, 3) uint8
    depth_m: np.ndarray  # (S, S) float32, NaN invalid
    goal_base: np.ndarray  # (2,) goal in the base frame from odometry, metres
    stamp_s: float
    odom_pose: tuple[float, float, float]
    sim: Simulator  # privileged access, only the expert may read it


@dataclass
class EpisodeOutcome:
    method: str
    world_kind: str
    world_seed: int
    body: str
    success: bool
    collided: bool
    timeout: bool
    steps: int
    path_length_m: float
    straight_m: float  # start-goal distance, the lower bound used by SPL's shortest path
    shortest_m: float  # the expert planner's path length when known, else straight_m
    route: str | None
    trajectory: np.ndarray  # (N, 2) true base positions, world frame
    risky_xy: list = field(default_factory=list)  # world-frame waypoints flagged risky
    corrections: int = 0  # ticks where the correction changed the plan
    stops: int = 0  # ticks where the plan was risky and no bin was feasible (no forward motion)
    risky_ticks: int = 0  # ticks whose raw plan was flagged risky (with or without correction)
    still_ticks: int = 0  # ticks commanding (almost) no motion with the goal still far (STILL_*)
    guarded_ticks: int = 0  # ticks whose command the depth guard replaced (state 'guarded')
    scan_ticks: int = 0  # ticks spent looking around (state 'scanning')
    final_goal_m: float = math.nan  # distance from the last true position to the goal

    @property
    def stalled(self) -> bool:
        """A timeout that stood still for at least half of its ticks (``still_ticks``)."""
        return self.timeout and self.still_ticks >= 0.5 * self.steps

    def as_row(self) -> dict:
        return {
            'method': self.method,
            'world': self.world_kind,
            'seed': self.world_seed,
            'body': self.body,
            'success': self.success,
            'collided': self.collided,
            'timeout': self.timeout,
            'steps': self.steps,
            'path_length_m': round(self.path_length_m, 3),
            'shortest_m': round(self.shortest_m, 3),
            'route': self.route,
            'corrections': self.corrections,
            'stops': self.stops,
            'risky_ticks': self.risky_ticks,
            'still_ticks': self.still_ticks,
            'guarded_ticks': self.guarded_ticks,
            'scan_ticks': self.scan_ticks,
            'straight_m': round(self.straight_m, 3),
            'final_goal_m': round(self.final_goal_m, 3),
        }


def camera_mount(profile: RobotProfile) -> CameraMount:
    """The simulator's camera: over the front edge of the body (``Simulator`` default)."""
    return CameraMount(
        height_m=profile.camera_height,
        pitch_rad=math.radians(profile.camera_pitch_deg),
        x_m=profile.embodiment.length / 2.0,
    )


def is_still(v: float, w: float, goal_base) -> bool:
    """A command of (almost) no motion while the goal is farther than ``STILL_GOAL_M``: what
    a stalled plan sends (candidate r10's Table 5: 11 of 264 timeouts stood still for half
    their ticks; the others crept or dithered). History-filling ticks at the start count too
    (about 4 of an episode's hundreds)."""
    return (
        abs(v) < STILL_SPEED_MPS
        and abs(w) < STILL_TURN_RAD_S
        and math.hypot(float(goal_base[0]), float(goal_base[1])) > STILL_GOAL_M
    )


def step_limit(world: World, profile: RobotProfile, dt_s: float = CONTROL_DT_S) -> int:
    """2x the straight-line time at top speed plus 10 s of manoeuvring.

    The expert needs 1.1-1.6x the straight-line time in these worlds (detours, acceleration
    limits); a policy that has not arrived by twice that is counted as a timeout.
    """
    d = math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
    return steps_allowed(d, profile.max_linear_speed, dt_s)


def steps_allowed(
    straight_m: float, max_linear_speed: float, dt_s: float = CONTROL_DT_S, factor: float = 1.0
) -> int:
    """``step_limit`` from the start-goal distance and the speed limit; ``factor`` scales the
    whole budget (``evaluate.timeouts.success_by_budget``: what more or less time would give)."""
    return int(factor * (2.0 * straight_m / max_linear_speed + 10.0) / dt_s)


def run_episode(
    world: World,
    profile: RobotProfile,
    controller,
    method: str,
    body_name: str,
    image_size: int = 64,
    max_steps: int | None = None,
    seed: int = 0,
    shortest_m: float | None = None,
) -> EpisodeOutcome:
    sim = Simulator(world, profile, CameraConfig(width=image_size, height=image_size), seed=seed)
    controller.reset()
    limit = max_steps or step_limit(world, profile, sim.dt_s)
    traj = [sim.pose[:2]]
    risky: list = []
    corrections = 0
    stops = 0
    risky_ticks = 0
    still_ticks = 0
    states: dict[str, int] = {}
    collided = arrived = False
    steps = 0
    odom = sim.odometry.as_tuple()
    for steps in range(1, limit + 1):  # noqa: B007 - steps is read after the loop
        rgb, depth = sim.render()
        pose = odom[:3]
        goal = odom_to_base(world.goal, pose).astype(np.float32)
        obs = Observation(rgb, depth, goal, sim.time_s, pose, sim)
        v, w = controller.act(obs)
        if is_still(v, w, goal):
            still_ticks += 1
        decision = getattr(controller, 'last_decision', None)
        if decision is not None:
            state = str(decision.state)
            states[state] = states.get(state, 0) + 1
        plan = getattr(controller, 'last_plan', None)
        if plan is not None and plan.risky:
            risky_ticks += 1
            wp = np.asarray(getattr(plan, 'raw_waypoints', plan.waypoints), np.float64)
            risky.append(base_to_odom(wp, sim.pose))
            if getattr(plan, 'correction_deg', None):
                corrections += 1
            if getattr(plan, 'stopped', False):
                stops += 1
        result = sim.step(v, w)
        odom = result.odom
        traj.append(sim.pose[:2])
        if result.collided:
            collided = True
            break
        if result.arrived:
            arrived = True
            break
    traj = np.asarray(traj, np.float64)
    length = float(np.sum(np.hypot(*np.diff(traj, axis=0).T))) if len(traj) > 1 else 0.0
    straight = math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
    return EpisodeOutcome(
        method=method,
        world_kind=world.kind,
        world_seed=world.seed,
        body=body_name,
        success=arrived and not collided,
        collided=collided,
        timeout=not arrived and not collided,
        steps=steps,
        path_length_m=length,
        straight_m=straight,
        shortest_m=shortest_m if shortest_m else straight,
        route=route_taken(world, traj) if world.routes else None,
        trajectory=traj,
        risky_xy=risky,
        corrections=corrections,
        stops=stops,
        risky_ticks=risky_ticks,
        still_ticks=still_ticks,
        guarded_ticks=states.get('guarded', 0),
        scan_ticks=states.get('scanning', 0),
        final_goal_m=math.hypot(world.goal[0] - traj[-1, 0], world.goal[1] - traj[-1, 1]),
    )
