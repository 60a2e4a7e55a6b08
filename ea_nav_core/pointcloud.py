"""Depth images to points, camera optical frame to robot base frame, and multi-frame fusion.

Frames (REP-103 / REP-105):
- camera optical: x right, y down, z forward (the depth image's own frame);
- base: x forward, y left, z up, origin on the ground under the robot's centre;
- odom: the world frame the odometry poses ``(x, y, yaw)`` are expressed in (planar motion).

All lengths are metres, all angles radians.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ea_nav_core.embodiment import RobotProfile, robot_profile

__all__ = [
    'CameraMount',
    'base_to_camera',
    'camera_to_base',
    'central_field_mask',
    'depth_to_points',
    'fuse_local_cloud',
    'fuse_with_flags',
    'optical_to_base_rotation',
]

# Rotation taking camera-optical axes to a camera "body" frame that looks along +x
# (x forward = optical z, y left = -optical x, z up = -optical y).
_BODY_FROM_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _check_intrinsics(K) -> np.ndarray:
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise ValueError(f'camera intrinsics K must be a finite (3, 3) matrix, got {K.shape}')
    if K[0, 0] <= 0.0 or K[1, 1] <= 0.0:
        raise ValueError(f'camera intrinsics K: fx and fy must be > 0, got {K[0, 0]}, {K[1, 1]}')
    return K


def _pixel_rays(shape: tuple[int, int], K: np.ndarray, stride: int) -> np.ndarray:
    """(h', w', 3) rays with z = 1 for the pixel centres kept by ``stride`` (optical frame)."""
    h, w = shape
    v = np.arange(0, h, stride, dtype=np.float64)
    u = np.arange(0, w, stride, dtype=np.float64)
    fx, skew, cx = K[0, 0], K[0, 1], K[0, 2]
    fy, cy = K[1, 1], K[1, 2]
    y_n = (v - cy) / fy  # (h',)
    x_n = (u[None, :] - cx - skew * y_n[:, None]) / fx  # (h', w')
    rays = np.empty((v.size, u.size, 3))
    rays[..., 0] = x_n
    rays[..., 1] = y_n[:, None]
    rays[..., 2] = 1.0
    return rays


def _check_stride(stride) -> int:
    if isinstance(stride, bool) or not isinstance(stride, (int, np.integer)) or stride < 1:
        raise ValueError(f'stride must be an integer >= 1, got {stride!r}')
    return int(stride)


def central_field_mask(shape: tuple[int, int], fraction: float = 0.6) -> np.ndarray:
    """(h, w) bool, True on the central ``fraction`` of the rows and of the columns.

    The paper fits the ground to "valid depth points from the central field of view": the
    image borders carry the most lens distortion and depth noise.
    """
    if not 0.0 < fraction <= 1.0:
        raise ValueError(f'central fraction must be in (0, 1], got {fraction!r}')
    h, w = shape
    mask = np.zeros((h, w), dtype=bool)
    r0 = int(math.floor(h * (1.0 - fraction) / 2.0))
    c0 = int(math.floor(w * (1.0 - fraction) / 2.0))
    mask[r0 : h - r0, c0 : w - c0] = True
    return mask


def depth_to_points(depth_m, K, stride: int = 1, *, mask=None, max_depth_m: float | None = None):
    """Back-project a depth image to (N, 3) float64 points in the camera optical frame.

    ``depth_m``: (H, W) metres along the optical z axis; NaN, inf and values <= 0 are dropped,
    and so are values above ``max_depth_m`` when given. ``K``: (3, 3) pinhole intrinsics (pixel
    centres at integer coordinates, as in sensor_msgs/CameraInfo). ``stride`` keeps every
    stride-th row and column. ``mask``: optional (H, W) bool, pixels to keep.
    """
    depth = np.asarray(depth_m, dtype=np.float64)
    if depth.ndim != 2 or depth.size == 0:
        raise ValueError(f'depth_m must be a non-empty (H, W) image, got shape {depth.shape}')
    K = _check_intrinsics(K)
    stride = _check_stride(stride)
    z = depth[::stride, ::stride]
    valid = np.isfinite(z) & (z > 0.0)
    if max_depth_m is not None:
        valid &= z <= max_depth_m
    if mask is not None:
        mask = np.asarray(mask, dtype=bool)
        if mask.shape != depth.shape:
            raise ValueError(f'mask must have the depth shape {depth.shape}, got {mask.shape}')
        valid &= mask[::stride, ::stride]
    rays = _pixel_rays(depth.shape, K, stride)
    return rays[valid] * z[valid][:, None]


@dataclass(frozen=True)
class CameraMount:
    """Where the depth camera sits on the robot, in the base frame.

    ``height_m``: optical centre above the ground; ``pitch_rad``: positive looks down;
    ``x_m``, ``y_m``: optical centre ahead of / left of the robot centre; ``yaw_rad``: positive
    looks left. Roll is taken as zero (camera rows level with the floor).
    """

    height_m: float
    pitch_rad: float
    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0

    def __post_init__(self) -> None:
        for name in ('height_m', 'pitch_rad', 'x_m', 'y_m', 'yaw_rad'):
            value = getattr(self, name)
            if isinstance(value, bool) or not math.isfinite(float(value)):
                raise ValueError(f'camera mount {name} must be a finite number, got {value!r}')
            object.__setattr__(self, name, float(value))
        if abs(self.pitch_rad) >= math.pi / 2:
            raise ValueError(
                f'camera mount pitch_rad must be within (-pi/2, pi/2), got {self.pitch_rad!r}'
            )

    @classmethod
    def from_profile(cls, profile: RobotProfile | str) -> CameraMount:
        """The mount of a shipped robot profile (camera over the robot centre)."""
        if isinstance(profile, str):
            profile = robot_profile(profile)
        return cls(
            height_m=profile.camera_height, pitch_rad=math.radians(profile.camera_pitch_deg)
        )

    @property
    def translation_m(self) -> np.ndarray:
        return np.array([self.x_m, self.y_m, self.height_m])


def optical_to_base_rotation(mount: CameraMount) -> np.ndarray:
    """(3, 3) R with p_base = R @ p_optical + mount.translation_m."""
    cp, sp = math.cos(mount.pitch_rad), math.sin(mount.pitch_rad)
    cy, sy = math.cos(mount.yaw_rad), math.sin(mount.yaw_rad)
    pitch = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])  # about +y, down > 0
    yaw = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    return yaw @ pitch @ _BODY_FROM_OPTICAL


def camera_to_base(points, mount: CameraMount) -> np.ndarray:
    """(N, 3) camera-optical points to the base frame (x forward, y left, z up, ground z=0)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'points must be (N, 3), got {p.shape}')
    return p @ optical_to_base_rotation(mount).T + mount.translation_m


def base_to_camera(points, mount: CameraMount) -> np.ndarray:
    """(N, 3) base-frame points to the camera optical frame (the inverse of
    :func:`camera_to_base`)."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'points must be (N, 3), got {p.shape}')
    return (p - mount.translation_m) @ optical_to_base_rotation(mount)


def _check_poses(poses, n: int, name: str = 'poses_odom') -> np.ndarray:
    poses = np.asarray(poses, dtype=np.float64)
    if poses.shape != (n, 3) or not np.all(np.isfinite(poses)):
        raise ValueError(
            f'{name} must be finite (T, 3) (x_m, y_m, yaw_rad) with T = {n} '
            f'frames, got shape {poses.shape}'
        )
    return poses


def fuse_with_flags(
    depths,
    K,
    mount: CameraMount,
    poses_odom,
    ref_index: int = 0,
    *,
    stride: int = 1,
    max_depth_m: float | None = None,
    central_fraction: float | None = None,
):
    """:func:`fuse_local_cloud` that also returns an (N,) bool "central field of view" flag.

    The flag marks points from the central ``central_fraction`` of each image (all False when
    ``central_fraction`` is None); the ground fit uses them.
    """
    depth = np.asarray(depths, dtype=np.float64)
    if depth.ndim == 2:
        depth = depth[None]
    if depth.ndim != 3 or depth.shape[0] == 0 or depth.shape[1] == 0 or depth.shape[2] == 0:
        raise ValueError(f'depths must be a non-empty (T, H, W) stack, got {depth.shape}')
    T = depth.shape[0]
    K = _check_intrinsics(K)
    stride = _check_stride(stride)
    poses = _check_poses(poses_odom, T)
    if not -T <= ref_index < T:
        raise ValueError(f'ref_index {ref_index} outside the {T} frames')
    z = depth[:, ::stride, ::stride]  # (T, h', w')
    valid = np.isfinite(z) & (z > 0.0)
    if max_depth_m is not None:
        valid &= z <= max_depth_m
    if central_fraction is not None:
        central = central_field_mask(depth.shape[1:], central_fraction)[::stride, ::stride]
    else:
        central = np.zeros(z.shape[1:], dtype=bool)
    rays = _pixel_rays(depth.shape[1:], K, stride).reshape(-1, 3)  # (P, 3)
    R = optical_to_base_rotation(mount)
    rays_base = rays @ R.T  # (P, 3): base-frame offset per metre of optical depth
    # Pose of each frame's base in the reference base frame (planar).
    ref = poses[ref_index]
    c0, s0 = math.cos(ref[2]), math.sin(ref[2])
    dx, dy = poses[:, 0] - ref[0], poses[:, 1] - ref[1]
    rel_yaw = poses[:, 2] - ref[2]
    cr, sr = np.cos(rel_yaw)[:, None], np.sin(rel_yaw)[:, None]  # (T, 1)
    t = mount.translation_m
    # p_ref = Rz(rel_yaw) (rays_base * z + t) + rel_xy, per frame (T, P).
    off_x = cr[:, 0] * t[0] - sr[:, 0] * t[1] + c0 * dx + s0 * dy
    off_y = sr[:, 0] * t[0] + cr[:, 0] * t[1] - s0 * dx + c0 * dy
    keep = valid.reshape(T, -1)
    # The per-pixel products run in float32 (sub-micrometre at 10 m, 2.5x faster); the cloud
    # is returned in float64.
    f32 = np.float32
    zf = z.reshape(T, -1).astype(f32)
    rb = rays_base.astype(f32)
    cr, sr = cr.astype(f32), sr.astype(f32)
    out = np.empty((int(keep.sum()), 3))
    ax = cr * rb[None, :, 0] - sr * rb[None, :, 1]  # (T, P)
    ay = sr * rb[None, :, 0] + cr * rb[None, :, 1]
    out[:, 0] = (ax * zf + off_x.astype(f32)[:, None])[keep]
    out[:, 1] = (ay * zf + off_y.astype(f32)[:, None])[keep]
    out[:, 2] = (rb[None, :, 2] * zf + f32(t[2]))[keep]
    flags = np.broadcast_to(central.reshape(1, -1), keep.shape)[keep]
    return out, flags


def fuse_local_cloud(
    depths,
    K,
    mount: CameraMount,
    poses_odom,
    ref_index: int = 0,
    *,
    stride: int = 1,
    max_depth_m: float | None = None,
) -> np.ndarray:
    """Fuse T depth frames into one (N, 3) cloud in the base frame of frame ``ref_index``.

    ``depths``: (T, H, W) metres (NaN / <= 0 invalid), all taken with intrinsics ``K`` and
    camera ``mount``. ``poses_odom``: (T, 3) base pose ``(x_m, y_m, yaw_rad)`` of each frame in
    the odom frame. Motion is taken as planar (no roll/pitch of the base), which is what
    wheeled and legged indoor robots report in nav_msgs/Odometry on flat floors.
    """
    points, _ = fuse_with_flags(
        depths, K, mount, poses_odom, ref_index, stride=stride, max_depth_m=max_depth_m
    )
    return points
