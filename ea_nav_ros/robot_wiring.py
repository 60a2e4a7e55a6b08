"""The ea_nav node's robot wiring (a mixin of ``ea_nav_ros.node.EANavNode``).

TF (``/tf`` and ``/tf_static`` into the node's own ``TransformTree``: goals in any connected
frame, the camera mount check) and the NavigateToPose action server, all switched by the
parameters of ``ea_nav_ros.robot_params``.
"""

from __future__ import annotations

from geometry_msgs.msg import PoseStamped
from rclpy.callback_groups import ReentrantCallbackGroup

from ea_nav_ros.params import NodeSettings
from ea_nav_ros.tf import MountCheck, TfListener, trained_mount
from ea_nav_ros.tf_tree import TransformTree
from msg_adapters import topics

__all__ = ['RobotWiring', 'checkpoint_metadata']


def checkpoint_metadata(path: str) -> dict:
    """The checkpoint's metadata strings (its header only), {} when it cannot be read (a
    policy passed in by a test, a path that is not a checkpoint)."""
    from ea_nav_core.model.checkpoint import read_metadata

    try:
        return dict(read_metadata(path))
    except Exception:  # any unreadable file: no recorded mount
        return {}


class RobotWiring:
    """TF buffer, mount check and the NavigateToPose server of the node."""

    def _wire_robot(self, settings: NodeSettings) -> None:
        """TF buffer, camera mount check and the NavigateToPose server (robot_params)."""
        from ea_nav_core.embodiment import robot_profile

        self._tf_tree = TransformTree()
        self._tf_listener = None
        self._camera_frame = topics.COLOR_FRAME  # then the RGB header's frame_id
        trained = trained_mount(
            checkpoint_metadata(settings.checkpoint), robot_profile(settings.robot)
        )
        self._mount = MountCheck(**trained)
        if self._robot.use_tf:
            self._tf_listener = TfListener(self, self._tf_tree, self._lock)
        self._action = None
        if self._robot.action_name:
            from ea_nav_ros.navigate_action import NavigateToPoseServer

            self._action = NavigateToPoseServer(
                self,
                self._robot.action_name,
                set_goal=self._action_set_goal,
                check_goal=self._action_check_goal,
                clear_goal=self.clear_goal,
                abort_timeout_s=self._robot.action_abort_timeout,
                max_linear_speed=lambda: self._settings.max_linear_speed,
                callback_group=ReentrantCallbackGroup(),
            )

    def _action_set_goal(self, pose: PoseStamped) -> str:
        """The NavigateToPose goal becomes the node's goal; GoalError (a ValueError) if not."""
        x, y = float(pose.pose.position.x), float(pose.pose.position.y)
        with self._lock:
            line = self._goal.from_goal_pose(
                pose.header.frame_id, x, y, self._goal_tf_tree(), source='NavigateToPose'
            )
            self._new_goal_locked(line)
        return line

    def _action_check_goal(self, pose: PoseStamped) -> None:
        """GoalError (a ValueError) if ``_action_set_goal`` would refuse ``pose`` now."""
        x, y = float(pose.pose.position.x), float(pose.pose.position.y)
        with self._lock:
            self._goal.placement(
                pose.header.frame_id, x, y, self._goal_tf_tree(), source='NavigateToPose'
            )

    def _goal_tf_tree(self) -> TransformTree | None:
        """The TF tree goals in other frames are placed with; None with use_tf false."""
        return self._tf_tree if self._tf_listener is not None else None

    def clear_goal(self) -> None:
        """Drop the goal (action cancel, end): the next tick publishes zero."""
        with self._lock:
            self._goal.clear()

    def _check_mount_locked(self) -> str | None:
        """Every 10th tick: the camera mount from TF, else from the mount parameters
        (``camera_height``, ...), against the trained one (a line to log when the verdict
        changed)."""
        if self.tick_count % 10 != 0:
            return None
        tree = self._tf_tree if self._tf_listener is not None and len(self._tf_tree) else None
        if tree is None and self._robot.camera_mount is None:
            return None
        base, camera = self._goal.base_frame, self._camera_frame
        return self._mount.check(tree, base, camera, self._robot.camera_mount)
