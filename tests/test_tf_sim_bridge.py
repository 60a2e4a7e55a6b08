"""The sim bridge's /tf and /tf_static, read through the ea_nav node's own TF buffer (domain 47).

The bridge publishes odom -> base_link with each odometry message and the static camera mount
(base_link -> camera_link -> the optical frames); the node's buffer must place the camera where
the simulator renders from, find the mount equal to the trained one (no warning), and hold the
same odom -> base_link pose as the odometry.
"""

from __future__ import annotations

import math
import time

import pytest
from nav_msgs.msg import Odometry
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from test_node_support import make_untrained_checkpoint, ros_session, wait_for

from ea_nav_core.embodiment import robot_profile
from ea_nav_ros.sim_bridge import SimBridge
from ea_nav_ros.tf_tree import rotation_pitch_deg
from msg_adapters import odometry_to_pose2d

pytestmark = pytest.mark.ros
DOMAIN = 47


def test_bridge_tf_through_the_node_buffer(tmp_path):
    from ea_nav_ros.node import EANavNode

    checkpoint = make_untrained_checkpoint(tmp_path)
    with ros_session(DOMAIN) as (context, executor, start):
        bridge = SimBridge(
            context=context,
            parameter_overrides=[
                Parameter('world', value='easy'),
                Parameter('robot', value='turtlebot4'),
                Parameter('publish_clock', value=False),
            ],
        )
        node = EANavNode(
            context=context,
            parameter_overrides=[
                Parameter('checkpoint', value=checkpoint),
                Parameter('robot', value='turtlebot4'),
            ],
        )
        odometry: list = []
        node.create_subscription(Odometry, 'odom', odometry.append, qos_profile_sensor_data)
        executor.add_node(bridge)
        executor.add_node(node)
        start()
        tree = node._tf_tree
        optical = 'camera_color_optical_frame'
        assert wait_for(lambda: tree.can_transform('odom', optical), 10.0), tree.frames
        assert {'camera_link', 'camera_depth_optical_frame'} <= tree.frames
        profile = robot_profile('turtlebot4')
        with node._lock:
            mount = tree.lookup('base_link', optical)
        assert mount.translation[2] == pytest.approx(profile.camera_height, abs=1e-6)
        assert mount.translation[0] == pytest.approx(profile.embodiment.length / 2, abs=1e-6)
        assert rotation_pitch_deg(mount) == pytest.approx(profile.camera_pitch_deg, abs=1e-6)
        # the mount check ran on the node's ticks and found the trained mount
        assert wait_for(lambda: node._mount.measured is not None, 5.0)
        assert not node._mount.differs
        # odom -> base_link on /tf is the odometry pose of the same stamp
        assert wait_for(lambda: len(odometry) > 3, 5.0)
        bridge.pause()  # nothing new after this: the newest /tf and odometry are the same
        time.sleep(0.5)
        last = odometry[-1]
        with node._lock:
            base = tree.lookup('odom', 'base_link')
            edge_stamp = tree._edges['base_link'].stamp_ns
        assert edge_stamp == last.header.stamp.sec * 10**9 + last.header.stamp.nanosec
        x, y, yaw = odometry_to_pose2d(last)
        assert base.translation[:2] == pytest.approx([x, y], abs=1e-9)
        assert math.isclose(base.yaw, yaw, abs_tol=1e-9)
