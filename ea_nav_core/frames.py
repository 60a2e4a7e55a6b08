"""Planar frame maths: odom <-> base points, yaw <-> quaternion, the angle wrap. No ROS.

Frames (REP-103): ``odom`` is the world frame of the odometry (x, y in metres); the robot's
base frame has its origin at the robot, x forward, y left. A pose is (x [m], y [m], yaw [rad])
of the base in odom, yaw counter-clockwise from the odom x axis. Points are (..., 2) arrays
or pairs in metres.

The package has one copy of each of these: the node, the ROS layer and the core import them
from here. The quaternion pair is implemented in ``msg_adapters.poses`` and re-exported here
unchanged: ``msg_adapters`` decodes and builds quaternions itself and, being the lowest layer,
may not import ``ea_nav_core`` (docs/DESIGN.md, "Layers").
"""

from __future__ import annotations

import math

import numpy as np

from msg_adapters.poses import quaternion_to_yaw, yaw_to_quaternion

__all__ = [
    'base_to_odom',
    'integrate_unicycle',
    'odom_to_base',
    'points_in_poses',
    'quaternion_to_yaw',
    'wrap_angle',
    'yaw_to_quaternion',
]


def wrap_angle(angle_rad):
    """``angle_rad`` [rad] wrapped into [-pi, pi); a float or an array of any shape."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def integrate_unicycle(x: float, y: float, yaw: float, v: float, w: float, dt_s: float):
    """Exact constant-(v, w) arc over ``dt_s``: returns (x, y, yaw), yaw wrapped (the simulator's
    body and the depth guard's sweep both step with it)."""
    if abs(w) < 1e-9:
        return x + v * dt_s * math.cos(yaw), y + v * dt_s * math.sin(yaw), yaw
    yaw_new = yaw + w * dt_s
    r = v / w
    return (
        x + r * (math.sin(yaw_new) - math.sin(yaw)),
        y - r * (math.cos(yaw_new) - math.cos(yaw)),
        wrap_angle(yaw_new),
    )


def _pose(pose_odom) -> tuple[float, float, float, float]:
    x, y, yaw = (float(v) for v in pose_odom)
    return x, y, math.cos(yaw), math.sin(yaw)


def odom_to_base(points_odom_xy, pose_odom) -> np.ndarray:
    """Points (..., 2) [m] in odom, expressed in the base frame of ``pose_odom`` = (x [m],
    y [m], yaw [rad]): the inverse of :func:`base_to_odom`. Returns float64 (..., 2)."""
    x, y, c, s = _pose(pose_odom)
    p = np.asarray(points_odom_xy, dtype=np.float64)
    dx, dy = p[..., 0] - x, p[..., 1] - y
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)


def base_to_odom(points_base_xy, pose_odom) -> np.ndarray:
    """Points (..., 2) [m] in the base frame of ``pose_odom`` = (x [m], y [m], yaw [rad]),
    expressed in odom: rotated by yaw, then shifted by (x, y). Returns float64 (..., 2)."""
    x, y, c, s = _pose(pose_odom)
    p = np.asarray(points_base_xy, dtype=np.float64)
    px, py = p[..., 0], p[..., 1]
    return np.stack([x + c * px - s * py, y + s * px + c * py], axis=-1)


def points_in_poses(points_odom_xy, poses_odom) -> np.ndarray:
    """Batched :func:`odom_to_base`: points (N, K, 2) (or (K, 2), shared by every pose) [m] in
    odom, each row expressed in the base frame of its own pose of (N, 3) ``poses_odom``.
    Returns float64 (N, K, 2)."""
    p = np.asarray(poses_odom, dtype=np.float64).reshape(-1, 3)
    o = np.asarray(points_odom_xy, dtype=np.float64)
    if o.ndim == 2:
        o = o[None]
    c, s = np.cos(p[:, 2])[:, None], np.sin(p[:, 2])[:, None]
    dx, dy = o[..., 0] - p[:, 0, None], o[..., 1] - p[:, 1, None]
    return np.stack([c * dx + s * dy, -s * dx + c * dy], axis=-1)
