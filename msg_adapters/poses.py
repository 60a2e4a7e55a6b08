"""Odometry, Pose(Stamped), Twist(Stamped) and Path -> planar (x, y, yaw) and (v, w).

Planar means REP-103: x forward, y left, yaw counter-clockwise about z [rad].
"""

import math

import numpy as np

from msg_adapters.errors import AdapterError
from msg_adapters.fields import as_finite_float, get_field, has_field

UNIT_QUATERNION_TOLERANCE = 1e-3  # accepted | |q| - 1 |


def yaw_to_quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw_rad`` [rad] about z (the one implementation: the
    rest of the package reaches it through ``ea_nav_core.frames``)."""
    half = 0.5 * yaw_rad
    return 0.0, 0.0, math.sin(half), math.cos(half)


def quaternion_to_yaw(x: float, y: float, z: float, w: float, label: str = 'quaternion') -> float:
    """Yaw [rad] in (-pi, pi] of a unit quaternion (|q| within UNIT_QUATERNION_TOLERANCE of 1);
    AdapterError (a ValueError) naming ``label`` if it is not one."""
    norm = math.hypot(x, y, z, w)
    if abs(norm - 1.0) > UNIT_QUATERNION_TOLERANCE:
        raise AdapterError(
            f'{label}: not a unit quaternion (x={x}, y={y}, z={z}, w={w}, norm {norm:.6g})'
        )
    x, y, z, w = x / norm, y / norm, z / norm, w / norm
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def pose_fields_to_pose2d(pose, label: str) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/Pose-like object; `label` is its path in errors."""
    position = [
        as_finite_float(get_field(pose, f'position.{axis}', label), f'{label}.position.{axis}')
        for axis in 'xyz'
    ]
    quaternion = [
        as_finite_float(
            get_field(pose, f'orientation.{axis}', label), f'{label}.orientation.{axis}'
        )
        for axis in 'xyzw'
    ]
    return position[0], position[1], quaternion_to_yaw(*quaternion, f'{label}.orientation')


def odometry_to_pose2d(msg) -> tuple[float, float, float]:
    """(x [m], y [m], yaw [rad]) of nav_msgs/Odometry ``pose.pose`` (header frame, e.g. odom)."""
    return pose_fields_to_pose2d(get_field(msg, 'pose.pose', 'Odometry'), 'Odometry.pose.pose')


def pose_to_pose2d(msg) -> tuple[float, float, float]:
    """(x, y, yaw) of a geometry_msgs/PoseStamped or Pose."""
    if has_field(msg, 'position'):
        return pose_fields_to_pose2d(msg, 'Pose')
    return pose_fields_to_pose2d(get_field(msg, 'pose', 'PoseStamped'), 'PoseStamped.pose')


def twist_to_vw(msg) -> tuple[float, float]:
    """(v [m/s] = linear.x, w [rad/s] = angular.z) of a Twist, TwistStamped or Odometry."""
    if has_field(msg, 'linear'):
        twist, label = msg, 'Twist'
    elif has_field(msg, 'pose'):
        twist, label = get_field(msg, 'twist.twist', 'Odometry'), 'Odometry.twist.twist'
    else:
        twist, label = get_field(msg, 'twist', 'TwistStamped'), 'TwistStamped.twist'
    v = as_finite_float(get_field(twist, 'linear.x', label), f'{label}.linear.x')
    w = as_finite_float(get_field(twist, 'angular.z', label), f'{label}.angular.z')
    return v, w


def path_to_poses2d(msg) -> np.ndarray:
    """(N, 3) float64 rows (x, y, yaw) of a nav_msgs/Path, in its header frame."""
    poses = get_field(msg, 'poses', 'Path')
    try:
        items = list(poses)
    except TypeError:
        raise AdapterError(
            f'Path.poses: expected a sequence, found {type(poses).__name__}'
        ) from None
    out = np.empty((len(items), 3), dtype=np.float64)
    for index, stamped in enumerate(items):
        label = f'Path.poses[{index}].pose'
        out[index] = pose_fields_to_pose2d(
            get_field(stamped, 'pose', f'Path.poses[{index}]'), label
        )
    return out
