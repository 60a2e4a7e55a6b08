"""Round trips and hand-checked pixels for msg_adapters, with rclpy and rosbags messages."""

import array
import math
import struct

import cv2
import numpy as np
import pytest
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import CompressedImage, Image

import msg_adapters as ma
from msg_adapters import compressed_depth

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
KINDS = pytest.mark.parametrize('types', [None, TYPESTORE], ids=['rclpy', 'rosbags'])
RGB_ENCODINGS = ['rgb8', 'bgr8', 'rgba8', 'bgra8', 'mono8']
BYTES_PER_PX = {
    'rgb8': 3,
    'bgr8': 3,
    'rgba8': 4,
    'bgra8': 4,
    'mono8': 1,
    '16UC1': 2,
    'mono16': 2,
    '32FC1': 4,
}


def _rgb(height=5, width=7, seed=0):
    return np.random.default_rng(seed).integers(0, 256, (height, width, 3), dtype=np.uint8)


def _depth_mm_exact(height=5, width=7, seed=1):
    """Depth [m] on whole millimetres with a few invalid pixels."""
    mm = np.random.default_rng(seed).integers(1, 20000, (height, width))
    depth = (mm / 1000.0).astype(np.float32)
    depth[0, 0], depth[1, 2], depth[4, 6] = np.nan, 0.0, np.inf
    return depth


def _set_data(msg, payload: bytes, types):
    if types is None:
        msg.data = array.array('B', payload)
    else:
        msg.data = np.frombuffer(payload, dtype=np.uint8)


def _pad_rows(msg, extra: int, types):
    """Re-lay the image rows with `extra` bytes of 0xAB after each row (step > width * bpp)."""
    rows = np.frombuffer(bytes(msg.data), np.uint8).reshape(msg.height, msg.step)
    padded = np.full((msg.height, msg.step + extra), 0xAB, dtype=np.uint8)
    padded[:, : msg.step] = rows
    msg.step = msg.step + extra
    _set_data(msg, padded.tobytes(), types)
    return msg


def _to_big_endian(msg, types):
    size = BYTES_PER_PX[msg.encoding]
    values = np.frombuffer(bytes(msg.data), np.uint8).reshape(-1, size)[:, ::-1]
    _set_data(msg, values.tobytes(), types)
    msg.is_bigendian = 1
    return msg


def _expected_rgb(rgb, encoding):
    if encoding == 'mono8':
        return cv2.cvtColor(cv2.cvtColor(rgb, cv2.COLOR_RGB2GRAY), cv2.COLOR_GRAY2RGB)
    return rgb


@KINDS
@pytest.mark.parametrize('encoding', RGB_ENCODINGS)
@pytest.mark.parametrize('padding', [0, 5], ids=['packed', 'padded'])
def test_rgb_round_trip(types, encoding, padding):
    rgb = _rgb()
    msg = ma.rgb_to_image(rgb, 42, 'camera_color_optical_frame', encoding, types)
    assert msg.step == 7 * BYTES_PER_PX[encoding]
    _pad_rows(msg, padding, types)
    out = ma.image_to_rgb(msg)
    assert out.shape == (5, 7, 3) and out.dtype == np.uint8 and out.flags.c_contiguous
    np.testing.assert_array_equal(out, _expected_rgb(rgb, encoding))


@pytest.mark.parametrize(
    ('encoding', 'pixel', 'expected'),
    [
        ('bgr8', [1, 2, 3], [3, 2, 1]),
        ('rgb8', [1, 2, 3], [1, 2, 3]),
        ('rgba8', [10, 20, 30, 255], [10, 20, 30]),
        ('bgra8', [1, 2, 3, 4], [3, 2, 1]),
        ('mono8', [7], [7, 7, 7]),
    ],
)
def test_hand_checked_pixel_in_padded_row(encoding, pixel, expected):
    """A 2 x 2 image whose pixel (row 1, col 0) is `pixel`; rows carry 3 junk bytes."""
    bpp = len(pixel)
    step = 2 * bpp + 3
    data = bytearray([0xEE] * (2 * step))
    data[step : step + bpp] = bytes(pixel)
    msg = Image(height=2, width=2, encoding=encoding, step=step, data=array.array('B', data))
    out = ma.image_to_rgb(msg)
    assert out.shape == (2, 2, 3)
    assert out[1, 0].tolist() == expected
    assert out[1, 1].tolist() == [0xEE] * 3  # the neighbour, not the row padding


@KINDS
@pytest.mark.parametrize('encoding', ['16UC1', 'mono16', '32FC1'])
@pytest.mark.parametrize('big_endian', [False, True], ids=['le', 'be'])
def test_depth_round_trip(types, encoding, big_endian):
    depth = _depth_mm_exact()
    msg = ma.depth_to_image(depth, 7, 'camera_depth_optical_frame', encoding, types)
    if big_endian:
        _to_big_endian(msg, types)
    _pad_rows(msg, 3, types)  # odd padding: 16- and 32-bit rows start unaligned
    out = ma.image_to_depth(msg)
    assert out.shape == (5, 7) and out.dtype == np.float32
    expected = depth.copy()
    expected[~np.isfinite(expected) | (expected <= 0)] = np.nan
    np.testing.assert_array_equal(out, expected)  # NaN == NaN for assert_array_equal


def test_16uc1_big_endian_hand_checked():
    """1234 mm = 0x04D2: big-endian bytes 04 D2 read as 1.234 m; 0 reads as NaN."""
    data = bytes([0x04, 0xD2, 0x00, 0x00, 0x99])  # 2 pixels + 1 padding byte
    msg = Image(
        height=1, width=2, encoding='16UC1', is_bigendian=1, step=5, data=array.array('B', data)
    )
    out = ma.image_to_depth(msg)
    assert out[0, 0] == np.float32(1.234)
    assert math.isnan(out[0, 1])
    msg.is_bigendian = 0  # the same bytes little-endian: 0xD204 = 53764 mm
    assert ma.image_to_depth(msg)[0, 0] == np.float32(53.764)


def test_32fc1_big_endian_hand_checked():
    data = struct.pack('>ff', 2.5, -1.0)
    msg = TYPESTORE.types['sensor_msgs/msg/Image'](
        header=ma.builders._header(TYPESTORE, 0, 'd'),
        height=1,
        width=2,
        encoding='32FC1',
        is_bigendian=1,
        step=8,
        data=np.frombuffer(data, np.uint8),
    )
    out = ma.image_to_depth(msg)
    assert out[0, 0] == 2.5 and math.isnan(out[0, 1])  # negative depth is invalid


@KINDS
def test_compressed_depth_16uc1_exact(types):
    depth = _depth_mm_exact(seed=3)
    msg = ma.depth_to_compressed_depth(depth, 0, 'camera_depth_optical_frame', types)
    assert msg.format == '16UC1; compressedDepth png'
    expected = depth.copy()
    expected[~np.isfinite(expected) | (expected <= 0)] = np.nan
    np.testing.assert_array_equal(ma.image_to_depth(msg), expected)


@KINDS
def test_compressed_depth_32fc1_within_quantisation(types):
    rng = np.random.default_rng(4)
    depth = rng.uniform(0.3, 9.5, (5, 7)).astype(np.float32)
    depth[2, 3] = np.nan
    depth[3, 3] = 12.0  # beyond depth_max 10 m -> invalid
    msg = ma.depth_to_compressed_depth(depth, 0, 'd', types, encoding='32FC1')
    assert msg.format == '32FC1; compressedDepth png'
    out = ma.image_to_depth(msg)
    assert math.isnan(out[2, 3]) and math.isnan(out[3, 3])
    valid = np.isfinite(depth) & (depth < 10)
    # v = A / d + B rounded to an integer: |error| <= 0.5 * d^2 / A (first order), A = 10100
    bound = 0.5 * depth[valid].astype(np.float64) ** 2 / 10100.0 * 1.01 + 1e-6
    assert np.all(np.abs(out[valid] - depth[valid]) <= bound)


def test_compressed_depth_32fc1_hand_checked():
    """A = 100 * 101 = 10100, B = 1 - 10100 / 10 = -1009; 2 m -> v = 5050 - 1009 = 4041."""
    quant_a, quant_b = compressed_depth.quantisation(10.0, 100.0)
    assert (quant_a, quant_b) == (10100.0, -1009.0)
    values = compressed_depth.m_to_inverse_depth(np.array([[2.0, 0.0]]), quant_a, quant_b, 10.0)
    assert values.tolist() == [[4041, 0]]
    payload = (
        compressed_depth.pack_header(quant_a, quant_b) + cv2.imencode('.png', values)[1].tobytes()
    )
    msg = CompressedImage(format='32FC1; compressedDepth', data=array.array('B', payload))
    out = ma.image_to_depth(msg)
    assert out[0, 0] == np.float32(2.0) and math.isnan(out[0, 1])


@KINDS
def test_png_exact_and_jpeg_within_tolerance(types):
    rgb = _rgb(height=9, width=11)
    png = ma.rgb_to_compressed(rgb, 0, 'cam', 'png', types=types)
    assert png.format == 'rgb8; png compressed bgr8'
    np.testing.assert_array_equal(ma.image_to_rgb(png), rgb)
    ys, xs = np.mgrid[0:32, 0:48]
    smooth = np.stack([xs * 5, ys * 7, (xs + ys) * 3], axis=-1).astype(np.uint8)
    jpeg = ma.rgb_to_compressed(smooth, 0, 'cam', 'jpeg', quality=95, types=types)
    out = ma.image_to_rgb(jpeg)
    assert out.shape == smooth.shape
    error = np.abs(out.astype(int) - smooth.astype(int))
    assert error.mean() < 2.0 and error.max() < 24
    # channel order: a red image stays red (R high, B low), not swapped
    red = np.zeros((8, 8, 3), np.uint8)
    red[..., 0] = 200
    red_out = ma.image_to_rgb(ma.rgb_to_compressed(red, 0, 'cam', 'jpeg', types=types))
    assert red_out[4, 4, 0] > 180 and red_out[4, 4, 2] < 20


@pytest.mark.parametrize('fmt', ['png', 'jpeg', 'jpg', 'bgr8; png compressed bgr8'])
def test_compressed_plain_format_strings(fmt):
    ys, xs = np.mgrid[0:16, 0:24]
    rgb = np.stack([xs * 9, ys * 13, (xs + ys) * 4], axis=-1).astype(np.uint8)
    ext = '.png' if 'png' in fmt else '.jpg'
    encoded = cv2.imencode(
        ext, cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, 100]
    )[1]
    msg = CompressedImage(format=fmt, data=array.array('B', encoded.tobytes()))
    error = np.abs(ma.image_to_rgb(msg).astype(int) - rgb.astype(int))
    assert error.max() <= (0 if ext == '.png' else 12)


def test_compressed_rgb8_payload_is_not_swapped():
    """'... compressed rgb8': the PNG was encoded from RGB memory, so no BGR->RGB swap."""
    rgb = _rgb(height=3, width=4)
    payload = cv2.imencode('.png', rgb)[1].tobytes()
    msg = CompressedImage(format='rgb8; png compressed rgb8', data=array.array('B', payload))
    np.testing.assert_array_equal(ma.image_to_rgb(msg), rgb)


def test_messages_read_back_from_cdr():
    """What a bag reader hands over: rosbags CDR round trip and rclpy deserialisation."""
    from rclpy.serialization import deserialize_message, serialize_message

    rgb = _rgb()
    bag_msg = ma.rgb_to_image(rgb, 5, 'cam', 'bgr8', TYPESTORE)
    raw = TYPESTORE.serialize_cdr(bag_msg, 'sensor_msgs/msg/Image')
    back = TYPESTORE.deserialize_cdr(raw, 'sensor_msgs/msg/Image')
    np.testing.assert_array_equal(ma.image_to_rgb(back), rgb)
    depth = _depth_mm_exact()
    rclpy_msg = ma.depth_to_compressed_depth(depth, 5, 'd')
    back2 = deserialize_message(serialize_message(rclpy_msg), CompressedImage)
    expected = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan)
    np.testing.assert_array_equal(ma.image_to_depth(back2), expected)


@KINDS
def test_camera_info_round_trip(types):
    K = np.array([[525.0, 0.0, 319.5], [0.0, 524.0, 239.5], [0.0, 0.0, 1.0]])
    msg = ma.intrinsics_to_camera_info(K, 640, 480, 9, 'camera_color_optical_frame', types)
    assert (msg.width, msg.height, msg.header.frame_id) == (640, 480, 'camera_color_optical_frame')
    assert list(msg.p) == [525.0, 0.0, 319.5, 0.0, 0.0, 524.0, 239.5, 0.0, 0.0, 0.0, 1.0, 0.0]
    out = ma.camera_info_to_intrinsics(msg)
    assert out.dtype == np.float64
    np.testing.assert_array_equal(out, K)


@KINDS
def test_odometry_round_trip(types):
    msg = ma.odometry(1.5, -2.0, 3.0, 0.4, -0.3, 1_700_000_000_123_456_789, types=types)
    assert (msg.header.frame_id, msg.child_frame_id) == ('odom', 'base_link')
    assert ma.stamp_to_ns(msg.header.stamp) == 1_700_000_000_123_456_789
    x, y, yaw = ma.odometry_to_pose2d(msg)
    assert (x, y) == (1.5, -2.0) and yaw == pytest.approx(3.0, abs=1e-12)
    assert ma.twist_to_vw(msg) == (0.4, -0.3)


def test_odometry_yaw_hand_checked():
    """q = (0, 0, sin(pi/8), cos(pi/8)) is a 45 degree turn left; q = -q is the same turn."""
    from nav_msgs.msg import Odometry

    msg = Odometry()
    msg.pose.pose.orientation.z = math.sin(math.pi / 8)
    msg.pose.pose.orientation.w = math.cos(math.pi / 8)
    assert ma.odometry_to_pose2d(msg)[2] == pytest.approx(math.pi / 4, abs=1e-12)
    msg.pose.pose.orientation.z *= -1.0
    msg.pose.pose.orientation.w *= -1.0
    assert ma.odometry_to_pose2d(msg)[2] == pytest.approx(math.pi / 4, abs=1e-12)
    msg.pose.pose.orientation.z, msg.pose.pose.orientation.w = 1.0, 0.0  # 180 degrees
    assert abs(ma.odometry_to_pose2d(msg)[2]) == pytest.approx(math.pi, abs=1e-12)


@KINDS
def test_twist_and_twist_stamped_round_trip(types):
    assert ma.twist_to_vw(ma.twist(0.25, -0.5, types)) == (0.25, -0.5)
    stamped = ma.twist_stamped(0.25, -0.5, 3_000_000_001, 'base_link', types)
    assert stamped.header.stamp.sec == 3 and stamped.header.stamp.nanosec == 1
    assert stamped.header.frame_id == 'base_link'
    assert ma.twist_to_vw(stamped) == (0.25, -0.5)


@KINDS
def test_path_round_trip_with_hand_yaws(types):
    """(0,0) -> (1,0) -> (1,1) -> (1,1) -> (0,1): headings 0, 90, 90 (repeat), 180, 180 deg."""
    waypoints = [[0, 0], [1, 0], [1, 1], [1, 1], [0, 1]]
    msg = ma.path_msg(waypoints, 11, 'base_link', types)
    assert len(msg.poses) == 5 and msg.poses[3].header.frame_id == 'base_link'
    out = ma.path_to_poses2d(msg)
    np.testing.assert_allclose(out[:, :2], waypoints)
    np.testing.assert_allclose(
        out[:, 2], [0, math.pi / 2, math.pi / 2, math.pi, math.pi], atol=1e-12
    )
    assert len(ma.path_msg(np.zeros((0, 2)), 0, 'base_link', types).poses) == 0
    assert ma.path_to_poses2d(ma.path_msg([[2, 3]], 0, 'base_link', types)).tolist() == [
        [2.0, 3.0, 0.0]
    ]


@KINDS
def test_pose_stamped_round_trip(types):
    msg = ma.pose_stamped(4.0, 5.0, -1.0, 0, 'odom', types)
    x, y, yaw = ma.pose_to_pose2d(msg)
    assert (x, y) == (4.0, 5.0) and yaw == pytest.approx(-1.0, abs=1e-12)
    assert ma.pose_to_pose2d(msg.pose)[:2] == (4.0, 5.0)


@KINDS
def test_stamps(types):
    stamp = ma.ns_to_stamp(1_500_000_000, types)
    assert (stamp.sec, stamp.nanosec) == (1, 500_000_000)
    negative = ma.ns_to_stamp(-1, types)  # one ns before the epoch
    assert (negative.sec, negative.nanosec) == (-1, 999_999_999)
    assert ma.stamp_to_ns(negative) == -1
    header = ma.builders._header(types, 77, 'odom')
    assert ma.stamp_to_ns(header) == 77


@KINDS
def test_path_headings_from_a_start_point_worked_by_hand(types):
    """From the robot at (0, 0): (1, 0) is reached heading 0, (1, 1) heading 90 deg, the
    repeated (1, 1) keeps 90 deg, (0, 1) is reached heading 180 deg."""
    waypoints = [[1, 0], [1, 1], [1, 1], [0, 1]]
    msg = ma.path_msg(waypoints, 5, 'base_link', types, start_xy=(0.0, 0.0))
    out = ma.path_to_poses2d(msg)
    np.testing.assert_allclose(out[:, :2], waypoints)
    np.testing.assert_allclose(out[:, 2], [0, math.pi / 2, math.pi / 2, math.pi], atol=1e-12)
    # a first waypoint on the start point takes the heading of the first move
    first = ma.path_msg([[0, 0], [0, 2]], 5, 'base_link', types, start_xy=(0.0, 0.0))
    np.testing.assert_allclose(ma.path_to_poses2d(first)[:, 2], [math.pi / 2] * 2, atol=1e-12)
    with pytest.raises(ma.AdapterError, match='start_xy'):
        ma.path_msg(waypoints, 5, 'base_link', types, start_xy=(math.nan, 0.0))


@KINDS
def test_odometry_covariance(types):
    cov = np.diag([1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-4]).reshape(-1)
    msg = ma.odometry(0.0, 0.0, 0.0, 0.2, 0.0, 0, types=types, covariance=cov)
    np.testing.assert_array_equal(np.asarray(msg.pose.covariance), cov)
    np.testing.assert_array_equal(np.asarray(msg.twist.covariance), cov)
    assert not np.any(np.asarray(ma.odometry(0, 0, 0, 0, 0, 0, types=types).pose.covariance))
    with pytest.raises(ma.AdapterError, match='covariance'):
        ma.odometry(0, 0, 0, 0, 0, 0, types=types, covariance=np.zeros(6))


@KINDS
def test_markers(types):
    spheres = ma.builders.sphere_list_marker(
        [[0.5, 0.0], [1.0, -0.25]],
        [(1.0, 0.0, 0.0, 1.0), (0.0, 1.0, 0.0, 1.0)],
        'plan',
        3,
        0.06,
        2_000_000_007,
        'base_link',
        types,
    )
    assert (spheres.ns, spheres.id, spheres.type, spheres.action) == ('plan', 3, 7, 0)
    assert spheres.header.frame_id == 'base_link' and ma.stamp_to_ns(spheres.header) == 2e9 + 7
    assert [(p.x, p.y, p.z) for p in spheres.points] == [(0.5, 0.0, 0.0), (1.0, -0.25, 0.0)]
    assert [(c.r, c.g) for c in spheres.colors] == [(1.0, 0.0), (0.0, 1.0)]
    assert (spheres.scale.x, spheres.scale.y, spheres.scale.z) == (0.06, 0.06, 0.06)
    assert spheres.pose.orientation.w == 1.0
    line = ma.builders.line_strip_marker(
        [[0, 0], [1, 1]], (0.6, 0.6, 0.6, 0.8), 'raw', 1, 0.02, 0, 'base_link', types
    )
    assert (line.type, line.scale.x, len(line.points)) == (4, 0.02, 2)
    assert line.color.a == pytest.approx(0.8)
    array = ma.builders.marker_array([spheres, line], types)
    assert [m.id for m in array.markers] == [3, 1]
    with pytest.raises(ma.AdapterError, match='one each'):
        ma.builders.sphere_list_marker([[0, 0]], [], 'plan', 0, 0.1, 0, 'base_link', types)
    with pytest.raises(ma.AdapterError, match='colour_rgba'):
        ma.builders.line_strip_marker([[0, 0]], (2, 0, 0, 1), 'raw', 1, 0.02, 0, 'b', types)


@KINDS
def test_diagnostics(types):
    status = ma.builders.diagnostic_status(
        1, 'ea_nav: policy', 'stale', {'state': 'inputs_bad', 'n': 3}, 'go2', types
    )
    assert status.level == (b'\x01' if types is None else 1)
    assert (status.name, status.message, status.hardware_id) == ('ea_nav: policy', 'stale', 'go2')
    assert [(kv.key, kv.value) for kv in status.values] == [('state', 'inputs_bad'), ('n', '3')]
    array = ma.builders.diagnostic_array([status], 1_000_000_001, types)
    assert ma.stamp_to_ns(array.header) == 1_000_000_001 and array.header.frame_id == ''
    assert len(array.status) == 1
    with pytest.raises(ma.AdapterError, match='level'):
        ma.builders.diagnostic_status(4, 'x', '', {}, types=types)


def test_built_outputs_serialise_for_rclpy_and_rosbags_alike():
    """The same builder call gives the same message for both kinds (compared as rosbags CDR:
    rclpy leaves its padding bytes unset)."""
    from rclpy.serialization import serialize_message

    def build(types):
        status = ma.builders.diagnostic_status(2, 'n', 'm', {'k': 'v'}, 'h', types)
        line = ma.builders.line_strip_marker(
            [[0, 0], [1, 2]], (0.5, 0.5, 0.5, 1.0), 'raw', 1, 0.02, 9, 'base_link', types
        )
        return {
            'diagnostic_msgs/msg/DiagnosticArray': ma.builders.diagnostic_array(
                [status], 9, types
            ),
            'visualization_msgs/msg/MarkerArray': ma.builders.marker_array([line], types),
            'nav_msgs/msg/Path': ma.path_msg([[1, 0]], 9, 'base_link', types, start_xy=(0, 0)),
            'geometry_msgs/msg/TwistStamped': ma.twist_stamped(0.1, -0.2, 9, 'base_link', types),
        }

    rclpy_msgs, rosbags_msgs = build(None), build(TYPESTORE)
    for msgtype, msg in rclpy_msgs.items():
        from_rclpy = TYPESTORE.deserialize_cdr(serialize_message(msg), msgtype)
        assert bytes(TYPESTORE.serialize_cdr(from_rclpy, msgtype)) == bytes(
            TYPESTORE.serialize_cdr(rosbags_msgs[msgtype], msgtype)
        ), msgtype


def test_topic_names_resolve_as_ros_does():
    from msg_adapters import topics

    assert topics.resolved(topics.TOPIC_PLAN) == '/ea_nav/plan'
    assert topics.resolved(topics.TOPIC_SIM_STATUS, topics.SIM_BRIDGE_NODE_NAME) == (
        '/ea_nav_sim_bridge/status'
    )
    assert topics.resolved(topics.TOPIC_ODOM) == '/odom'
    assert topics.resolved(topics.TOPIC_DIAGNOSTICS) == '/diagnostics'
    assert topics.bag_name(topics.TOPIC_MARKERS) == 'ea_nav/markers'
    assert topics.bag_name(topics.TOPIC_DIAGNOSTICS) == 'diagnostics'
    assert set(topics.MESSAGE_TYPES) >= {topics.TOPIC_RGB, topics.TOPIC_PLAN, topics.TOPIC_CLOCK}
