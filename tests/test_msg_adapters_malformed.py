"""Malformed messages: each raises AdapterError naming the field, nothing else escapes."""

import array
import struct
import time
import tracemalloc

import cv2
import numpy as np
import pytest
from geometry_msgs.msg import Twist
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from nav_msgs.msg import Odometry
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

import msg_adapters as ma
from msg_adapters import compressed_depth

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
BagImage = TYPESTORE.types['sensor_msgs/msg/Image']
BagCompressed = TYPESTORE.types['sensor_msgs/msg/CompressedImage']
BagCameraInfo = TYPESTORE.types['sensor_msgs/msg/CameraInfo']
HEADER = ma.builders._header(TYPESTORE, 0, 'camera')
PNG_RGB = cv2.imencode('.png', np.zeros((4, 6, 3), np.uint8))[1].tobytes()
PNG_MONO8 = cv2.imencode('.png', np.zeros((4, 6), np.uint8))[1].tobytes()
PNG_DEPTH = cv2.imencode('.png', np.full((4, 6), 1000, np.uint16))[1].tobytes()
JPEG_RGB = cv2.imencode('.jpg', np.zeros((8, 8, 3), np.uint8))[1].tobytes()


def _image(height=2, width=3, encoding='rgb8', step=9, data=None, is_bigendian=0):
    data = bytes(height * step) if data is None else data
    return Image(
        height=height,
        width=width,
        encoding=encoding,
        step=step,
        is_bigendian=is_bigendian,
        data=array.array('B', data),
    )


def _bag_image(**fields):
    values = dict(
        header=HEADER,
        height=2,
        width=3,
        encoding='rgb8',
        is_bigendian=0,
        step=9,
        data=np.zeros(18, np.uint8),
    )
    values.update(fields)
    return BagImage(**values)


def _compressed(fmt, data: bytes):
    return CompressedImage(format=fmt, data=array.array('B', data))


def _with_ihdr(png: bytes, width: int, height: int) -> bytes:
    return png[:16] + struct.pack('>II', width, height) + png[24:]


def _odometry(position=(0.0, 0.0, 0.0), orientation=(0.0, 0.0, 0.0, 1.0)):
    msg = Odometry()
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = position
    q.x, q.y, q.z, q.w = orientation
    return msg


def _camera_info(k):
    return CameraInfo(k=np.asarray(k, dtype=np.float64))


def _path_with_bad_pose():
    msg = ma.path_msg([[0, 0], [1, 0]], 0, 'base_link')
    msg.poses[1].pose.orientation.w = 0.0
    return msg


def _time(sec, nanosec):
    return TYPESTORE.types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)


def _camera_info_fields():
    msg = ma.intrinsics_to_camera_info(np.eye(3), 4, 4, 0, 'camera', TYPESTORE)
    return {name: getattr(msg, name) for name in msg.__dataclass_fields__}


def _twist_nan():
    msg = Twist()
    msg.linear.x = float('nan')
    return msg


rgb, depth = ma.image_to_rgb, ma.image_to_depth
CASES = [
    # (id, decoder, message factory, field named in the error)
    ('encoding_unknown', rgb, lambda: _image(encoding='yuv422'), 'Image.encoding'),
    ('encoding_empty', rgb, lambda: _image(encoding=''), 'Image.encoding'),
    ('encoding_depth_to_rgb', rgb, lambda: _image(encoding='16UC1', step=6), 'Image.encoding'),
    ('encoding_rgb_to_depth', depth, lambda: _image(encoding='rgb8'), 'Image.encoding'),
    ('encoding_not_str', rgb, lambda: _bag_image(encoding=3), 'Image.encoding'),
    ('data_truncated', rgb, lambda: _image(data=bytes(17)), 'Image.data'),
    ('data_empty', rgb, lambda: _image(data=b''), 'Image.data'),
    ('data_wrong_type', rgb, lambda: _bag_image(data='not bytes'), 'Image.data'),
    ('data_wrong_dtype', rgb, lambda: _bag_image(data=np.zeros(18, np.float32)), 'Image.data'),
    ('height_zero', rgb, lambda: _image(height=0, data=b''), 'Image.height'),
    ('width_zero', rgb, lambda: _image(width=0, step=0, data=b''), 'Image.width'),
    ('height_wrapped', rgb, lambda: _image(height=2**32 - 1, data=bytes(18)), 'Image.height'),
    ('width_wrapped', rgb, lambda: _image(width=2**32 - 1, data=bytes(18)), 'Image.width'),
    ('height_negative', rgb, lambda: _bag_image(height=-2), 'Image.height'),
    ('height_float', rgb, lambda: _bag_image(height=2.5), 'Image.height'),
    ('step_wrapped', rgb, lambda: _image(step=2**32 - 1, data=bytes(18)), 'Image.data'),
    ('step_too_small', rgb, lambda: _image(step=8, data=bytes(18)), 'Image.step'),
    ('step_zero', rgb, lambda: _image(step=0, data=bytes(18)), 'Image.step'),
    (
        'is_bigendian_2',
        depth,
        lambda: _image(encoding='16UC1', step=6, is_bigendian=2),
        'Image.is_bigendian',
    ),
    (
        'depth_truncated',
        depth,
        lambda: _image(encoding='32FC1', step=12, data=bytes(23)),
        'Image.data',
    ),
    (
        'depth_step_odd_short',
        depth,
        lambda: _image(encoding='16UC1', step=5, data=bytes(10)),
        'Image.step',
    ),
    (
        'huge_size_small_data',
        rgb,
        lambda: _image(height=16384, width=16384, step=3 * 16384, data=bytes(64)),
        'Image.data',
    ),
    ('not_an_image', rgb, lambda: BagCameraInfo(**_camera_info_fields()), 'Image.encoding'),
    (
        'jpeg_garbage',
        rgb,
        lambda: _compressed('jpeg', b'hello, not an image'),
        'CompressedImage.data',
    ),
    ('jpeg_empty', rgb, lambda: _compressed('jpeg', b''), 'CompressedImage.data'),
    ('jpeg_header_only', rgb, lambda: _compressed('jpeg', JPEG_RGB[:6]), 'CompressedImage.data'),
    (
        'jpeg_soi_then_garbage',
        rgb,
        lambda: _compressed('jpeg', b'\xff\xd8' + bytes(range(200))),
        'CompressedImage.data',
    ),
    (
        'jpeg_truncated_after_sof',
        rgb,
        lambda: _compressed('jpeg', JPEG_RGB[:200]),
        'CompressedImage.data',
    ),
    ('png_signature_only', rgb, lambda: _compressed('png', PNG_RGB[:8]), 'CompressedImage.data'),
    (
        'png_truncated',
        rgb,
        lambda: _compressed('png', PNG_RGB[: len(PNG_RGB) // 2]),
        'CompressedImage.data',
    ),
    (
        'png_ihdr_forged',
        rgb,
        lambda: _compressed('png', _with_ihdr(PNG_RGB, 7, 5)),
        'CompressedImage.data',
    ),
    (
        'png_bomb_side',
        rgb,
        lambda: _compressed('png', _with_ihdr(PNG_RGB, 100000, 100000)),
        'CompressedImage.data',
    ),
    (
        'png_bomb_pixels',
        rgb,
        lambda: _compressed('png', _with_ihdr(PNG_RGB, 16384, 16384)),
        'CompressedImage.data',
    ),
    (
        'png_zero_width',
        rgb,
        lambda: _compressed('png', _with_ihdr(PNG_RGB, 0, 4)),
        'CompressedImage.data',
    ),
    ('format_unknown', rgb, lambda: _compressed('tiff', PNG_RGB), 'CompressedImage.format'),
    (
        'format_says_png_bytes_jpeg',
        rgb,
        lambda: _compressed('png', JPEG_RGB),
        'CompressedImage.data',
    ),
    (
        'format_depth_to_rgb',
        rgb,
        lambda: _compressed('16UC1; compressedDepth png', PNG_DEPTH),
        'CompressedImage.format',
    ),
    (
        'cdepth_short_header',
        depth,
        lambda: _compressed('16UC1; compressedDepth', bytes(5)),
        'CompressedImage.data',
    ),
    (
        'cdepth_header_only',
        depth,
        lambda: _compressed('16UC1; compressedDepth', bytes(12)),
        'CompressedImage.data',
    ),
    (
        'cdepth_8bit_png',
        depth,
        lambda: _compressed('16UC1; compressedDepth', bytes(12) + PNG_MONO8),
        'CompressedImage.data',
    ),
    (
        'cdepth_not_depth_encoding',
        depth,
        lambda: _compressed('rgb8; compressedDepth', bytes(12) + PNG_DEPTH),
        'CompressedImage.format',
    ),
    (
        'cdepth_nan_params',
        depth,
        lambda: _compressed(
            '32FC1; compressedDepth', struct.pack('<iff', 0, float('nan'), 1.0) + PNG_DEPTH
        ),
        'CompressedImage.data',
    ),
    (
        'cdepth_rvl',
        depth,
        lambda: _compressed('16UC1; compressedDepth rvl', bytes(40)),
        'CompressedImage.format',
    ),
    (
        'cdepth_format_not_str',
        depth,
        lambda: BagCompressed(header=HEADER, format=None, data=np.zeros(3, np.uint8)),
        'CompressedImage.format',
    ),
    (
        'quaternion_nan',
        ma.odometry_to_pose2d,
        lambda: _odometry(orientation=(float('nan'), 0, 0, 1)),
        'Odometry.pose.pose.orientation.x',
    ),
    (
        'quaternion_denormal',
        ma.odometry_to_pose2d,
        lambda: _odometry(orientation=(5e-324, 0.0, 0.0, 0.0)),
        'not a unit quaternion',
    ),
    (
        'quaternion_zero',
        ma.odometry_to_pose2d,
        lambda: _odometry(orientation=(0, 0, 0, 0.0)),
        'Odometry.pose.pose.orientation: not a unit quaternion',
    ),
    (
        'quaternion_not_unit',
        ma.odometry_to_pose2d,
        lambda: _odometry(orientation=(0.0, 0.0, 0.0, 1.01)),
        'not a unit quaternion',
    ),
    (
        'quaternion_huge',
        ma.odometry_to_pose2d,
        lambda: _odometry(orientation=(1e200, 1e200, 0.0, 0.0)),
        'not a unit quaternion',
    ),
    (
        'position_nan',
        ma.odometry_to_pose2d,
        lambda: _odometry(position=(float('nan'), 0, 0)),
        'Odometry.pose.pose.position.x',
    ),
    (
        'position_inf',
        ma.odometry_to_pose2d,
        lambda: _odometry(position=(0, float('inf'), 0)),
        'Odometry.pose.pose.position.y',
    ),
    (
        'k_nan',
        ma.camera_info_to_intrinsics,
        lambda: _camera_info([np.nan] + [1.0] * 8),
        'CameraInfo.k',
    ),
    (
        'k_inf',
        ma.camera_info_to_intrinsics,
        lambda: _camera_info([1.0] * 8 + [np.inf]),
        'CameraInfo.k',
    ),
    ('k_zero', ma.camera_info_to_intrinsics, lambda: _camera_info([0.0] * 9), 'CameraInfo.k'),
    (
        'k_negative_fy',
        ma.camera_info_to_intrinsics,
        lambda: _camera_info([500, 0, 320, 0, -500, 240, 0, 0, 1]),
        'CameraInfo.k',
    ),
    (
        'k_short',
        ma.camera_info_to_intrinsics,
        lambda: BagCameraInfo(**{**_camera_info_fields(), 'k': np.ones(4)}),
        'CameraInfo.k',
    ),
    ('twist_nan', ma.twist_to_vw, _twist_nan, 'Twist.linear.x'),
    ('path_bad_pose', ma.path_to_poses2d, _path_with_bad_pose, 'Path.poses[1].pose.orientation'),
    ('path_not_a_path', ma.path_to_poses2d, lambda: Twist(), 'Path.poses'),
    ('time_nanosec_range', ma.stamp_to_ns, lambda: _time(1, 10**9), 'Time.nanosec'),
]


def test_corpus_is_large():
    assert len(CASES) >= 30
    assert len({case[0] for case in CASES}) == len(CASES)


@pytest.mark.parametrize(
    ('decoder', 'make', 'field'), [c[1:] for c in CASES], ids=[c[0] for c in CASES]
)
def test_malformed_message_raises_adapter_error_naming_field(decoder, make, field):
    msg = make()
    with pytest.raises(ma.AdapterError) as caught:
        decoder(msg)
    assert field in str(caught.value)
    assert isinstance(caught.value, ValueError)


@pytest.mark.parametrize(
    'make',
    [
        lambda: _image(height=16384, width=16384, step=3 * 16384, data=bytes(64)),
        lambda: _bag_image(
            height=16384,
            width=16384,
            step=2**32 - 1,
            encoding='32FC1',
            data=np.zeros(64, np.uint8),
        ),
        lambda: _compressed('png', _with_ihdr(PNG_RGB, 16384, 16384)),
        lambda: _compressed(
            '16UC1; compressedDepth', bytes(12) + _with_ihdr(PNG_DEPTH, 16384, 16384)
        ),
    ],
    ids=['raw_rgb', 'raw_depth_step', 'png', 'compressed_depth'],
)
def test_huge_declared_size_does_not_allocate(make):
    msg = make()
    decoder = (
        ma.image_to_depth
        if 'depth' in str(getattr(msg, 'format', '')) or (getattr(msg, 'encoding', '') == '32FC1')
        else ma.image_to_rgb
    )
    tracemalloc.start()
    start = time.perf_counter()
    with pytest.raises(ma.AdapterError):
        decoder(msg)
    elapsed_s = time.perf_counter() - start
    _, peak_bytes = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak_bytes < 2 * 1024 * 1024
    assert elapsed_s < 0.5


def test_error_message_reads_as_documented():
    with pytest.raises(ma.AdapterError) as caught:
        ma.image_to_rgb(_image(width=640, height=1, step=1919, data=bytes(1919)))
    assert str(caught.value).startswith(
        'Image.step: 1919 is shorter than one row (width 640 x 3 bytes = 1920)'
    )


_ENCODINGS = st.sampled_from(
    [
        'rgb8',
        'bgr8',
        'rgba8',
        'bgra8',
        'mono8',
        '16UC1',
        'mono16',
        '32FC1',
        'RGB8',
        ' bgr8 ',
        'yuv422',
        '',
        '8UC3',
    ]
)
_SIZES = st.one_of(st.integers(0, 12), st.sampled_from([16384, 16385, 2**31, 2**32 - 1, -1]))
_STEPS = st.one_of(st.integers(0, 60), st.sampled_from([2**32 - 1, 2**31, 3 * 16384]))


@settings(
    derandomize=True, max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(
    height=_SIZES,
    width=_SIZES,
    step=_STEPS,
    encoding=st.one_of(_ENCODINGS, st.text(max_size=6)),
    data=st.binary(max_size=300),
    is_bigendian=st.integers(0, 3),
)
def test_random_image_fields_raise_only_adapter_error(
    height, width, step, encoding, data, is_bigendian
):
    msg = _bag_image(
        height=height,
        width=width,
        step=step,
        encoding=encoding,
        is_bigendian=is_bigendian,
        data=np.frombuffer(data, np.uint8),
    )
    for decoder, ndim in ((ma.image_to_rgb, 3), (ma.image_to_depth, 2)):
        try:
            out = decoder(msg)
        except ma.AdapterError as exc:
            assert str(exc).split(':')[0].startswith('Image.')
        else:
            assert out.ndim == ndim and out.shape[:2] == (height, width)


_PREFIXES = st.sampled_from(
    [
        b'',
        PNG_RGB[:30],
        PNG_RGB,
        JPEG_RGB[:40],
        JPEG_RGB,
        bytes(12) + PNG_DEPTH[:30],
        bytes(12) + PNG_DEPTH,
        b'\xff\xd8',
    ]
)
_FORMATS = st.sampled_from(
    [
        'jpeg',
        'png',
        'rgb8; jpeg compressed bgr8',
        '16UC1; compressedDepth',
        '32FC1; compressedDepth png',
        '16UC1; png compressed mono16',
        '',
        'tiff',
        'mono16; compressedDepth rvl',
    ]
)


@settings(
    derandomize=True, max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow]
)
@given(fmt=_FORMATS, prefix=_PREFIXES, tail=st.binary(max_size=64), cut=st.integers(0, 400))
def test_random_compressed_bytes_raise_only_adapter_error(fmt, prefix, tail, cut):
    payload = (prefix + tail)[: max(cut, 0)] if cut < 200 else prefix + tail
    msg = _compressed(fmt, payload)
    for decoder in (ma.image_to_rgb, ma.image_to_depth):
        try:
            decoder(msg)
        except ma.AdapterError as exc:
            assert str(exc).startswith('CompressedImage.')


def test_quantised_header_round_trip():
    header = compressed_depth.pack_header(10100.0, -1009.0)
    quant_a, quant_b, rest = compressed_depth.split_header(
        np.frombuffer(header + b'xy', np.uint8), 'CompressedImage.data'
    )
    assert (quant_a, quant_b, rest.tobytes()) == (10100.0, -1009.0, b'xy')
