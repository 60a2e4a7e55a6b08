"""The sim bridge node and a minimal subscriber exchange messages over real Fast DDS (domain 51).

The subscriber is what a navigation node sees: images decode with msg_adapters to the
configured shape, camera info carries the rig's K, the goal arrives on goal_pose (latched),
odometry moves the way a cmd_vel says, and sim time is on /clock.
"""

from __future__ import annotations

import contextlib
import itertools
import json
import math
import time

import pytest
import rclpy
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

from ea_nav_ros.sim_bridge import SimBridge
from ea_nav_ros.spinning import SpinThread, wait_until
from msg_adapters import (
    camera_info_to_intrinsics,
    image_to_depth,
    image_to_rgb,
    odometry_to_pose2d,
)

pytestmark = pytest.mark.ros
DOMAIN = 51


def wait_for(predicate, timeout_s: float) -> bool:
    return wait_until(predicate, timeout_s, poll_s=0.01)


class Listener:
    """Minimal subscriber of every bridge topic; keeps messages in lists."""

    def __init__(self, context: Context, cmd_type=Twist) -> None:
        self.node = Node('bridge_listener', context=context)
        self.got: dict[str, list] = {
            k: [] for k in ('rgb', 'depth', 'info', 'odom', 'goal', 'clock', 'status')
        }
        sensor = qos_profile_sensor_data
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        for key, cls, topic, qos in (
            ('rgb', Image, 'camera/color/image_raw', sensor),
            ('depth', Image, 'camera/depth/image_rect_raw', sensor),
            ('info', CameraInfo, 'camera/color/camera_info', sensor),
            ('odom', Odometry, 'odom', sensor),
            ('goal', PoseStamped, 'goal_pose', latched),
            ('clock', Clock, '/clock', 10),
            ('status', String, '/ea_nav_sim_bridge/status', 10),
        ):
            self.node.create_subscription(cls, topic, self.got[key].append, qos)
        self.cmd_pub = self.node.create_publisher(cmd_type, 'cmd_vel', 10)

    def drive(self, v: float, w: float, seconds: float, until=None) -> None:
        """Publish (v, w) for ``seconds`` of wall time, or, with ``until``, until it holds
        (at most 20 s): a loaded CPU runs the bridge slower than its real-time factor."""
        end = time.monotonic() + (20.0 if until is not None else seconds)
        while time.monotonic() < end and not (until is not None and until()):
            msg = Twist()
            msg.linear.x, msg.angular.z = v, w
            self.cmd_pub.publish(msg)
            time.sleep(0.02)


@contextlib.contextmanager
def bridge_session(**params):
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    bridge = SimBridge(context=context, parameter_overrides=overrides)
    listener = Listener(context, TwistStamped if params.get('cmd_vel_stamped') else Twist)
    executor.add_node(bridge)
    executor.add_node(listener.node)
    spinner = SpinThread(executor).start()
    try:
        yield bridge, listener
    finally:
        bridge.pause()
        spinner.close()
        bridge.destroy_node()
        listener.node.destroy_node()
        rclpy.try_shutdown(context=context)


def _stamp_ns(msg) -> int:
    return msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec


def test_sensors_goal_and_clock_arrive_and_odometry_follows_cmd_vel():
    # easy world, seed 0: the start faces into open floor. 2x real time, 48 x 36 images.
    with bridge_session(
        world='easy', seed=0, real_time_factor=2.0, image_width=48, image_height=36
    ) as (bridge, listener):
        got = listener.got
        assert wait_for(lambda: len(got['odom']) >= 5 and got['rgb'] and got['goal'], 10.0)
        start = odometry_to_pose2d(got['odom'][-1])
        listener.drive(0.3, 0.0, 1.5, until=lambda: bridge.sim_time_ns > 2_000_000_000)
        assert wait_for(lambda: len(got['status']) >= 2, 5.0)
        end = odometry_to_pose2d(got['odom'][-1])

        rgb = image_to_rgb(got['rgb'][-1])
        depth = image_to_depth(got['depth'][-1])
        assert rgb.shape == (36, 48, 3) and rgb.dtype.name == 'uint8'
        assert depth.shape == (36, 48) and got['depth'][-1].encoding == '16UC1'
        assert rgb.std() > 5.0  # textured floor and boxes, not a blank frame
        assert 0.05 < float(depth[depth == depth].min()) < 10.0
        K = camera_info_to_intrinsics(got['info'][-1])
        assert K == pytest.approx(bridge.rig.intrinsics)
        # f = (48 / 2) / tan(87 deg / 2) = 25.29 px, principal point at the pixel-centre middle
        assert K[0, 0] == pytest.approx(24.0 / math.tan(math.radians(43.5)), rel=1e-9)
        assert (K[0, 2], K[1, 2]) == (23.5, 17.5)

        goal = got['goal'][0]
        assert goal.header.frame_id == 'odom'
        assert (goal.pose.position.x, goal.pose.position.y) == pytest.approx(bridge.rig.goal)

        # moved forward along the start heading; the distance is at most 0.31 m/s x sim time
        dx, dy = end[0] - start[0], end[1] - start[1]
        along = dx * math.cos(start[2]) + dy * math.sin(start[2])
        across = -dx * math.sin(start[2]) + dy * math.cos(start[2])
        sim_s = (_stamp_ns(got['odom'][-1]) - _stamp_ns(got['odom'][0])) * 1e-9
        assert 0.1 < along <= 0.31 * sim_s + 1e-6  # (a loaded CPU runs slower than 2x)
        assert abs(across) < 1e-6 and end[2] == pytest.approx(start[2], abs=1e-9)

        # sim time on /clock, increasing; stamps on the 30 Hz / 15 Hz grid
        clocks = [c.clock.sec * 1_000_000_000 + c.clock.nanosec for c in got['clock']]
        assert clocks == sorted(clocks) and clocks[-1] >= 1_000_000_000
        odom_ns = [_stamp_ns(m) for m in got['odom']]
        assert all(ns == round(ns * 30 / 1e9) * 1_000_000_000 // 30 for ns in odom_ns)
        rgb_ns = [_stamp_ns(m) for m in got['rgb']]
        gaps = sorted({round((b - a) / 1e6) for a, b in itertools.pairwise(rgb_ns)})
        assert gaps[0] == 67  # 1 / 15 Hz = 66.7 ms (best effort may drop a frame: 133 ms)
        status = json.loads(got['status'][-1].data)
        assert status['world'] == 'easy' and status['collisions'] == 0
        assert status['arrived'] is False
        # the last status is up to one status period old: check it against its own pose (the
        # drive was straight from the start, so path length = distance from the start) and
        # against the rig's total, which can only have grown since
        x0, y0, _ = bridge.rig.trajectory[0]
        moved = math.hypot(status['pose'][0] - x0, status['pose'][1] - y0)
        assert status['path_length_m'] == pytest.approx(moved, abs=1e-6)
        assert status['path_length_m'] <= bridge.rig.path_length_m + 1e-9


def test_stale_cmd_vel_stops_the_robot():
    with bridge_session(world='easy', seed=0, real_time_factor=2.0, cmd_vel_timeout_s=0.3) as (
        bridge,
        listener,
    ):
        assert wait_for(lambda: listener.got['odom'], 10.0)
        listener.drive(0.3, 0.0, 0.5)
        assert bridge.rig.command[0] > 0.0
        silent_from_ns = bridge.sim_time_ns
        # wait on sim time, not wall time: a loaded CPU runs the bridge slower than 2x
        assert wait_for(lambda: bridge.sim_time_ns > silent_from_ns + 1.0e9, 20.0)
        # 1 s of sim time without cmd_vel > the 0.3 s timeout
        assert bridge.rig.command == (0.0, 0.0)
        assert bridge.rig.sim.v == 0.0


def test_wait_for_controller_and_lockstep_hold_sim_time():
    with bridge_session(
        world='gap',
        real_time_factor=0.0,
        lockstep=True,
        wait_for_controller=True,
        lockstep_timeout_s=0.2,
    ) as (bridge, listener):
        # only the listener's cmd_vel publisher exists, and it stays silent
        assert wait_for(lambda: listener.got['odom'], 10.0)
        time.sleep(1.0)
        # as fast as possible, but each 0.1 s control tick waits 0.2 s for a cmd_vel
        # that never comes: about 1.0 / 0.2 ticks in 1 s, not hundreds of seconds
        assert 0.0 < bridge.sim_time_ns * 1e-9 <= 1.2
        listener.drive(0.0, 0.0, 0.5)  # answering: lockstep goes on faster
        assert bridge.cmd_count > 0


def test_twist_stamped_cmd_vel_when_the_parameter_says_so():
    with bridge_session(world='easy', seed=0, real_time_factor=2.0, cmd_vel_stamped=True) as (
        bridge,
        listener,
    ):
        pub = listener.cmd_pub
        assert wait_for(lambda: pub.get_subscription_count() >= 1, 5.0)
        # publish until the bridge has taken several (discovery and a loaded CPU vary)
        end = time.monotonic() + 10.0
        while time.monotonic() < end and (
            bridge.cmd_count <= 5 or bridge.rig.sim.w != pytest.approx(0.5)
        ):
            msg = TwistStamped()
            msg.header.frame_id = 'base_link'
            msg.twist.angular.z = 0.5
            pub.publish(msg)
            time.sleep(0.02)
        assert bridge.cmd_count > 5
        assert bridge.rig.command == (0.0, 0.5)
        assert bridge.rig.sim.w == pytest.approx(0.5)
