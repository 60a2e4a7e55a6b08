"""Goal handling: the goal is kept in odom and re-expressed in the base frame on every pose.

That base-frame goal is the paper's g, the policy's goal input. Goals come from ``goal_pose``
(in the odom frame or the base frame) or from the ``goal`` parameter ([x, y] relative to the
start pose, the first odometry). Pure Python on ``ea_nav_core.frames``; the node calls it under
its state lock and logs what it returns.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.frames import base_to_odom, odom_to_base
from msg_adapters.topics import BASE_FRAME, BASE_FRAMES, ODOM_FRAME, TOPIC_ODOM

__all__ = ['GoalError', 'GoalTracker']

Pose = tuple[float, float, float]  # x [m], y [m], yaw [rad] in odom


class GoalError(ValueError):
    """A goal_pose that cannot be used; the message says why and what to send instead."""


class GoalTracker:
    """The robot's pose and goal in odom, and the goal in the base frame (``goal_base``)."""

    def __init__(self, param_goal_pending: bool = False) -> None:
        self.pose: Pose | None = None  # latest odometry pose
        self.start_pose: Pose | None = None  # first odometry pose (the ``goal`` parameter's)
        self.odom_frame = ODOM_FRAME  # from the odometry header
        self.base_frame = BASE_FRAME  # from the odometry child_frame_id
        self.goal_odom: tuple[float, float] | None = None
        self.goal_base: np.ndarray | None = None  # (2,) float32 [m], the policy's goal
        self.reached = False  # set by the control tick, cleared by a new goal
        self._param_goal_pending = param_goal_pending

    def on_pose(self, pose: Pose, odom_frame: str, base_frame: str, param_goal) -> str | None:
        """A new odometry pose (frames from its header, empty: unchanged). Places a pending
        ``goal`` parameter once the start pose is known; returns that goal's log line."""
        self.pose = pose
        self.odom_frame = odom_frame or self.odom_frame
        self.base_frame = base_frame or self.base_frame
        if self.start_pose is None:
            self.start_pose = pose
        placed = self._place_param_goal(param_goal)
        if self.goal_odom is not None:
            self.goal_base = self._to_base(self.goal_odom)
        return placed

    def request_param_goal(self, param_goal) -> str | None:
        """The ``goal`` parameter was set: place ``param_goal`` ([x, y] m relative to the start
        pose) now, or at the first pose; returns the new goal's log line when placed now."""
        self._param_goal_pending = True
        return self._place_param_goal(param_goal)

    def _place_param_goal(self, param_goal) -> str | None:
        if not self._param_goal_pending or param_goal is None or self.start_pose is None:
            return None
        self._param_goal_pending = False
        odom = base_to_odom(param_goal, self.start_pose)
        return self._set((float(odom[0]), float(odom[1])), 'parameter goal')

    def from_goal_pose(self, frame: str, x: float, y: float) -> str:
        """A goal_pose at (x, y) [m] in ``frame``; returns the new goal's log line or raises
        :class:`GoalError` (the previous goal stays)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GoalError(f'goal_pose rejected: pose.position is not finite ({x}, {y})')
        if frame in (ODOM_FRAME, self.odom_frame):
            return self._set((x, y), f'goal_pose in {frame}')
        if frame in (*BASE_FRAMES, self.base_frame):
            if self.pose is None:
                raise GoalError(
                    f'goal_pose rejected: frame {frame!r} is the base frame but no '
                    f'odometry has arrived on {TOPIC_ODOM} to place it in odom'
                )
            odom = base_to_odom((x, y), self.pose)
            return self._set((float(odom[0]), float(odom[1])), f'goal_pose in {frame}')
        raise GoalError(
            f'goal_pose rejected: unknown frame {frame!r}; send it in '
            f'{self.odom_frame!r} or {self.base_frame!r} (no TF lookup here)'
        )

    def forget_pose(self) -> None:
        """After a backwards clock jump: no pose until the next odometry message."""
        self.pose = None

    def _to_base(self, goal_odom) -> np.ndarray:
        return odom_to_base(goal_odom, self.pose).astype(np.float32)

    def _set(self, goal_odom: tuple[float, float], source: str) -> str:
        self.goal_odom = (float(goal_odom[0]), float(goal_odom[1]))
        self.goal_base = self._to_base(self.goal_odom) if self.pose is not None else None
        self.reached = False
        return (
            f'new goal from {source}: ({self.goal_odom[0]:.3f}, '
            f'{self.goal_odom[1]:.3f}) m in {self.odom_frame}'
        )
