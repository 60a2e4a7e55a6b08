"""Driver wiring: the remap tables reach the real node over DDS, namespaced, TF included.

Domain 49. launch_ros is not on PyPI, so the launch file itself is checked statically here
(its arguments) and its remaps are applied the way it applies them (``--ros-args -r``) to the
real node; fake drivers publish on the drivers' own topic names (realsense-ros 4.x, the
TurtleBot 4's OAK-D in a namespace).
"""

from __future__ import annotations

import ast
import contextlib
from pathlib import Path

import pytest
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import Image
from test_node_support import make_untrained_checkpoint, ros_session, scene, wait_for
from tf2_msgs.msg import TFMessage

from ea_nav_ros.drivers import DRIVER_PARAMETERS, DRIVERS, OVERRIDE_ARGUMENTS, remappings
from ea_nav_ros.tf import TF_QOS, transform_stamped
from msg_adapters import depth_to_image, rgb_to_image
from msg_adapters.topics import TOPIC_CMD_VEL, TOPIC_DEPTH, TOPIC_RGB

DOMAIN = 49
ROOT = Path(__file__).resolve().parent.parent


def test_tables_match_the_drivers_and_overrides_replace_entries():
    realsense = dict(remappings('realsense'))
    assert realsense == {
        'camera/color/image_raw': 'camera/camera/color/image_raw',
        'camera/depth/image_rect_raw': 'camera/camera/aligned_depth_to_color/image_raw',
        'camera/color/camera_info': 'camera/camera/color/camera_info',
    }
    tb4 = dict(remappings('turtlebot4', {'depth_topic': 'oakd/rgb/preview/depth'}))
    assert tb4[TOPIC_RGB] == 'oakd/rgb/preview/image_raw'
    assert tb4[TOPIC_DEPTH] == 'oakd/rgb/preview/depth'
    assert DRIVER_PARAMETERS['turtlebot4'] == {'cmd_vel_stamped': True}
    for go2 in ('go2_ros2_sdk', 'unitree_ros2'):
        assert dict(remappings(go2))[TOPIC_CMD_VEL] == 'ea_nav/cmd_vel'  # into the relay
    assert remappings('sim') == [] and remappings('sim', {'odom_topic': ''}) == []
    with pytest.raises(ValueError, match='not one of'):
        remappings('create3')
    with pytest.raises(ValueError, match='unknown remap argument'):
        remappings('sim', {'scan_topic': 'scan'})


def test_launch_file_declares_the_robot_arguments():
    tree = ast.parse((ROOT / 'launch' / 'ea_nav.launch.py').read_text())
    assignment = next(
        node
        for node in tree.body
        if isinstance(node, ast.Assign) and getattr(node.targets[0], 'id', '') == 'ARGUMENTS'
    )
    literal = {k.value for k in assignment.value.keys if isinstance(k, ast.Constant)}
    spread = [k for k in assignment.value.keys if k is None]  # **{... OVERRIDE_ARGUMENTS}
    assert len(spread) == 1
    wanted = {
        'robot',
        'params_file',
        'driver',
        'namespace',
        'tf_in_namespace',
        'goal_topic',
        'action_name',
        'checkpoint',
        'use_sim_time',
        'log_level',
        'managed',
    }
    assert wanted <= literal, wanted - literal
    assert set(OVERRIDE_ARGUMENTS) == {
        'rgb_topic',
        'depth_topic',
        'camera_info_topic',
        'odom_topic',
        'cmd_vel_topic',
    }
    for robot in ('turtlebot3_burger', 'turtlebot4', 'go2'):
        assert (ROOT / 'config' / f'{robot}.yaml').is_file()  # robot:=<name> picks it
    assert set(DRIVERS) == {'sim', 'realsense', 'turtlebot4', 'go2_ros2_sdk', 'unitree_ros2'}


def _ros_args(driver: str, namespace: str = '') -> list[str]:
    """What the launch file hands the node: remaps, and in a namespace the TF remaps."""
    args = ['--ros-args']
    for name, topic in remappings(driver):
        args += ['-r', f'{name}:={topic}']
    if namespace:
        args += ['-r', f'__ns:=/{namespace}', '-r', '/tf:=tf', '-r', '/tf_static:=tf_static']
    return args


@contextlib.contextmanager
def _node(tmp_path, driver: str, namespace: str = ''):
    from ea_nav_ros.node import EANavNode

    checkpoint = make_untrained_checkpoint(tmp_path)
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(
            context=context,
            parameter_overrides=[Parameter('checkpoint', value=checkpoint)],
            cli_args=_ros_args(driver, namespace),
        )
        camera = Node('fake_camera', context=context)
        executor.add_node(node)
        executor.add_node(camera)
        start()
        yield node, camera


def _stream_until(camera: Node, topics: dict, done, seconds: float = 10.0) -> bool:
    rgb, depth = scene()
    pubs = {
        topic: camera.create_publisher(Image, topic, qos_profile_sensor_data)
        for topic in topics.values()
    }

    def publish_and_check():
        stamp = camera.get_clock().now().nanoseconds
        pubs[topics['rgb']].publish(rgb_to_image(rgb, stamp, 'camera_color_optical_frame'))
        pubs[topics['depth']].publish(depth_to_image(depth, stamp, 'camera_color_optical_frame'))
        return done()

    return wait_for(publish_and_check, seconds, poll_s=0.05)


def test_realsense_topics_reach_the_node(tmp_path):
    with _node(tmp_path, 'realsense') as (node, camera):
        assert '/camera/camera/aligned_depth_to_color/image_raw' in node.input_topics
        topics = {
            'rgb': '/camera/camera/color/image_raw',
            'depth': '/camera/camera/aligned_depth_to_color/image_raw',
        }
        assert _stream_until(
            camera,
            topics,
            lambda: node.received_count(TOPIC_RGB) > 2 and node.received_count(TOPIC_DEPTH) > 2,
        ), 'the node did not receive realsense-ros 4.x topics'


def test_turtlebot4_in_a_namespace_gets_oakd_topics_and_namespaced_tf(tmp_path):
    with _node(tmp_path, 'turtlebot4', namespace='robot1') as (node, camera):
        topics = {
            'rgb': '/robot1/oakd/rgb/preview/image_raw',
            'depth': '/robot1/oakd/stereo/image_raw',
        }
        assert _stream_until(
            camera,
            topics,
            lambda: node.received_count(TOPIC_RGB) > 2 and node.received_count(TOPIC_DEPTH) > 2,
        ), 'the node did not receive the namespaced OAK-D topics'
        assert node.get_namespace() == '/robot1'
        tf = camera.create_publisher(TFMessage, '/robot1/tf', TF_QOS)
        message = TFMessage(
            transforms=[transform_stamped('map', 'odom', 0, (1.0, 2.0, 0.0), (0, 0, 0, 1))]
        )

        def tf_arrived():
            tf.publish(message)
            return node._tf_tree.can_transform('map', 'odom')

        assert wait_for(tf_arrived, 10.0, poll_s=0.05), 'namespaced /robot1/tf not read'
