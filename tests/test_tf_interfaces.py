"""The interface packages scripts/build_interfaces.py generates (tf2_msgs, nav2_msgs) are Jazzy's.

Domain 44. The RIHS01 type hashes are read from what rmw announces over DDS (the publisher's
endpoint info), the way another ROS 2 Jazzy process sees them, and compared with real Jazzy's:
TFMessage's as recorded in a Nav2 TurtleBot bag, NavigateToPose's from rosidl's output for
nav2_msgs 1.3.x (Jazzy). A different field name, type or order changes the hash.
"""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from geometry_msgs.msg import TransformStamped
from nav2_msgs.action import NavigateToPose
from rclpy.action import ActionServer
from rclpy.node import Node
from test_node_support import ros_session
from tf2_msgs.msg import TFMessage

from ea_nav_ros import cdr

pytestmark = pytest.mark.ros
DOMAIN = 44
JAZZY = {
    'tf2_msgs/msg/TFMessage': (
        'RIHS01_e369d0f05a23ae52508854b66f6aa0437f3449d652e8cbf22d5abe85d020f087'
    ),
    'nav2_msgs/action/NavigateToPose': (
        'RIHS01_a56dba8a3234a1215e610180dc703ae25bbf406dded8b54887891c9732857eab'
    ),
    'nav2_msgs/action/NavigateToPose_Feedback': (
        'RIHS01_9ebc544c7d41bd8c6060b191bf9f5e4ddca6c2f61ee9e04fcb62ed5d67218a33'
    ),
    'nav2_msgs/action/NavigateToPose_FeedbackMessage': (
        'RIHS01_9d1f6fa2eb975ce733b419ac2e97b134d8ff92b6478b6559feed9a50bdfd82b3'
    ),
}


def _announced_hash(node: Node, topic: str) -> tuple[str, str]:
    infos = node.get_publishers_info_by_topic(topic)
    assert len(infos) == 1, infos
    return infos[0].topic_type, str(infos[0].topic_type_hash)


def test_tfmessage_hash_over_dds_equals_jazzy():
    with ros_session(DOMAIN) as (context, _executor, _start):
        node = Node('hash_probe', context=context)
        node.create_publisher(TFMessage, '/tf', 10)
        type_name, type_hash = _announced_hash(node, '/tf')
        assert type_name == 'tf2_msgs/msg/TFMessage'
        assert type_hash == JAZZY[type_name]
        node.destroy_node()


def test_navigate_to_pose_hashes_equal_jazzy():
    with ros_session(DOMAIN) as (context, _executor, _start):
        node = Node('hash_probe', context=context)
        server = ActionServer(node, NavigateToPose, 'probe_nav', lambda handle: None)
        type_name, type_hash = _announced_hash(node, '/probe_nav/_action/feedback')
        assert type_name == 'nav2_msgs/action/NavigateToPose_FeedbackMessage'
        assert type_hash == JAZZY[type_name]
        server.destroy()
        node.destroy_node()
    # the venv is the wheels' ament prefix (AMENT_PREFIX_PATH is set on a ROS install)
    prefixes = [*filter(None, os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep))]
    descriptions = [
        Path(prefix, 'share/nav2_msgs/action/NavigateToPose.json')
        for prefix in [*prefixes, sys.prefix]
    ]
    description = next(path for path in descriptions if path.exists())
    hashes = {
        h['type_name']: h['hash_string']
        for h in json.loads(description.read_text())['type_hashes']
    }
    for name in ('nav2_msgs/action/NavigateToPose', 'nav2_msgs/action/NavigateToPose_Feedback'):
        assert hashes[name] == JAZZY[name], name


def test_tfmessage_round_trips_through_cdr_with_its_fields():
    msg = TFMessage()
    transform = TransformStamped()
    transform.header.frame_id = 'odom'
    transform.child_frame_id = 'base_link'
    transform.transform.translation.x = 1.25
    transform.transform.rotation.w = 1.0
    msg.transforms.append(transform)
    # rosbags' own Jazzy definition of tf2_msgs/msg/TFMessage decodes the generated CDR bytes
    decoded = cdr.rclpy_to_rosbags(msg)
    assert decoded.transforms[0].child_frame_id == 'base_link'
    assert decoded.transforms[0].transform.translation.x == 1.25
    back = cdr.rosbags_to_rclpy(decoded)
    assert isinstance(back, TFMessage) and back.transforms[0].header.frame_id == 'odom'
    goal = NavigateToPose.Goal()
    assert goal.behavior_tree == '' and hasattr(goal, 'pose')
    result = NavigateToPose.Result()
    assert (result.error_code, result.error_msg, NavigateToPose.Result.NONE) == (0, '', 0)
