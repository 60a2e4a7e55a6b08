"""ea_nav_ros.cdr: real rclpy messages <-> rosbags messages, both ways, field values equal."""

from __future__ import annotations

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import ColorRGBA
from visualization_msgs.msg import Marker, MarkerArray

from ea_nav_ros.cdr import (
    CdrError,
    cdr_to_rclpy,
    rclpy_message_class,
    rclpy_to_cdr,
    rclpy_to_rosbags,
    rclpy_type_name,
    rosbags_to_rclpy,
)
from msg_adapters.bags import jazzy_typestore


def _stamp(msg, sec=1_750_000_000, nanosec=123_456_789, frame='odom'):
    msg.header.stamp = Time(sec=sec, nanosec=nanosec)
    msg.header.frame_id = frame
    return msg


def _image():
    msg = _stamp(Image(height=2, width=3, encoding='rgb8', is_bigendian=0, step=12),
                 frame='camera_color_optical_frame')  # fmt: skip
    msg.data = bytes(range(24))  # step 12 > 9: padded rows survive the trip
    return msg


def _camera_info():
    msg = _stamp(CameraInfo(height=120, width=160, distortion_model='plumb_bob'))
    msg.d = [0.1, -0.2, 0.0, 0.001, 0.0]
    msg.k = [120.0, 0.0, 79.5, 0.0, 120.0, 59.5, 0.0, 0.0, 1.0]
    msg.p = [120.0, 0.0, 79.5, 0.0, 0.0, 120.0, 59.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    msg.roi.do_rectify = True
    return msg


def _odometry():
    msg = _stamp(Odometry(child_frame_id='base_link'))
    msg.pose.pose.position.x = 1.25
    msg.pose.pose.orientation.z = np.sin(0.25)
    msg.pose.pose.orientation.w = np.cos(0.25)
    msg.pose.covariance = [float(i) for i in range(36)]
    msg.twist.twist.linear.x = 0.2
    msg.twist.twist.angular.z = -0.3
    return msg


def _twist():
    msg = Twist()
    msg.linear.x = 0.22
    msg.angular.z = 1.5
    return msg


def _twist_stamped():
    msg = _stamp(TwistStamped(), frame='base_link')
    msg.twist.linear.x = -0.1
    return msg


def _pose_stamped():
    msg = _stamp(PoseStamped())
    msg.pose.position.x, msg.pose.position.y = 5.0, -1.5
    msg.pose.orientation.w = 1.0
    return msg


def _path():
    msg = _stamp(Path(), frame='base_link')
    for i in range(3):
        pose = _pose_stamped()
        pose.pose.position.x = 0.5 * i
        msg.poses.append(pose)
    return msg


def _markers():
    marker = _stamp(Marker(ns='ea_nav', id=7, type=Marker.SPHERE_LIST), frame='base_link')
    marker.points = [Point(x=0.1, y=0.2, z=0.0), Point(x=0.3, y=-0.1, z=0.0)]
    marker.colors = [ColorRGBA(r=1.0, g=0.0, b=0.0, a=1.0), ColorRGBA(r=0.0, g=1.0, b=0.0, a=0.5)]
    marker.scale.x = marker.scale.y = marker.scale.z = 0.05
    marker.lifetime.nanosec = 500_000_000
    return MarkerArray(markers=[marker, Marker(action=Marker.DELETEALL)])


def _diagnostics():
    status = DiagnosticStatus(level=DiagnosticStatus.WARN, name='ea_nav: inputs',
                              message='depth stale', hardware_id='')  # fmt: skip
    status.values = [KeyValue(key='depth_age_s', value='0.8')]
    return _stamp(DiagnosticArray(status=[status]), frame='')


def _compressed():
    msg = _stamp(CompressedImage(format='jpeg'))
    msg.data = b'\xff\xd8\xff\xe0' + bytes(range(50)) + b'\xff\xd9'
    return msg


CASES = {
    'sensor_msgs/msg/Image': _image,
    'sensor_msgs/msg/CompressedImage': _compressed,
    'sensor_msgs/msg/CameraInfo': _camera_info,
    'nav_msgs/msg/Odometry': _odometry,
    'geometry_msgs/msg/Twist': _twist,
    'geometry_msgs/msg/TwistStamped': _twist_stamped,
    'geometry_msgs/msg/PoseStamped': _pose_stamped,
    'nav_msgs/msg/Path': _path,
    'visualization_msgs/msg/MarkerArray': _markers,
    'diagnostic_msgs/msg/DiagnosticArray': _diagnostics,
    'rosgraph_msgs/msg/Clock': lambda: Clock(clock=Time(sec=42, nanosec=7)),
}


@pytest.fixture(scope='module')
def store():
    return jazzy_typestore()


@pytest.mark.parametrize('msgtype', sorted(CASES))
def test_rclpy_rosbags_rclpy_round_trip(msgtype, store):
    original = CASES[msgtype]()
    assert rclpy_type_name(original) == msgtype
    converted = rclpy_to_rosbags(original, store)
    assert converted.__msgtype__ == msgtype
    assert type(converted) is store.types[msgtype]
    back = rosbags_to_rclpy(converted, store)
    assert type(back) is type(original)
    assert back == original
    # same CDR layout on both sides (padding bytes may differ: rclpy leaves them unset)
    assert len(store.serialize_cdr(converted, msgtype)) == len(rclpy_to_cdr(original)[1])


def test_field_values_on_the_rosbags_side(store):
    image = rclpy_to_rosbags(_image(), store)
    assert (image.height, image.width, image.step, image.encoding) == (2, 3, 12, 'rgb8')
    assert image.header.stamp.sec == 1_750_000_000
    assert image.header.stamp.nanosec == 123_456_789
    assert np.array_equal(image.data, np.arange(24, dtype=np.uint8))
    odom = rclpy_to_rosbags(_odometry(), store)
    assert odom.child_frame_id == 'base_link'
    assert odom.pose.pose.position.x == 1.25
    assert odom.pose.covariance[35] == 35.0
    markers = rclpy_to_rosbags(_markers(), store)
    assert [m.id for m in markers.markers] == [7, 0]
    assert markers.markers[0].colors[1].a == 0.5
    diag = rclpy_to_rosbags(_diagnostics(), store)
    assert diag.status[0].values[0].key == 'depth_age_s'
    assert diag.status[0].level == 1  # WARN


def test_rosbags_built_message_to_rclpy(store):
    t = store.types
    vec = t['geometry_msgs/msg/Vector3']
    twist = t['geometry_msgs/msg/Twist'](linear=vec(x=0.5, y=0.0, z=0.0),
                                         angular=vec(x=0.0, y=0.0, z=-0.25))  # fmt: skip
    msg = rosbags_to_rclpy(twist, store)
    assert isinstance(msg, Twist)
    assert (msg.linear.x, msg.angular.z) == (0.5, -0.25)
    clock = rosbags_to_rclpy(
        t['rosgraph_msgs/msg/Clock'](clock=t['builtin_interfaces/msg/Time'](sec=3, nanosec=9))
    )  # default typestore
    assert (clock.clock.sec, clock.clock.nanosec) == (3, 9)


def test_type_names_and_errors():
    assert rclpy_message_class('sensor_msgs/msg/Image') is Image
    assert rclpy_message_class('nav_msgs/Odometry') is Odometry
    with pytest.raises(CdrError, match='no message'):
        rclpy_message_class('sensor_msgs/msg/NoSuchThing')
    with pytest.raises(CdrError, match='not installed'):
        rclpy_message_class('no_such_pkg_xyz/msg/Foo')
    with pytest.raises(CdrError, match="'package/msg/Name'"):
        rclpy_message_class('Image')
    with pytest.raises(CdrError, match='not an rclpy message'):
        rclpy_type_name(3.0)
    with pytest.raises(CdrError, match='no __msgtype__'):
        rosbags_to_rclpy(Twist())
    with pytest.raises(CdrError, match='do not deserialise'):
        cdr_to_rclpy('sensor_msgs/msg/Image', b'\x00\x01\x00\x00\x05')
