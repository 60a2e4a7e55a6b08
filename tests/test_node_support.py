"""Helpers for the node tests: a ROS context per test and a fake robot driver node.

The driver is what a TurtleBot's bring-up would be: it publishes RGB, depth, camera info and
odometry with sensor-data QoS, a goal on goal_pose, and listens to cmd_vel and /diagnostics.
Everything is real rclpy over Fast DDS on loopback; only the test's own domain id differs.
"""

from __future__ import annotations

import contextlib
import os
import threading
import time

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from ea_nav_ros.qos import QUIET_PUB, QUIET_SUB
from ea_nav_ros.spinning import SpinThread, wait_until
from msg_adapters import (
    depth_to_image,
    intrinsics_to_camera_info,
    odometry,
    rgb_to_compressed,
    rgb_to_image,
)

os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')

IMAGE_SIZE = 64
K = np.array([[48.0, 0.0, 32.0], [0.0, 48.0, 32.0], [0.0, 0.0, 1.0]])


@contextlib.contextmanager
def ros_session(domain_id: int, threads: int = 4, closers: list | None = None):
    """A fresh rclpy context on ``domain_id`` and a spinning MultiThreadedExecutor.

    ``closers``: callables run once the executor has stopped and before the nodes are destroyed
    (an action client's ``destroy``: ``Node.destroy_node`` leaves action clients alone)."""
    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    executor = MultiThreadedExecutor(num_threads=threads, context=context)
    spinner = SpinThread(executor)
    try:
        yield context, executor, spinner.start
    finally:
        nodes = list(executor.get_nodes())
        for node in nodes:
            if hasattr(node, 'stop'):
                node.stop()  # no tick may publish into the context being shut down
        spinner.close()  # the spin loop ends, then the executor (and its dispatched callbacks)
        for close in closers or ():
            close()
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def make_untrained_checkpoint(directory) -> str:
    """A seeded untrained tiny checkpoint: its commands are non-zero whatever the scene, so
    the plumbing tests do not depend on what the shipped (trained) checkpoint has learnt."""
    from pathlib import Path

    from ea_nav_core.checkpoints.make_untrained import make_untrained

    return str(make_untrained(Path(directory) / 'untrained_tiny.safetensors'))


def wait_for(predicate, timeout_s: float, poll_s: float = 0.01) -> bool:
    return wait_until(predicate, timeout_s, poll_s)


def scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A seeded 64 x 64 RGB frame and a depth map of a wall 2 m ahead [m]."""
    rng = np.random.default_rng(seed)
    rgb = rng.integers(0, 255, size=(IMAGE_SIZE, IMAGE_SIZE, 3), dtype=np.uint8)
    depth = np.full((IMAGE_SIZE, IMAGE_SIZE), 2.0, dtype=np.float32)
    return rgb, depth


class RobotDriver:
    """A robot bring-up stand-in: sensor publishers, cmd_vel and diagnostics listeners."""

    def __init__(
        self,
        context: Context,
        *,
        stamped: bool = False,
        compressed: bool = False,
        name: str = 'fake_robot',
    ):
        self.node = Node(name, context=context)
        # no QoS event handlers: with them rclpy's MultiThreadedExecutor spins (ea_nav_ros.qos)
        quiet_pub = QUIET_PUB['event_callbacks']
        quiet_sub = QUIET_SUB['event_callbacks']

        def pub(msg_type, topic, qos=qos_profile_sensor_data):
            return self.node.create_publisher(msg_type, topic, qos, event_callbacks=quiet_pub)

        self.compressed = compressed
        if compressed:
            self.rgb_pub = pub(CompressedImage, 'camera/color/image_raw/compressed')
        else:
            self.rgb_pub = pub(Image, 'camera/color/image_raw')
        self.depth_pub = pub(Image, 'camera/depth/image_rect_raw')
        self.info_pub = pub(CameraInfo, 'camera/color/camera_info')
        self.odom_pub = pub(Odometry, 'odom')
        self.goal_pub = pub(PoseStamped, 'goal_pose', 10)
        self._lock = threading.Lock()
        self.commands: list[tuple[float, float, float]] = []  # (monotonic s, v, w)
        self.stamped_frames: list[str] = []
        self.diagnostics: list[tuple[float, int, str, dict]] = []  # (s, level, message, values)
        self.node.create_subscription(
            TwistStamped if stamped else Twist,
            'cmd_vel',
            self._on_cmd,
            10,
            event_callbacks=quiet_sub,
        )
        self.node.create_subscription(
            DiagnosticArray, '/diagnostics', self._on_diag, 50, event_callbacks=quiet_sub
        )
        self.rgb, self.depth = scene()
        self.pose = (0.0, 0.0, 0.0)

    def _on_cmd(self, msg) -> None:
        twist = getattr(msg, 'twist', msg)
        with self._lock:
            if hasattr(msg, 'header'):
                self.stamped_frames.append(msg.header.frame_id)
            self.commands.append((time.monotonic(), twist.linear.x, twist.angular.z))

    def _on_diag(self, msg: DiagnosticArray) -> None:
        with self._lock:
            for status in msg.status:
                values = {kv.key: kv.value for kv in status.values}
                self.diagnostics.append(
                    (time.monotonic(), status.level[0], status.message, values)
                )

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def publish(
        self,
        *,
        rgb: bool = True,
        depth: bool = True,
        odom: bool = True,
        stamp_ns: int | None = None,
    ) -> None:
        stamp = self.now_ns() if stamp_ns is None else stamp_ns
        if rgb:
            frame = 'camera_color_optical_frame'
            self.rgb_pub.publish(
                rgb_to_compressed(self.rgb, stamp, frame)
                if self.compressed
                else rgb_to_image(self.rgb, stamp, frame)
            )
            self.info_pub.publish(
                intrinsics_to_camera_info(
                    K, IMAGE_SIZE, IMAGE_SIZE, stamp, 'camera_color_optical_frame'
                )
            )
        if depth:
            self.depth_pub.publish(depth_to_image(self.depth, stamp, 'camera_depth_optical_frame'))
        if odom:
            x, y, yaw = self.pose
            self.odom_pub.publish(odometry(x, y, yaw, 0.0, 0.0, stamp))

    def send_goal(self, x: float, y: float, frame_id: str = 'odom') -> None:
        msg = PoseStamped()
        msg.header.frame_id = frame_id
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.pose.position.x, msg.pose.position.y = float(x), float(y)
        msg.pose.orientation.w = 1.0
        self.goal_pub.publish(msg)

    def stream(self, seconds: float, rate_hz: float = 15.0, **which) -> None:
        """Publish sensors at ``rate_hz`` for ``seconds`` (blocking, wall time)."""
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.publish(**which)
            time.sleep(1.0 / rate_hz)

    def stream_until_moving(self, max_s: float, rate_hz: float = 15.0) -> bool:
        """Publish sensors until a non-zero command arrives (True) or ``max_s`` passes."""
        t0 = time.monotonic()
        while time.monotonic() - t0 < max_s:
            self.publish()
            time.sleep(1.0 / rate_hz)
            if any(c[1:] != (0.0, 0.0) for c in self.commands_since(t0)):
                return True
        return False

    def commands_since(self, t: float) -> list[tuple[float, float, float]]:
        with self._lock:
            return [c for c in self.commands if c[0] >= t]

    def diagnostics_since(self, t: float) -> list[tuple[float, int, str, dict]]:
        with self._lock:
            return [d for d in self.diagnostics if d[0] >= t]

    def last_diagnostic(self) -> tuple[float, int, str, dict] | None:
        with self._lock:
            return self.diagnostics[-1] if self.diagnostics else None

    def wait_matched(self, timeout_s: float = 10.0) -> bool:
        pubs = (self.rgb_pub, self.depth_pub, self.odom_pub, self.goal_pub)
        return wait_for(lambda: all(p.get_subscription_count() > 0 for p in pubs), timeout_s)


def test_driver_messages_decode_as_the_node_reads_them():
    from msg_adapters import image_to_depth, image_to_rgb, odometry_to_pose2d

    rgb, depth = scene()
    assert np.array_equal(image_to_rgb(rgb_to_image(rgb, 5, 'cam')), rgb)
    np.testing.assert_allclose(image_to_depth(depth_to_image(depth, 5, 'cam')), 2.0)
    x, y, yaw = odometry_to_pose2d(odometry(1.0, 2.0, 0.5, 0.0, 0.0, 5))
    assert (x, y) == (1.0, 2.0) and abs(yaw - 0.5) < 1e-9
