"""A depth-only reactive baseline (no learning, no map): steer to the goal, shy away from depth.

Each tick the current depth image is back-projected to the base frame with the camera mount;
points whose height lies in (P_max, H] of the body are obstacles (the same rule as docs/DESIGN.md's
``obstacle_points``). Among a fan of candidate headings (-60..60 degrees) it picks the one that
minimises the angle to the goal plus a penalty for candidates whose straight corridor (body
width + margin) reaches an obstacle within the look-ahead, and drives at a speed that shrinks
with the free distance along it. It only sees what the camera sees now, so it has no memory of
obstacles that leave the field of view: this is the baseline the learned policy should beat.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.frames import wrap_angle
from ea_nav_core.pointcloud import CameraMount, camera_to_base, depth_to_points

__all__ = ['ReactiveController']


class ReactiveController:
    name = 'reactive'

    def __init__(
        self,
        profile: RobotProfile,
        K: np.ndarray,
        mount: CameraMount,
        lookahead_m: float = 1.5,
        margin_m: float = 0.08,
        stop_m: float = 0.25,
    ):
        self.profile = profile
        self.K = np.asarray(K, np.float64)
        self.mount = mount
        self.lookahead_m = lookahead_m
        self.margin_m = margin_m
        self.stop_m = stop_m
        self._headings = np.deg2rad(np.arange(-60.0, 61.0, 10.0))

    def reset(self) -> None:
        """Stateless: nothing to forget between episodes."""

    def free_distance(self, obstacles_xy: np.ndarray, heading: float) -> float:
        """Distance (m) along a straight corridor at ``heading`` before an obstacle point."""
        if len(obstacles_xy) == 0:
            return self.lookahead_m
        e = self.profile.embodiment
        c, s = math.cos(heading), math.sin(heading)
        along = obstacles_xy[:, 0] * c + obstacles_xy[:, 1] * s
        across = -obstacles_xy[:, 0] * s + obstacles_xy[:, 1] * c
        half_w = e.width / 2.0 + self.margin_m
        front = e.length / 2.0
        blocking = (np.abs(across) <= half_w) & (along > 0.0)
        if not blocking.any():
            return self.lookahead_m
        return float(max(0.0, min(self.lookahead_m, along[blocking].min() - front)))

    def act(self, obs) -> tuple[float, float]:
        """(v m/s, w rad/s) from ``obs.depth_m`` and ``obs.goal_base`` only."""
        e = self.profile.embodiment
        goal_base = obs.goal_base
        pts = camera_to_base(
            depth_to_points(obs.depth_m, self.K, stride=2, max_depth_m=4.0), self.mount
        )
        obst = pts[(pts[:, 2] > e.max_traversable_height) & (pts[:, 2] <= e.height), :2]
        goal_heading = math.atan2(goal_base[1], goal_base[0])
        goal_dist = float(np.hypot(*goal_base))
        best, best_cost, best_free = 0.0, math.inf, 0.0
        for h in self._headings:
            free = self.free_distance(obst, h)
            reach = min(goal_dist, self.lookahead_m)
            blocked = max(0.0, reach - free)
            cost = abs(wrap_angle(h - goal_heading)) + 4.0 * blocked / self.lookahead_m
            if free < self.stop_m:
                cost += 10.0
            if cost < best_cost:
                best, best_cost, best_free = h, cost, free
        if abs(goal_heading) > math.radians(70):  # goal outside the camera: turn in place
            best, best_free = goal_heading, 0.0
        v_max, w_max = self.profile.max_linear_speed, self.profile.max_angular_speed
        w = float(np.clip(2.0 * best, -w_max, w_max))
        v = v_max * min(1.0, best_free / self.lookahead_m) * max(0.0, math.cos(best))
        if best_free < self.stop_m:
            v = 0.0
        return float(v), w
