"""The ea_nav node's input callbacks (a mixin of ``ea_nav_ros.node.EANavNode``).

Images arrive on the executor and are handed to the decoder thread (``ea_nav_ros.decoding``);
:meth:`_on_image` decodes, checks (``ea_nav_ros.input_checks``) and stores them for pairing.
Camera info, odometry and ``goal_pose`` are handled on the executor. Every callback touches the
node's shared state only under ``self._lock`` (the node's docstring, "Threads"), and a message
that cannot be used is counted malformed with a WARN naming its topic and field.
"""

from __future__ import annotations

import math
import time

from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from sensor_msgs.msg import CameraInfo

from ea_nav_ros.goal import GoalError
from ea_nav_ros.input_checks import MAX_INPUT_PIXELS, clean_depth, future_stamp_problem
from ea_nav_ros.sync import Frame
from msg_adapters import (
    camera_info_to_intrinsics,
    image_to_depth,
    image_to_rgb,
    odometry_to_pose2d,
    stamp_to_ns,
    topics,
)

__all__ = ['InputCallbacks']


class InputCallbacks:
    """RGB, depth, camera info, odometry and goal_pose callbacks of the node."""

    def _note_time_locked(self) -> int:
        """The node clock now [ns], read under the lock (see inputs.TIME_JUMP_MIN_S); a jump
        back (a bag loop) resets the history, the RGB/depth pairs and the odometry."""
        now_ns = self.get_clock().now().nanoseconds
        jump_s = self._clock_watch.note(now_ns)
        if jump_s is not None:
            self._time_jump_note = (
                f'clock jumped back {jump_s:.3f} s (bag loop?): policy history, '
                'RGB/depth sync and odometry reset'
            )
            self._pairer.reset()
            self._goal.forget_pose()
            self._inputs.forget_stamps()
            self._odom_guard.reset()
            if not self._wall_watchdog:
                self._watchdog.reset()  # its readings were on the clock that jumped
            self._reset_policy = True  # done by the tick thread, never during a step
            self.get_logger().warn(self._time_jump_note)
        return now_ns

    def _malformed(self, topic: str, exc: Exception) -> None:
        with self._lock:
            warning = self._inputs.malformed(topic, exc, time.monotonic())
        if warning is not None:
            self.get_logger().warn(warning)

    def _on_image(self, msg, topic: str, decode, add, arrival_ns: int) -> None:
        """Decode (on the decoder thread), check and store one image (module docstring)."""
        try:
            data = decode(msg, max_pixels=MAX_INPUT_PIXELS)  # refused from the header if larger
            stamp = stamp_to_ns(msg.header.stamp)
            if data.ndim == 2:  # depth
                problem = clean_depth(data)
                if problem is not None:
                    raise ValueError(problem)
        except Exception as exc:  # AdapterError; anything else must not kill the node either
            self._malformed(topic, exc)
            return
        frame = Frame(stamp, arrival_ns, data)
        with self._lock:
            now_ns = self._note_time_locked()
            problem = future_stamp_problem(stamp, now_ns, self._settings.sensor_timeout)
            if problem is None:
                add(frame)  # the pairer itself never lets an older frame replace a newer pair
                in_order = self._inputs.in_order(topic, stamp, self._settings.sensor_timeout)
                self._inputs.good(topic, stamp if in_order else None)
        if problem is not None:  # kept out of the pairer: it would block every later pair
            self._malformed(topic, ValueError(problem))

    def _on_rgb(self, msg) -> None:
        with self._lock:  # the tick's mount check reads it under the lock
            self._camera_frame = msg.header.frame_id or self._camera_frame
        self._decoder.submit(self._inputs.rgb_topic, msg, time.monotonic_ns())

    def _on_depth(self, msg) -> None:
        self._decoder.submit(topics.TOPIC_DEPTH, msg, time.monotonic_ns())

    def _decode_image(self, topic: str, msg, arrival_ns: int) -> None:
        """The decoder thread's handler (ea_nav_ros.decoding)."""
        if topic == topics.TOPIC_DEPTH:
            self._on_image(msg, topic, image_to_depth, self._pairer.add_depth, arrival_ns)
        else:
            self._on_image(msg, topic, image_to_rgb, self._add_rgb, arrival_ns)

    def _add_rgb(self, frame: Frame) -> None:
        """Store an RGB frame for pairing and, while a goal is being driven to, hand it to the
        policy's off-tick encoder (``Policy.submit_frame``, inference:=fast; it returns at once;
        without a goal no tick plans, so nothing is encoded). Called under ``self._lock``."""
        self._pairer.add_rgb(frame)
        submit = getattr(self._policy, 'submit_frame', None)
        if submit is not None and self._goal.goal_base is not None and not self._goal.reached:
            submit(frame.data, frame.stamp_ns * 1e-9)  # the stamp the tick passes to step

    def wait_decoded(self, timeout_s: float = 1.0) -> bool:
        """Wait (bounded) until every image handed to the decoder thread is decoded and stored;
        for callers that drive the callbacks themselves (benchmarks)."""
        deadline = time.monotonic() + timeout_s
        while not self._decoder.idle():
            if time.monotonic() > deadline:
                return False
            time.sleep(0.0005)
        return True

    def _image_dropped(self, topic: str) -> None:
        """A newer image replaced this topic's pending one before it was decoded."""
        with self._lock:
            self._inputs[topic].received += 1

    def _on_camera_info(self, msg: CameraInfo) -> None:
        try:
            intrinsics = camera_info_to_intrinsics(msg)
            stamp = stamp_to_ns(msg.header.stamp)
        except Exception as exc:
            self._malformed(topics.TOPIC_CAMERA_INFO, exc)
            return
        with self._lock:
            self._intrinsics = intrinsics
            self._camera_info_size = (int(msg.width), int(msg.height))
            self._inputs.good(topics.TOPIC_CAMERA_INFO, stamp)

    def _on_odometry(self, msg: Odometry) -> None:
        try:
            pose = tuple(float(v) for v in odometry_to_pose2d(msg))
            if not all(math.isfinite(v) for v in pose):
                raise ValueError(f'pose.pose must be finite, got (x, y, yaw) = {pose}')
            stamp = stamp_to_ns(msg.header.stamp)
        except Exception as exc:
            self._malformed(topics.TOPIC_ODOM, exc)
            return
        with self._lock:
            now_ns = self._note_time_locked()
            if not self._inputs.in_order(topics.TOPIC_ODOM, stamp, self._settings.sensor_timeout):
                self._inputs[topics.TOPIC_ODOM].received += 1  # overtaken by a newer message: drop
                return
            problem = future_stamp_problem(stamp, now_ns, self._settings.sensor_timeout)
            restarted = False
            if problem is None:
                problem, restarted = self._odom_guard.check(pose[0], pose[1], stamp)
            if restarted:
                self._goal.forget_pose()
            if problem is None:
                placed = self._goal.on_pose(
                    pose, msg.header.frame_id, msg.child_frame_id, self._settings.goal, stamp
                )
                self._new_goal_locked(placed)
                self._inputs.good(topics.TOPIC_ODOM, stamp)
        if problem is not None:
            self._malformed(topics.TOPIC_ODOM, ValueError(problem))
        elif restarted:
            self.get_logger().warn(
                f'odometry restarted at ({pose[0]:.3f}, {pose[1]:.3f}) m: accepted after it '
                'stayed consistent; the goal stays where it was in odom'
            )

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        frame = msg.header.frame_id
        x, y = float(msg.pose.position.x), float(msg.pose.position.y)
        with self._lock:
            self._inputs[topics.TOPIC_GOAL].received += 1
            try:
                line = self._goal.from_goal_pose(frame, x, y, self._goal_tf_tree())
                self._new_goal_locked(line)
            except GoalError as exc:
                reason = str(exc)
                self._inputs[topics.TOPIC_GOAL].malformed += 1
            else:
                reason = None
        if reason is not None:
            self.get_logger().warn(f'{reason}; keeping the previous goal')
        elif self._action is not None:
            self._action.superseded(self._robot.goal_topic)

    def _new_goal_locked(self, log_line: str | None) -> None:
        """A goal was set (``log_line`` not None): the policy starts afresh on the next tick."""
        if log_line is not None:
            self._reset_policy = True
            self._new_scan = True  # look around before driving to it (start_scan)
            self.get_logger().info(log_line)
