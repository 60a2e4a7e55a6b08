"""Embodiment geometry: obstacles under the body's constraints and footprint clearance.

Base frame (REP-103): x forward, y left, z up, origin on the ground under the robot's centre.
The body's footprint is the rectangle ``length`` (along the heading) x ``width`` (across it)
centred on the pose. Poses are ``(x_m, y_m, yaw_rad)``; a plan holds waypoints w1..wH with the
robot, w0, at the origin heading +x.

This module also re-exports the point-cloud, ground and occupancy helpers, so that
``from ea_nav_core.geometry import ...`` reaches every public geometry name.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.frames import points_in_poses, wrap_angle
from ea_nav_core.ground import fit_ground_ransac, ground_height, height_above_ground
from ea_nav_core.occupancy import (
    OccupancyGrid,
    as_obstacles_xy,
    clearance_field,
    dedupe_points,
)
from ea_nav_core.pointcloud import (
    CameraMount,
    camera_to_base,
    central_field_mask,
    depth_to_points,
    fuse_local_cloud,
)

__all__ = [
    'CameraMount',
    'OccupancyGrid',
    'camera_to_base',
    'central_field_mask',
    'clearance_field',
    'dedupe_points',
    'default_max_step_m',
    'densify_path',
    'depth_to_points',
    'fit_ground_ransac',
    'footprint_sdf',
    'fuse_local_cloud',
    'height_above_ground',
    'obstacle_mask',
    'obstacle_points',
    'trajectory_clearance',
    'trajectory_collides',
    'waypoint_clearance',
]

DEFAULT_MAX_YAW_STEP_RAD = math.radians(10.0)
_CHUNK = 1 << 21  # pose x obstacle pairs per block in the brute-force clearance


def obstacle_mask(points_xyz, embodiment: Embodiment, ground=None) -> np.ndarray:
    """(N,) bool: the points whose height above the ground is in ``(P_max, H]``.

    Lower points are traversable (a curb a Go2 steps over), higher ones overhead (a table a
    TurtleBot passes under). ``ground``: None (the base frame's z = 0 is the floor), a float
    (the floor's z in the base frame, metres) or a plane ``(normal, d)`` from
    :func:`fit_ground_ransac`. Non-finite points are never obstacles.
    """
    h = ground_height(points_xyz, ground)
    with np.errstate(invalid='ignore'):
        return (h > embodiment.max_traversable_height) & (h <= embodiment.height)


def obstacle_points(points_xyz, embodiment: Embodiment, ground=None) -> np.ndarray:
    """(M, 2) base-frame xy of the obstacle points (see :func:`obstacle_mask`).

    The xy are the points' own base-frame coordinates (not projected along a tilted ground
    normal: over a few metres the difference is far below a depth camera's noise).
    """
    p = np.asarray(points_xyz, dtype=np.float64)
    return p[obstacle_mask(p, embodiment, ground), :2].copy()


def footprint_sdf(local_xy: np.ndarray, half_length_m: float, half_width_m: float):
    """Signed distance of points given in the footprint's own frame to the rectangle
    ``|x| <= half_length_m, |y| <= half_width_m``: > 0 outside, < 0 inside. Shape ``(..., 2)``
    in, ``(...)`` out."""
    qx = np.abs(local_xy[..., 0]) - half_length_m
    qy = np.abs(local_xy[..., 1]) - half_width_m
    outside = np.hypot(np.maximum(qx, 0.0), np.maximum(qy, 0.0))
    return outside + np.minimum(np.maximum(qx, qy), 0.0)


def _poses(poses, name: str = 'poses') -> np.ndarray:
    p = np.asarray(poses, dtype=np.float64)
    if p.ndim == 1 and p.shape == (3,):
        p = p[None]
    if p.ndim != 2 or p.shape[1] != 3 or not np.all(np.isfinite(p)):
        raise ValueError(f'{name} must be finite (H, 3) (x_m, y_m, yaw_rad), got {p.shape}')
    return p


def pose_clearance(
    obstacles: np.ndarray, poses: np.ndarray, half_length_m: float, half_width_m: float
) -> np.ndarray:
    """Brute-force exact clearance, (N,) for (N, 3) poses and (M, 2) obstacles (validated)."""
    out = np.full(len(poses), np.inf)
    if len(obstacles) == 0 or len(poses) == 0:
        return out
    step = max(1, _CHUNK // len(obstacles))
    for start in range(0, len(poses), step):  # blocks of poses, not single points
        p = poses[start : start + step]
        local = points_in_poses(obstacles, p)  # (n, M, 2)
        out[start : start + step] = footprint_sdf(local, half_length_m, half_width_m).min(1)
    return out


def trajectory_clearance(obstacles_xy, poses, embodiment: Embodiment) -> np.ndarray:
    """(H,) signed distance in metres from the footprint at each pose to the nearest obstacle.

    ``obstacles_xy``: (M, 2) base-frame points; ``poses``: (H, 3) ``(x_m, y_m, yaw_rad)``.
    Exact point-to-oriented-rectangle distance, negative when a point lies inside the
    footprint (minus its depth to the nearest edge), 0 on the outline, +inf with no obstacles.
    """
    return pose_clearance(
        as_obstacles_xy(obstacles_xy),
        _poses(poses),
        embodiment.length / 2.0,
        embodiment.width / 2.0,
    )


def default_max_step_m(embodiment: Embodiment) -> float:
    """Path sampling step: half the body's smaller side, at most 0.1 m.

    Along a segment the body moves along its heading, so a point it sweeps over stays inside
    the footprint for ``length`` metres of travel; a step <= length/2 never misses it, and the
    sampled minimum clearance exceeds the continuous one by at most step/2.
    """
    return min(0.5 * min(embodiment.length, embodiment.width), 0.1)


def _key_poses(path: np.ndarray, start_pose) -> tuple[np.ndarray, np.ndarray]:
    """Key poses (B, K, 3) of a batch of paths and the waypoint index each key pose closes.

    xy paths: the body turns in place at each waypoint to the next segment's direction, then
    moves straight along it (heading = path tangent). Pose paths are followed as given.
    """
    B, H, D = path.shape
    if start_pose is None:
        if D == 3:
            return path.copy(), np.arange(H)
        if H == 1:
            return np.concatenate([path, np.zeros((B, 1, 1))], axis=2), np.zeros(1, np.int64)
        first = path[:, 1] - path[:, 0]
        yaw0 = np.arctan2(first[:, 1], first[:, 0])
        start = np.concatenate([path[:, 0], yaw0[:, None]], axis=1)
        key, tags = _key_poses(path[:, 1:], start)
        return key, np.concatenate([[0], tags[1:] + 1])
    start = np.broadcast_to(np.asarray(start_pose, dtype=np.float64), (B, 3))
    if D == 3:
        return np.concatenate([start[:, None], path], axis=1), np.concatenate([[0], np.arange(H)])
    pts = np.concatenate([start[:, None, :2], path], axis=1)  # (B, H + 1, 2)
    d = np.diff(pts, axis=1)  # (B, H, 2)
    heading = np.arctan2(d[..., 1], d[..., 0])
    still = np.hypot(d[..., 0], d[..., 1]) <= 1e-9
    if still.any():  # a repeated waypoint keeps the heading it arrived with
        prev = start[:, 2].copy()
        for i in range(H):  # loop over waypoints, not points
            heading[:, i] = np.where(still[:, i], prev, heading[:, i])
            prev = heading[:, i]
    key = np.empty((B, 2 * H + 1, 3))
    key[:, 0] = start
    key[:, 1::2, :2] = pts[:, :-1]
    key[:, 2::2, :2] = pts[:, 1:]
    key[:, 1::2, 2] = heading
    key[:, 2::2, 2] = heading
    tags = np.concatenate([[0], np.repeat(np.arange(H), 2)])
    return key, tags


def densify_path(
    path,
    *,
    start_pose=(0.0, 0.0, 0.0),
    max_step_m: float = 0.05,
    max_yaw_step_rad: float = DEFAULT_MAX_YAW_STEP_RAD,
):
    """Poses sampled along the continuous path: ``(dense (B, N, 3), tags (B, N))``.

    ``path``: waypoints (H, 2) / (B, H, 2) or poses (H, 3) / (B, H, 3) in the base frame.
    ``start_pose``: the robot's pose w0 prepended to every path (None: start at the first
    waypoint). Between key poses x, y and yaw are interpolated linearly (yaw the short way
    round) in equal steps of at most ``max_step_m`` and ``max_yaw_step_rad``. For xy paths the
    heading is the segment direction and the body turns in place at each waypoint (and at w0
    from the start yaw). The samples of a path depend on that path alone: in a batch, shorter
    paths are padded by repeating their last pose. ``tags[..., j]`` is the waypoint (0-based,
    0 = w1) whose piece of path sample j ends; sample 0 is the start itself. A 2-D ``path``
    gives ``dense`` (N, 3) and ``tags`` (N,).
    """
    p = np.asarray(path, dtype=np.float64)
    single = p.ndim == 2
    if single:
        p = p[None]
    if p.ndim != 3 or p.shape[-1] not in (2, 3) or p.shape[1] == 0:
        raise ValueError(
            f'path must be (H, 2) waypoints or (H, 3) poses (optionally batched), '
            f'got {np.shape(path)}'
        )
    if not np.all(np.isfinite(p)):
        raise ValueError('path holds non-finite values')
    if not (max_step_m > 0.0 and max_yaw_step_rad > 0.0):
        raise ValueError(
            f'max_step_m and max_yaw_step_rad must be > 0, got {max_step_m}, {max_yaw_step_rad}'
        )
    key, key_tags = _key_poses(p, start_pose)
    B, K = key.shape[:2]
    delta = np.diff(key, axis=1)  # (B, K - 1, 3)
    delta[..., 2] = wrap_angle(delta[..., 2])
    need = np.maximum(
        np.hypot(delta[..., 0], delta[..., 1]) / max_step_m,
        np.abs(delta[..., 2]) / max_yaw_step_rad,
    )
    counts = np.maximum(1, np.ceil(need - 1e-9).astype(np.int64))  # (B, K - 1)
    n_per = counts.sum(axis=1)  # samples after the start, per path
    N = int(n_per.max()) + 1
    flat = counts.ravel()
    seg = np.repeat(np.arange(flat.size), flat)  # flat (b, j) index of each sample
    b_of, j_of = np.divmod(seg, K - 1)
    first = np.cumsum(flat) - flat
    within = np.arange(seg.size) - first[seg]  # 0 .. count - 1 within its segment
    t = (within + 1) / flat[seg]
    row_first = np.cumsum(n_per) - n_per
    col = 1 + np.arange(seg.size) - row_first[b_of]
    last = np.arange(B), np.full(B, K - 1)
    dense = np.repeat(key[last][:, None, :], N, axis=1)  # padding: the final pose
    dense[:, 0] = key[:, 0]
    dense[b_of, col] = key[b_of, j_of] + t[:, None] * delta[b_of, j_of]
    dense[..., 2] = wrap_angle(dense[..., 2])
    tags = np.full((B, N), key_tags[-1], dtype=np.int64)
    tags[:, 0] = key_tags[0]
    tags[b_of, col] = key_tags[j_of + 1]
    return (dense[0], tags[0]) if single else (dense, tags)


def _densify_kwargs(embodiment: Embodiment, start_pose, max_step_m, max_yaw_step_rad) -> dict:
    return {
        'start_pose': start_pose,
        'max_step_m': default_max_step_m(embodiment) if max_step_m is None else max_step_m,
        'max_yaw_step_rad': (
            DEFAULT_MAX_YAW_STEP_RAD if max_yaw_step_rad is None else max_yaw_step_rad
        ),
    }


def trajectory_collides(
    obstacles_xy,
    path,
    embodiment: Embodiment,
    *,
    start_pose=(0.0, 0.0, 0.0),
    max_step_m: float | None = None,
    max_yaw_step_rad: float | None = None,
) -> bool:
    """True when the footprint touches or contains an obstacle anywhere on the continuous path.

    ``path``: waypoints w1..wH (H, 2) (the robot at ``start_pose`` = w0 is prepended; headings
    from the path tangent, turning in place at waypoints) or poses (H, 3). The path is sampled
    by :func:`densify_path` (default step :func:`default_max_step_m`, yaw step 10 degrees), so a
    straight segment that passes through an obstacle collides even when both ends are clear.
    Touching (clearance 0) counts as a collision.
    """
    kw = _densify_kwargs(embodiment, start_pose, max_step_m, max_yaw_step_rad)
    dense, _ = densify_path(path, **kw)
    return bool(np.min(trajectory_clearance(obstacles_xy, dense, embodiment)) <= 0.0)


def labels_from_pose_clearance(clear: np.ndarray, tags: np.ndarray, n_waypoints: int):
    """Per-waypoint minimum over each waypoint's piece of path: (..., H) from (..., N) samples.

    Waypoint i's piece runs from the pose at w_{i-1} (included) to w_i, so the minimum over all
    waypoints equals the minimum over the whole path.
    """
    clear = np.asarray(clear, dtype=np.float64)
    tags = np.broadcast_to(tags, clear.shape)
    out = np.empty(clear.shape[:-1] + (n_waypoints,))
    prev = np.concatenate([clear[..., :1], clear[..., :-1]], axis=-1)  # the sample before
    before = np.concatenate([np.full(tags.shape[:-1] + (1,), -1), tags[..., :-1]], axis=-1)
    for i in range(n_waypoints):  # loop over waypoints
        own = tags == i
        opening = own & (before != i)  # first sample of the piece: include the one before it
        out[..., i] = np.minimum(
            np.where(own, clear, np.inf).min(axis=-1), np.where(opening, prev, np.inf).min(axis=-1)
        )
    return out


def waypoint_clearance(
    obstacles_xy,
    path,
    embodiment: Embodiment,
    *,
    start_pose=(0.0, 0.0, 0.0),
    max_step_m: float | None = None,
    max_yaw_step_rad: float | None = None,
) -> np.ndarray:
    """(H,) per-waypoint distance label: the minimum footprint clearance over the continuous
    path from w_{i-1} to w_i (w0 the start pose), metres, negative when it collides.

    This is the Spatial Perception target: ``min(labels) <= 0`` exactly when
    :func:`trajectory_collides` is True with the same sampling.
    """
    kw = _densify_kwargs(embodiment, start_pose, max_step_m, max_yaw_step_rad)
    p = np.asarray(path, dtype=np.float64)
    dense, tags = densify_path(p, **kw)
    clear = trajectory_clearance(obstacles_xy, dense, embodiment)
    return labels_from_pose_clearance(clear, tags, p.shape[0])
