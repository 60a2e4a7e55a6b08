"""TF: the node's transform tree, goals in map placed every tick, the camera mount check.

Domain 45 for the DDS test: a fake driver streams sensors, a TF broadcaster node publishes
map -> odom on /tf (tf2_msgs/TFMessage, the generated Jazzy type), the real node drives.
"""

from __future__ import annotations

import contextlib
import math
import time

import numpy as np
import pytest
from geometry_msgs.msg import TransformStamped
from rclpy.parameter import Parameter
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for
from tf2_msgs.msg import TFMessage

from ea_nav_ros.goal import GoalTracker
from ea_nav_ros.tf import TF_QOS, TF_STATIC_QOS, MountCheck, store_tf_message
from ea_nav_ros.tf_tree import TransformError, TransformTree, rotation_pitch_deg

DOMAIN = 45
S = 1_000_000_000  # ns


def _yaw_q(yaw: float) -> tuple[float, float, float, float]:
    return 0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0)


def _pitch_q(pitch: float) -> tuple[float, float, float, float]:
    return 0.0, math.sin(pitch / 2.0), 0.0, math.cos(pitch / 2.0)


OPTICAL_Q = (-0.5, 0.5, -0.5, 0.5)  # camera_link (x fwd, z up) -> optical (z fwd, y down)


def _tree() -> TransformTree:
    tree = TransformTree()
    tree.set('map', 'odom', 1 * S, (1.0, 0.0, 0.0), _yaw_q(math.pi / 2), static=False)
    tree.set('odom', 'base_link', 1 * S, (2.0, 0.0, 0.0), _yaw_q(0.0), static=False)
    tree.set('base_link', 'camera_link', 0, (0.1, 0.0, 0.3), _pitch_q(math.radians(12)), True)
    tree.set('camera_link', 'camera_color_optical_frame', 0, (0, 0, 0), OPTICAL_Q, True)
    return tree


def test_lookups_compose_invert_and_name_the_frames():
    tree = _tree()
    base_in_map = tree.lookup('map', 'base_link')
    np.testing.assert_allclose(base_in_map.translation, [1.0, 2.0, 0.0], atol=1e-12)
    assert base_in_map.yaw == pytest.approx(math.pi / 2)
    back = tree.lookup('base_link', 'map').apply(base_in_map.apply([0.3, -0.2, 0.0]))
    np.testing.assert_allclose(back, [0.3, -0.2, 0.0], atol=1e-12)
    camera = tree.lookup('base_link', 'camera_color_optical_frame')
    assert rotation_pitch_deg(camera) == pytest.approx(12.0)
    np.testing.assert_allclose(camera.translation, [0.1, 0.0, 0.3], atol=1e-12)
    # camera to map crosses the common ancestor (map) from both sides
    assert tree.can_transform('camera_color_optical_frame', 'map')
    with pytest.raises(TransformError, match="'earth'.*'odom'"):
        tree.lookup('odom', 'earth')


def test_old_dynamic_edges_are_missing_static_ones_never_age():
    tree = _tree()
    tree.lookup('map', 'base_link', now_ns=int(1.5 * S), tolerance_s=1.0)
    with pytest.raises(TransformError, match='odom -> base_link is 2.00 s old'):
        tree.lookup('map', 'base_link', now_ns=3 * S, tolerance_s=1.0)
    tree.lookup('base_link', 'camera_color_optical_frame', now_ns=100 * S, tolerance_s=1.0)
    # an older dynamic transform arriving late does not replace the newer one
    tree.set('map', 'odom', 0, (9.0, 9.0, 0.0), _yaw_q(0.0), static=False)
    np.testing.assert_allclose(tree.lookup('map', 'odom').translation, [1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='not a quaternion'):
        tree.set('a', 'b', 0, (0, 0, 0), (0, 0, 0, 0), static=True)
    with pytest.raises(ValueError, match='two names'):
        tree.set('a', 'a', 0, (0, 0, 0), (0, 0, 0, 1), static=True)


def test_tf_message_is_stored_and_bad_transforms_are_refused():
    msg = TFMessage()
    for child, w in (('odom', 1.0), ('broken', 0.0)):
        t = TransformStamped()
        t.header.frame_id, t.child_frame_id = 'map', child
        t.transform.rotation.w = w
        msg.transforms.append(t)
    tree = TransformTree()
    refused = store_tf_message(tree, msg, static=False)
    assert tree.can_transform('map', 'odom') and not tree.can_transform('map', 'broken')
    assert len(refused) == 1 and 'broken' in refused[0]


def test_map_goal_follows_the_localisation_correction_and_stops_without_it():
    tree = _tree()
    goals = GoalTracker()
    goals.on_pose((2.0, 0.0, 0.0), 'odom', 'base_link', None)
    with pytest.raises(ValueError, match="unknown frame 'earth'.*TF frames known: base_link"):
        goals.from_goal_pose('earth', 1.0, 5.0, tree)  # TF does not know it: refused
    line = goals.from_goal_pose('map', 1.0, 5.0, tree)
    assert 'in map' in line and goals.goal_base is None  # placed on the next tick
    assert goals.refresh(tree, int(1.2 * S), 1.0) is None
    # map (1, 5) -> odom: rotate by -90 deg about map's (1, 0): (5, 0); base at odom (2, 0)
    np.testing.assert_allclose(goals.goal_odom, (5.0, 0.0), atol=1e-9)
    np.testing.assert_allclose(goals.goal_base, (3.0, 0.0), atol=1e-6)
    tree.set('map', 'odom', int(1.5 * S), (1.5, 0.0, 0.0), _yaw_q(math.pi / 2), static=False)
    goals.refresh(tree, int(1.6 * S), 1.0)
    np.testing.assert_allclose(goals.goal_odom, (5.0, 0.5), atol=1e-9)
    reason = goals.refresh(tree, 5 * S, 1.0)
    assert reason is not None and "'map'" in reason and "'odom'" in reason
    # TF off: the old behaviour, map goals refused and the previous goal kept
    with pytest.raises(ValueError, match='TF is off'):
        goals.from_goal_pose('map', 0.0, 0.0, None)
    assert goals.goal_frame == 'map'
    # a frame TF connects to the base only: placed into the base frame directly
    tree.set('base_link', 'pointer', 5 * S, (1.0, 1.0, 0.0), _yaw_q(0.0), static=True)
    goals.from_goal_pose('pointer', 1.0, 0.0, tree)
    assert goals.refresh(tree, 5 * S, 1.0) is None
    np.testing.assert_allclose(goals.goal_base, (2.0, 1.0), atol=1e-6)
    goals.from_goal_pose('odom', 4.0, 0.0, tree)
    assert goals.goal_frame is None and goals.refresh(tree, 9 * S, 1.0) is None


def test_mount_check_warns_on_a_different_mount_and_says_when_it_matches():
    tree = _tree()  # camera 0.3 m high, 12 deg down
    check = MountCheck(expected_height_m=0.17, expected_pitch_deg=10.0)
    line = check.check(tree, 'base_link', 'camera_color_optical_frame')
    assert line is not None and 'differs' in line and '0.300 m' in line and check.differs
    assert check.check(tree, 'base_link', 'camera_color_optical_frame') is None  # said once
    tree.set('base_link', 'camera_link', 0, (0.1, 0.0, 0.18), _pitch_q(math.radians(8)), True)
    line = check.check(tree, 'base_link', 'camera_color_optical_frame')
    assert line is not None and 'matches' in line and not check.differs
    assert MountCheck(0.17, 10.0).check(tree, 'base_link', 'nowhere') is None


# ---------------------------------------------------------------------- over DDS
@pytest.fixture(scope='module')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))


class TfBroadcaster:
    def __init__(self, node) -> None:
        self.node = node
        self.tf = node.create_publisher(TFMessage, '/tf', TF_QOS)
        self.static = node.create_publisher(TFMessage, '/tf_static', TF_STATIC_QOS)

    def send(self, parent, child, xy, yaw, static=False) -> None:
        t = TransformStamped()
        t.header.stamp = self.node.get_clock().now().to_msg()
        t.header.frame_id, t.child_frame_id = parent, child
        t.transform.translation.x, t.transform.translation.y = xy
        q = t.transform.rotation
        q.x, q.y, q.z, q.w = _yaw_q(yaw)
        (self.static if static else self.tf).publish(TFMessage(transforms=[t]))


@contextlib.contextmanager
def _node_with_tf(untrained: str):
    from ea_nav_ros.node import EANavNode

    overrides = [
        Parameter('checkpoint', value=untrained),
        Parameter('transform_tolerance', value=0.4),
    ]
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(context=context, parameter_overrides=overrides)
        driver = RobotDriver(context)
        tf = TfBroadcaster(driver.node)
        executor.add_node(node)
        executor.add_node(driver.node)
        start()
        assert driver.wait_matched(), 'DDS discovery did not match the driver and the node'
        assert wait_for(lambda: tf.tf.get_subscription_count() > 0, 5.0)
        yield node, driver, tf


@pytest.mark.ros
def test_node_drives_to_a_map_goal_through_tf_and_stops_when_tf_goes(untrained):
    with _node_with_tf(untrained) as (node, driver, tf):
        tf.send('base_link', 'camera_link', (0.0, 0.0), 0.0, static=True)

        def stream_with_tf(seconds: float, map_odom) -> None:
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                tf.send('map', 'odom', *map_odom)
                driver.publish()
                time.sleep(1 / 15)

        stream_with_tf(0.5, ((1.0, 0.0), math.pi / 2))  # TF knows map before the goal comes
        driver.send_goal(1.0, 3.0, frame_id='map')
        stream_with_tf(0.7, ((1.0, 0.0), math.pi / 2))
        goal = node.goal_odom
        assert goal is not None, 'the map goal was never placed'
        np.testing.assert_allclose(goal, (3.0, 0.0), atol=1e-6)
        t0 = time.monotonic()
        stream_with_tf(1.5, ((1.5, 0.0), math.pi / 2))  # the localisation corrects by 0.5 m
        np.testing.assert_allclose(node.goal_odom, (3.0, 0.5), atol=1e-6)
        assert any(c[1] != 0.0 or c[2] != 0.0 for c in driver.commands_since(t0)), 'no motion'
        t_gone = time.monotonic()
        driver.stream(1.2)  # sensors keep coming, map -> odom does not

        def tf_warning():
            for t, level, message, _ in driver.diagnostics_since(t_gone):
                if level == 1 and "'map'" in message and 'old' in message:
                    return t
            return None

        assert wait_for(lambda: tf_warning() is not None, 2.0), 'no WARN naming the frames'
        stopped = driver.commands_since(tf_warning() + 0.15)
        assert stopped and all(c[1:] == (0.0, 0.0) for c in stopped), stopped[:3]
        assert node._tf_tree.can_transform('base_link', 'camera_link')  # /tf_static arrived
