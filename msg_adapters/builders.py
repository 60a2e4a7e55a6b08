"""numpy -> ROS messages, for the node, the sim bridge, the bag recorder and synthetic bags.

Every builder takes ``types``: None for rclpy message classes, or a rosbags Typestore for
rosbags dataclasses (what ``Typestore.serialize_cdr`` writes to a bag). All of them go
through :func:`msg_adapters.factory.new_message`, so both kinds are built by the same code.
Stamps are integer nanoseconds; frames are named by the caller (``msg_adapters.topics`` holds
the package's frame names). Sensors: images, depth, camera info, odometry. Commands and plans:
Twist(Stamped), PoseStamped, Path. Visualisation and health: Marker(Array), DiagnosticArray.
"""

import math

import cv2
import numpy as np

from msg_adapters import compressed_depth
from msg_adapters.errors import AdapterError
from msg_adapters.factory import byte_sequence, float64_sequence, new_message
from msg_adapters.poses import yaw_to_quaternion
from msg_adapters.stamps import ns_to_stamp, stamp_to_ns
from msg_adapters.topics import BASE_FRAME, ODOM_FRAME

__all__ = [
    'depth_to_compressed_depth',
    'depth_to_image',
    'diagnostic_array',
    'diagnostic_status',
    'intrinsics_to_camera_info',
    'line_strip_marker',
    'marker_array',
    'ns_to_stamp',
    'odometry',
    'path_msg',
    'path_yaws',
    'pose_stamped',
    'rgb_to_compressed',
    'rgb_to_image',
    'sphere_list_marker',
    'stamp_to_ns',
    'transform_stamped',
    'twist',
    'twist_stamped',
]

# encoding -> (channels, cv2 conversion from RGB or None)
_FROM_RGB = {
    'rgb8': (3, None),
    'bgr8': (3, cv2.COLOR_RGB2BGR),
    'rgba8': (4, cv2.COLOR_RGB2RGBA),
    'bgra8': (4, cv2.COLOR_RGB2BGRA),
    'mono8': (1, cv2.COLOR_RGB2GRAY),
}
_DEPTH_BYTES = {'16UC1': 2, 'mono16': 2, '32FC1': 4}
_MAX_MM = 65535


def _header(types, stamp_ns: int, frame_id: str):
    if not isinstance(frame_id, str):
        raise AdapterError(f'frame_id: expected a string, found {type(frame_id).__name__}')
    return new_message(
        types, 'std_msgs/msg/Header', stamp=ns_to_stamp(stamp_ns, types), frame_id=frame_id
    )


def _finite(value, name: str) -> float:
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise AdapterError(f'{name}: expected a number, found {value!r}') from None
    if not math.isfinite(number):
        raise AdapterError(f'{name}: {number} is not finite')
    return number


def _check_rgb(rgb) -> np.ndarray:
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8 or 0 in rgb.shape:
        raise AdapterError(f'rgb: expected (H, W, 3) uint8, found {rgb.shape} {rgb.dtype}')
    return rgb


def _check_depth(depth_m) -> np.ndarray:
    depth = np.asarray(depth_m)
    if depth.ndim != 2 or depth.dtype.kind != 'f' or 0 in depth.shape:
        raise AdapterError(f'depth_m: expected (H, W) floats, found {depth.shape} {depth.dtype}')
    return depth


def _sized(types, msgtype: str, stamp_ns, frame_id, height, width, **fields):
    """An Image or CameraInfo: a header, height and width [px], and ``fields``."""
    header = _header(types, stamp_ns, frame_id)
    return new_message(
        types, msgtype, header=header, height=int(height), width=int(width), **fields
    )


def _image(types, stamp_ns, frame_id, encoding: str, pixels: np.ndarray):
    height, width = pixels.shape[:2]
    return _sized(
        types,
        'sensor_msgs/msg/Image',
        stamp_ns,
        frame_id,
        height,
        width,
        encoding=encoding,
        is_bigendian=0,
        step=int(pixels.nbytes // height),
        data=byte_sequence(types, pixels.view(np.uint8)),
    )


def _compressed(types, stamp_ns, frame_id, fmt: str, payload: bytes):
    return new_message(
        types,
        'sensor_msgs/msg/CompressedImage',
        header=_header(types, stamp_ns, frame_id),
        format=fmt,
        data=byte_sequence(types, np.frombuffer(payload, dtype=np.uint8)),
    )


def _encode(ext: str, image: np.ndarray, params: list[int]) -> bytes:
    ok, encoded = cv2.imencode(ext, image, params)
    if not ok:
        raise AdapterError(f'image: OpenCV could not encode {image.shape} as {ext}')
    return encoded.tobytes()


def rgb_to_image(rgb, stamp_ns: int, frame_id: str, encoding: str = 'rgb8', types=None):
    """sensor_msgs/Image of an (H, W, 3) uint8 RGB array, tightly packed rows."""
    rgb = _check_rgb(rgb)
    if encoding not in _FROM_RGB:
        raise AdapterError(f'encoding: {encoding!r} is not one of {", ".join(_FROM_RGB)}')
    conversion = _FROM_RGB[encoding][1]
    pixels = rgb if conversion is None else cv2.cvtColor(rgb, conversion)
    return _image(types, stamp_ns, frame_id, encoding, np.ascontiguousarray(pixels))


def rgb_to_compressed(
    rgb, stamp_ns: int, frame_id: str, fmt: str = 'jpeg', quality: int = 90, types=None
):
    """sensor_msgs/CompressedImage as image_transport's compressed publisher writes it
    (format 'rgb8; jpeg compressed bgr8'). `quality` is the JPEG quality 0-100; png ignores it
    (lossless)."""
    rgb = _check_rgb(rgb)
    codec = {'jpeg': 'jpeg', 'jpg': 'jpeg', 'png': 'png'}.get(fmt)
    if codec is None:
        raise AdapterError(f"fmt: {fmt!r} is not 'jpeg' or 'png'")
    if isinstance(quality, bool) or not 0 <= int(quality) <= 100:
        raise AdapterError(f'quality: {quality!r} is outside [0, 100]')
    bgr = cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR)
    if codec == 'jpeg':
        payload = _encode('.jpg', bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    else:
        payload = _encode('.png', bgr, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    return _compressed(types, stamp_ns, frame_id, f'rgb8; {codec} compressed bgr8', payload)


def _depth_to_mm(depth: np.ndarray) -> np.ndarray:
    """uint16 millimetres; invalid (NaN, inf, <= 0) and beyond 65.535 m become 0."""
    with np.errstate(invalid='ignore', over='ignore'):
        mm = np.rint(depth.astype(np.float64) * 1000.0)
        valid = np.isfinite(mm) & (mm > 0) & (mm <= _MAX_MM)
    return np.where(valid, mm, 0).astype('<u2')


def depth_to_image(depth_m, stamp_ns: int, frame_id: str, encoding: str = '16UC1', types=None):
    """sensor_msgs/Image of an (H, W) depth map [m]: 16UC1/mono16 in mm (NaN -> 0) or 32FC1."""
    depth = _check_depth(depth_m)
    if encoding not in _DEPTH_BYTES:
        raise AdapterError(f'encoding: {encoding!r} is not one of {", ".join(_DEPTH_BYTES)}')
    pixels = _depth_to_mm(depth) if _DEPTH_BYTES[encoding] == 2 else depth.astype('<f4')
    return _image(types, stamp_ns, frame_id, encoding, np.ascontiguousarray(pixels))


def depth_to_compressed_depth(
    depth_m,
    stamp_ns: int,
    frame_id: str,
    types=None,
    *,
    encoding: str = '16UC1',
    depth_max_m: float = compressed_depth.DEFAULT_DEPTH_MAX_M,
    depth_quantization: float = compressed_depth.DEFAULT_DEPTH_QUANTIZATION,
):
    """CompressedImage in compressed_depth_image_transport's format (ConfigHeader + PNG).

    16UC1 (default) is lossless at 1 mm. 32FC1 stores quantised inverse depth (see
    :mod:`msg_adapters.compressed_depth`); depth beyond `depth_max_m` becomes invalid.
    """
    depth = _check_depth(depth_m)
    if encoding == '16UC1':
        header, values = compressed_depth.pack_header(), _depth_to_mm(depth)
    elif encoding == '32FC1':
        if not (depth_max_m > 0 and depth_quantization > 0):
            raise AdapterError('depth_max_m, depth_quantization: both must be > 0')
        quant_a, quant_b = compressed_depth.quantisation(depth_max_m, depth_quantization)
        header = compressed_depth.pack_header(quant_a, quant_b)
        values = compressed_depth.m_to_inverse_depth(depth, quant_a, quant_b, depth_max_m)
    else:
        raise AdapterError(f"encoding: {encoding!r} is not '16UC1' or '32FC1'")
    payload = header + _encode('.png', values, [cv2.IMWRITE_PNG_COMPRESSION, 1])
    return _compressed(types, stamp_ns, frame_id, f'{encoding}; compressedDepth png', payload)


def intrinsics_to_camera_info(
    K, width: int, height: int, stamp_ns: int, frame_id: str, types=None
):
    """sensor_msgs/CameraInfo of a pinhole camera without distortion (plumb_bob, d = 0)."""
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or not (K[0, 0] > 0 and K[1, 1] > 0):
        raise AdapterError(f'K: expected a finite (3, 3) matrix with fx, fy > 0, found {K}')
    projection = np.zeros((3, 4))
    projection[:, :3] = K
    return _sized(
        types,
        'sensor_msgs/msg/CameraInfo',
        stamp_ns,
        frame_id,
        height,
        width,
        distortion_model='plumb_bob',
        d=float64_sequence(types, np.zeros(5)),
        k=K.reshape(9).copy(),
        r=np.eye(3).reshape(9),
        p=projection.reshape(12),
    )


def _vector3(types, x=0.0, y=0.0, z=0.0):
    return new_message(types, 'geometry_msgs/msg/Vector3', x=x, y=y, z=z)


def twist(v: float, w: float, types=None):
    """geometry_msgs/Twist with linear.x = v [m/s] and angular.z = w [rad/s] (base frame)."""
    return new_message(
        types,
        'geometry_msgs/msg/Twist',
        linear=_vector3(types, x=_finite(v, 'v')),
        angular=_vector3(types, z=_finite(w, 'w')),
    )


def twist_stamped(v: float, w: float, stamp_ns: int, frame_id: str, types=None):
    """geometry_msgs/TwistStamped of :func:`twist`."""
    return new_message(
        types,
        'geometry_msgs/msg/TwistStamped',
        header=_header(types, stamp_ns, frame_id),
        twist=twist(v, w, types),
    )


def _child_frame_id(value) -> str:
    """``value`` as a message's child_frame_id; ``AdapterError`` naming the field otherwise."""
    if not isinstance(value, str):
        raise AdapterError(f'child_frame_id: expected a string, found {value!r}')
    return value


def transform_stamped(parent: str, child: str, stamp_ns: int, xyz, quaternion_xyzw, types=None):
    """geometry_msgs/TransformStamped ``parent -> child``: translation ``xyz`` [m] and rotation
    ``quaternion_xyzw`` of the child frame in the parent (header.frame_id is the parent)."""
    tx, ty, tz = (_finite(v, 'translation') for v in xyz)
    qx, qy, qz, qw = (_finite(v, 'rotation') for v in quaternion_xyzw)
    return new_message(
        types,
        'geometry_msgs/msg/TransformStamped',
        header=_header(types, stamp_ns, parent),
        child_frame_id=_child_frame_id(child),
        transform=new_message(
            types,
            'geometry_msgs/msg/Transform',
            translation=_vector3(types, x=tx, y=ty, z=tz),
            rotation=new_message(types, 'geometry_msgs/msg/Quaternion', x=qx, y=qy, z=qz, w=qw),
        ),
    )


def _pose(types, x: float, y: float, yaw_rad: float):
    qx, qy, qz, qw = yaw_to_quaternion(_finite(yaw_rad, 'yaw'))
    return new_message(
        types,
        'geometry_msgs/msg/Pose',
        position=new_message(
            types, 'geometry_msgs/msg/Point', x=_finite(x, 'x'), y=_finite(y, 'y'), z=0.0
        ),
        orientation=new_message(types, 'geometry_msgs/msg/Quaternion', x=qx, y=qy, z=qz, w=qw),
    )


def pose_stamped(x: float, y: float, yaw: float, stamp_ns: int, frame_id: str, types=None):
    """geometry_msgs/PoseStamped at (x [m], y [m]) heading yaw [rad] in `frame_id`."""
    return new_message(
        types,
        'geometry_msgs/msg/PoseStamped',
        header=_header(types, stamp_ns, frame_id),
        pose=_pose(types, x, y, yaw),
    )


def path_yaws(waypoints_xy: np.ndarray) -> np.ndarray:
    """Heading [rad] of each waypoint along the path: the direction to the next waypoint; the
    last one keeps the previous heading; repeated points keep the heading before them (0 for
    a path that never moves)."""
    count = len(waypoints_xy)
    if count < 2:
        return np.zeros(count)
    steps = np.diff(waypoints_xy, axis=0)
    moves = np.hypot(steps[:, 0], steps[:, 1]) > 1e-9
    yaws = np.arctan2(steps[:, 1], steps[:, 0])
    if not moves.any():
        return np.zeros(count)
    # carry the last moving segment's heading over repeated points (forward fill)
    last_moving = np.maximum.accumulate(np.where(moves, np.arange(len(moves)), -1))
    first = int(np.argmax(moves))
    filled = yaws[np.where(last_moving >= 0, last_moving, first)]
    return np.append(filled, filled[-1])


def path_msg(waypoints_xy, stamp_ns: int, frame_id: str, types=None, *, start_xy=None):
    """nav_msgs/Path through (N, 2) waypoints [m] in `frame_id`, yaw along the path.

    Without ``start_xy`` each pose heads to the next waypoint (:func:`path_yaws`). With it (the
    point the path leaves from, not itself a pose: the robot at (0, 0) for a plan in the base
    frame) each pose heads the way it was reached: from ``start_xy`` for the first.
    """
    points = _waypoints(waypoints_xy, 'waypoints_xy')
    if start_xy is None:
        yaws = path_yaws(points)
    else:
        start = _waypoints(np.reshape(np.asarray(start_xy, dtype=np.float64), (1, -1)), 'start_xy')
        yaws = path_yaws(np.concatenate([start, points]))[:-1]
    poses = [
        pose_stamped(x, y, yaw, stamp_ns, frame_id, types)
        for (x, y), yaw in zip(points.tolist(), yaws.tolist(), strict=True)
    ]
    return new_message(
        types, 'nav_msgs/msg/Path', header=_header(types, stamp_ns, frame_id), poses=poses
    )


def _waypoints(waypoints_xy, name: str) -> np.ndarray:
    points = np.asarray(waypoints_xy, dtype=np.float64)
    if points.ndim != 2 or points.shape[1] != 2 or not np.all(np.isfinite(points)):
        raise AdapterError(f'{name}: expected finite (N, 2) metres, found shape {points.shape}')
    return points


def odometry(
    x: float,
    y: float,
    yaw: float,
    v: float,
    w: float,
    stamp_ns: int,
    frame_id: str = ODOM_FRAME,
    child_frame_id: str = BASE_FRAME,
    types=None,
    *,
    covariance=None,
):
    """nav_msgs/Odometry: pose (x, y, yaw) in `frame_id`, twist (v, w) in `child_frame_id`.

    ``covariance``: 36 values (row-major 6 x 6) for both the pose and the twist; zeros if None.
    """
    child_frame_id = _child_frame_id(child_frame_id)
    cov = np.zeros(36) if covariance is None else np.asarray(covariance, dtype=np.float64)
    if cov.shape != (36,) or not np.all(np.isfinite(cov)):
        raise AdapterError(f'covariance: expected 36 finite numbers, found shape {cov.shape}')
    return new_message(
        types,
        'nav_msgs/msg/Odometry',
        header=_header(types, stamp_ns, frame_id),
        child_frame_id=child_frame_id,
        pose=new_message(
            types,
            'geometry_msgs/msg/PoseWithCovariance',
            pose=_pose(types, x, y, yaw),
            covariance=cov.copy(),
        ),
        twist=new_message(
            types,
            'geometry_msgs/msg/TwistWithCovariance',
            twist=twist(v, w, types),
            covariance=cov.copy(),
        ),
    )


# ---------------------------------------------------------------- visualisation and health
def _point(types, x: float, y: float, z: float = 0.0):
    return new_message(types, 'geometry_msgs/msg/Point', x=float(x), y=float(y), z=float(z))


def _colour(types, rgba, name: str):
    values = [_finite(v, name) for v in rgba]
    if len(values) != 4 or not all(0.0 <= v <= 1.0 for v in values):
        raise AdapterError(f'{name}: expected (r, g, b, a) in [0, 1], found {tuple(rgba)!r}')
    r, g, b, a = values
    return new_message(types, 'std_msgs/msg/ColorRGBA', r=r, g=g, b=b, a=a)


def _marker(types, kind: str, points, place: tuple, **fields):
    """A Marker of ``kind`` through ``points``; ``place``: (ns, id, stamp_ns, frame_id)."""
    ns, marker_id, stamp_ns, frame_id = place
    return new_message(
        types,
        'visualization_msgs/msg/Marker',
        header=_header(types, stamp_ns, frame_id),
        ns=ns,
        id=int(marker_id),
        type=_MARKER_TYPES[kind],
        action=0,  # ADD
        pose=_pose(types, 0.0, 0.0, 0.0),  # identity: the points are in `frame_id`
        points=[_point(types, x, y) for x, y in _waypoints(points, 'points_xy').tolist()],
        **fields,
    )


_MARKER_TYPES = {'line_strip': 4, 'sphere_list': 7}  # visualization_msgs/Marker constants


def sphere_list_marker(
    points_xy,
    colours_rgba,
    ns: str,
    marker_id: int,
    diameter_m: float,
    stamp_ns,
    frame_id,
    types=None,
):
    """visualization_msgs/Marker SPHERE_LIST: a sphere of ``diameter_m`` at each (N, 2) point
    [m] on z = 0 of ``frame_id``, each with its own (r, g, b, a) colour in [0, 1]."""
    colours = [_colour(types, c, f'colours_rgba[{i}]') for i, c in enumerate(colours_rgba)]
    if len(colours) != len(points_xy):
        raise AdapterError(
            f'colours_rgba: {len(colours)} colours for {len(points_xy)} points (one each)'
        )
    size = _finite(diameter_m, 'diameter_m')
    scale = _vector3(types, size, size, size)
    place = (ns, marker_id, stamp_ns, frame_id)
    return _marker(types, 'sphere_list', points_xy, place, scale=scale, colors=colours)


def line_strip_marker(
    points_xy,
    colour_rgba,
    ns: str,
    marker_id: int,
    width_m: float,
    stamp_ns,
    frame_id,
    types=None,
):
    """visualization_msgs/Marker LINE_STRIP through (N, 2) points [m] on z = 0 of
    ``frame_id``, ``width_m`` wide, one (r, g, b, a) colour in [0, 1]."""
    scale = _vector3(types, x=_finite(width_m, 'width_m'))
    colour = _colour(types, colour_rgba, 'colour_rgba')
    place = (ns, marker_id, stamp_ns, frame_id)
    return _marker(types, 'line_strip', points_xy, place, scale=scale, color=colour)


def marker_array(markers, types=None):
    """visualization_msgs/MarkerArray of ``markers`` (from the marker builders)."""
    return new_message(types, 'visualization_msgs/msg/MarkerArray', markers=list(markers))


DIAGNOSTIC_LEVELS = (0, 1, 2, 3)  # OK, WARN, ERROR, STALE (diagnostic_msgs/DiagnosticStatus)


def diagnostic_status(
    level: int, name: str, message: str, values: dict, hardware_id: str = '', types=None
):
    """diagnostic_msgs/DiagnosticStatus; ``level`` 0 OK, 1 WARN, 2 ERROR, 3 STALE (an int or
    an IntEnum), ``values`` key -> value, both written as strings in their order."""
    if isinstance(level, bool) or int(level) not in DIAGNOSTIC_LEVELS:
        raise AdapterError(f'level: expected one of {DIAGNOSTIC_LEVELS}, found {level!r}')
    pairs = [
        new_message(types, 'diagnostic_msgs/msg/KeyValue', key=str(k), value=str(v))
        for k, v in values.items()
    ]
    return new_message(
        types,
        'diagnostic_msgs/msg/DiagnosticStatus',
        # a `byte` field: rclpy takes bytes of length 1, rosbags an int
        level=bytes([int(level)]) if types is None else int(level),
        name=str(name),
        message=str(message),
        hardware_id=str(hardware_id),
        values=pairs,
    )


def diagnostic_array(statuses, stamp_ns: int, types=None):
    """diagnostic_msgs/DiagnosticArray of ``statuses`` (:func:`diagnostic_status`) at
    ``stamp_ns``; the header frame is empty, as diagnostic aggregators expect."""
    return new_message(
        types,
        'diagnostic_msgs/msg/DiagnosticArray',
        header=_header(types, stamp_ns, ''),
        status=list(statuses),
    )
