"""Goal handling: the goal is kept in odom and re-expressed in the base frame on every pose.

That base-frame goal is the paper's g, the policy's goal input. Goals come from ``goal_pose``
(in the odom frame or the base frame) or from the ``goal`` parameter ([x, y] relative to the
start pose, the first odometry). Pure Python on ``ea_nav_core.frames``; the node calls it under
its state lock and logs what it returns.

Goals in any other frame (``map`` from RViz with SLAM or AMCL, ...) need TF: the goal is kept
in its own frame and :meth:`GoalTracker.refresh` places it again on every control tick, through
the TF tree into odom (so a localisation correction of map -> odom moves it), or into the base
frame when TF connects the goal frame to the base but not to odom. A missing or outdated
transform is a reason to stop, named by the frames. Without TF (``use_tf`` false) such goals
are refused as before.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.frames import base_to_odom, odom_to_base
from ea_nav_core.pose_history import PoseHistory
from ea_nav_ros.input_checks import MAX_GOAL_DISTANCE_M
from ea_nav_ros.tf_tree import TransformError, TransformTree
from msg_adapters.topics import BASE_FRAME, BASE_FRAMES, ODOM_FRAME, TOPIC_ODOM

__all__ = ['GoalError', 'GoalTracker']

Pose = tuple[float, float, float]  # x [m], y [m], yaw [rad] in odom
# a depth frame up to this much older or newer than the odometry held still gets the nearest
# pose (the bridge's 30 Hz odometry: 33 ms apart); beyond it the guard uses the latest pose
POSE_AT_TOLERANCE_NS = 100_000_000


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
        self.goal_frame: str | None = None  # a TF goal's own frame (None: kept in odom)
        self.goal_in_frame: tuple[float, float] | None = None  # [m] in goal_frame
        self.history = PoseHistory()  # stamped poses: the pose a depth frame was taken at

    def pose_at(self, stamp_ns: int, tolerance_ns: int = POSE_AT_TOLERANCE_NS) -> Pose | None:
        """The odometry pose at ``stamp_ns`` (``PoseHistory.at``), None without one."""
        return self.history.at(stamp_ns, tolerance_ns)

    def on_pose(
        self, pose: Pose, odom_frame: str, base_frame: str, param_goal, stamp_ns: int | None = None
    ) -> str | None:
        """A new odometry pose (frames from its header, empty: unchanged; ``stamp_ns``: its
        header stamp, kept in ``history``). Places a pending ``goal`` parameter once the start
        pose is known; returns that goal's log line."""
        self.pose = pose
        if stamp_ns is not None:
            self.history.add(stamp_ns, pose)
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

    def from_goal_pose(
        self,
        frame: str,
        x: float,
        y: float,
        tree: TransformTree | None = None,
        source: str = 'goal_pose',
    ) -> str:
        """A goal at (x, y) [m] in ``frame``; returns the new goal's log line or raises
        :class:`GoalError` (the previous goal stays). With a TF ``tree``, a frame other than
        odom and the base frame that TF connects to either is kept in that frame and placed
        through TF by :meth:`refresh`; a frame TF does not know is refused."""
        how, where, xy = self.placement(frame, x, y, tree, source)
        if how == 'tf':
            self._set_tf_goal(where, xy)
            return (
                f'new goal from {source} in {where}: ({xy[0]:.3f}, {xy[1]:.3f}) m in {where}, '
                'placed through TF every tick'
            )
        return self._set(xy, f'{source} in {where}')

    def placement(
        self,
        frame: str,
        x: float,
        y: float,
        tree: TransformTree | None = None,
        source: str = 'goal_pose',
    ) -> tuple[str, str, tuple[float, float]]:
        """Where :meth:`from_goal_pose` would put the goal, changing nothing: ('tf', frame,
        (x, y) in it) or ('odom', frame, (x, y) in odom); the same :class:`GoalError` when it
        cannot be used (the NavigateToPose server checks a goal with it before it preempts the
        running one)."""
        if not (math.isfinite(x) and math.isfinite(y)):
            raise GoalError(f'{source} rejected: pose.position is not finite ({x}, {y})')
        if math.hypot(x, y) > MAX_GOAL_DISTANCE_M:
            raise GoalError(
                f'{source} rejected: ({x:.6g}, {y:.6g}) is {math.hypot(x, y):.3g} m from the '
                f'origin of {frame!r}, more than {MAX_GOAL_DISTANCE_M:g} m (ea_nav is a local '
                'planner: a unit or frame error?)'
            )
        frame = frame.lstrip('/')
        own = (ODOM_FRAME, self.odom_frame, *BASE_FRAMES, self.base_frame)
        if frame and tree is not None and frame not in own:
            if tree.can_transform(self.odom_frame, frame) or tree.can_transform(
                self.base_frame, frame
            ):
                return 'tf', frame, (float(x), float(y))
        if frame in (ODOM_FRAME, self.odom_frame):
            return 'odom', frame, (float(x), float(y))
        if frame in (*BASE_FRAMES, self.base_frame):
            if self.pose is None:
                raise GoalError(
                    f'{source} rejected: frame {frame!r} is the base frame but no '
                    f'odometry has arrived on {TOPIC_ODOM} to place it in odom'
                )
            odom = base_to_odom((x, y), self.pose)
            return 'odom', frame, (float(odom[0]), float(odom[1]))
        if tree is None:
            how = 'TF is off (use_tf false)'
        else:
            known = ', '.join(sorted(tree.frames)) or 'none'
            how = f'TF connects no frame {frame!r} to them (TF frames known: {known})'
        raise GoalError(
            f'{source} rejected: unknown frame {frame!r}; send it in '
            f'{self.odom_frame!r}, {self.base_frame!r} or a frame TF connects to them; {how}'
        )

    def _set_tf_goal(self, frame: str, xy: tuple[float, float]) -> None:
        self.goal_frame, self.goal_in_frame = frame, (float(xy[0]), float(xy[1]))
        self.goal_odom = self.goal_base = None  # placed by refresh()
        self.reached = False

    def refresh(self, tree: TransformTree, now_ns: int, tolerance_s: float) -> str | None:
        """Place a TF goal again (every tick): into odom, else into the base frame. Returns the
        reason it cannot be placed (the robot stops), None when placed or not a TF goal."""
        if self.goal_frame is None or self.goal_in_frame is None:
            return None
        point = (*self.goal_in_frame, 0.0)
        # a frame on the robot (below the base in TF): placed in the base frame, and into odom
        # by the odometry pose; any other frame (map, ...) goes through TF into odom
        via_base = tree.is_ancestor(self.base_frame, self.goal_frame) or (
            not tree.can_transform(self.odom_frame, self.goal_frame)
            and tree.can_transform(self.base_frame, self.goal_frame)
        )
        try:
            if via_base:
                to_base = tree.lookup(self.base_frame, self.goal_frame, now_ns, tolerance_s)
            else:
                to_odom = tree.lookup(self.odom_frame, self.goal_frame, now_ns, tolerance_s)
        except TransformError as exc:
            return f'goal in {self.goal_frame!r} cannot be placed: {exc}'
        if via_base:
            goal_base = to_base.apply(point)[:2]
            self.goal_base = goal_base.astype(np.float32)
            if self.pose is not None:
                odom = base_to_odom(goal_base, self.pose)
                self.goal_odom = (float(odom[0]), float(odom[1]))
            return None
        odom = to_odom.apply(point)
        self.goal_odom = (float(odom[0]), float(odom[1]))
        self.goal_base = self._to_base(self.goal_odom) if self.pose is not None else None
        return None

    def clear(self) -> None:
        """No goal (an action goal canceled or ended): the robot waits for the next one."""
        self.goal_frame = self.goal_in_frame = None
        self.goal_odom = self.goal_base = None
        self.reached = False

    def forget_pose(self) -> None:
        """After a backwards clock jump: no pose until the next odometry message."""
        self.pose = None
        self.history.clear()

    def _to_base(self, goal_odom) -> np.ndarray:
        return odom_to_base(goal_odom, self.pose).astype(np.float32)

    def _set(self, goal_odom: tuple[float, float], source: str) -> str:
        self.goal_frame = self.goal_in_frame = None  # kept in odom from now on
        self.goal_odom = (float(goal_odom[0]), float(goal_odom[1]))
        self.goal_base = self._to_base(self.goal_odom) if self.pose is not None else None
        self.reached = False
        return (
            f'new goal from {source}: ({self.goal_odom[0]:.3f}, '
            f'{self.goal_odom[1]:.3f}) m in {self.odom_frame}'
        )
