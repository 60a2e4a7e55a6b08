"""Training records from rosbag2 recordings (the topics of docs/DESIGN.md), read without ROS.

Topics (relative names as docs/DESIGN.md; a leading '/' in the bag is fine):
``camera/color/image_raw`` (or ``.../compressed``), ``camera/depth/image_rect_raw``,
``camera/color/camera_info``, ``odom``.

Resampling: the recording is put on a uniform grid of ``dt_s`` (0.1 s, the simulator's step)
from the first instant every stream has a message to the last odometry message. At each grid
time the latest RGB and depth frame not newer than it are taken (header stamps; a frame older
than ``max_frame_age_s`` ends the usable span, since a camera gap would teach stale input); the
odometry pose is linearly interpolated (yaw on the circle). Images are resized to
``image_size`` (depth with nearest neighbour so invalid pixels stay NaN) and K is scaled.

Future trajectory and actions come from odometry (``samples.build_sample``); a bag has no goal,
so every sample's goal is a hindsight goal. Embodiment: per bag, a robot preset name
(``turtlebot4``, ``go2``, ...; it also gives the camera mount) or ``L,W,H,P_max`` metres (then
the mount comes from ``camera_height_m`` / ``camera_pitch_rad``).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import cv2
import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment

__all__ = ['BAG_TOPICS', 'load_bag_record', 'load_bag_records', 'parse_embodiment_spec']

BAG_TOPICS = {
    'rgb': 'camera/color/image_raw',
    'rgb_compressed': 'camera/color/image_raw/compressed',
    'depth': 'camera/depth/image_rect_raw',
    'info': 'camera/color/camera_info',
    'odom': 'odom',
}


def parse_embodiment_spec(spec: str) -> tuple[Embodiment, float | None, float | None]:
    """'go2' -> (body, camera height m, camera pitch rad); 'L,W,H,P' -> (body, None, None)."""
    spec = spec.strip()
    if spec in ROBOT_PROFILES:
        prof = ROBOT_PROFILES[spec]
        return prof.embodiment, prof.camera_height, float(np.deg2rad(prof.camera_pitch_deg))
    try:
        values = [float(v) for v in spec.split(',')]
    except ValueError:
        values = []
    if len(values) != 4:
        raise ValueError(
            f'bag embodiment {spec!r} is neither a robot preset '
            f'{sorted(ROBOT_PROFILES)} nor four numbers L,W,H,P_max in metres'
        )
    return Embodiment(*values), None, None


def _stamp_ns(msg, fallback: int) -> int:
    from msg_adapters import stamp_to_ns

    try:
        ns = stamp_to_ns(msg.header)
    except Exception:
        return fallback
    return ns if ns > 0 else fallback


def _interp_pose(times: np.ndarray, poses: np.ndarray, grid: np.ndarray) -> np.ndarray:
    x = np.interp(grid, times, poses[:, 0])
    y = np.interp(grid, times, poses[:, 1])
    yaw_unwrapped = np.unwrap(poses[:, 2])
    yaw = np.interp(grid, times, yaw_unwrapped)
    yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
    return np.stack([x, y, yaw], axis=1).astype(np.float32)


def load_bag_record(
    path: str | Path,
    embodiment: str,
    image_size: int = 64,
    dt_s: float = 0.1,
    camera_height_m: float | None = None,
    camera_pitch_rad: float | None = None,
    category: str = 'bag',
    max_frame_age_s: float = 0.5,
) -> EpisodeRecord:
    from msg_adapters import (
        camera_info_to_intrinsics,
        image_to_depth,
        image_to_rgb,
        odometry_to_pose2d,
    )
    from msg_adapters.bags import open_bag

    body, mount_h, mount_p = parse_embodiment_spec(embodiment)
    cam_h = camera_height_m if camera_height_m is not None else mount_h
    cam_p = camera_pitch_rad if camera_pitch_rad is not None else mount_p
    if cam_h is None or cam_p is None:
        raise ValueError(
            f'bag {path}: embodiment {embodiment!r} gives no camera mount; pass '
            'camera_height_m and camera_pitch_rad'
        )
    rgb_t, rgb = [], []
    depth_t, depth = [], []
    odom_t, odom = [], []
    K, info_size = None, None
    names = {v: k for k, v in BAG_TOPICS.items()}
    with open_bag(path, list(BAG_TOPICS.values())) as bag:
        for topic, log_ns, msg in bag:
            kind = names.get(topic.lstrip('/'))
            ns = _stamp_ns(msg, log_ns)
            if kind in ('rgb', 'rgb_compressed'):
                rgb_t.append(ns)
                rgb.append(
                    cv2.resize(
                        image_to_rgb(msg), (image_size, image_size), interpolation=cv2.INTER_AREA
                    )
                )
            elif kind == 'depth':
                d = image_to_depth(msg)
                depth_t.append(ns)
                depth.append(
                    cv2.resize(
                        d, (image_size, image_size), interpolation=cv2.INTER_NEAREST
                    ).astype(np.float16)
                )
            elif kind == 'info' and K is None:
                K = camera_info_to_intrinsics(msg)
                info_size = (int(msg.width), int(msg.height))
            elif kind == 'odom':
                odom_t.append(ns)
                odom.append(odometry_to_pose2d(msg))
    for name, seq in (('rgb', rgb_t), ('depth', depth_t), ('odom', odom_t)):
        if len(seq) < 2:
            raise ValueError(
                f'bag {path}: topic {BAG_TOPICS[name]!r} has {len(seq)} messages, need at least 2'
            )
    if K is None:
        raise ValueError(f'bag {path}: no {BAG_TOPICS["info"]!r} message, intrinsics unknown')
    # resizing maps pixel centres: u' + 0.5 = (u + 0.5) * s (the convention of CameraInfo)
    sx, sy = image_size / info_size[0], image_size / info_size[1]
    K = np.array(
        [
            [K[0, 0] * sx, K[0, 1] * sx, (K[0, 2] + 0.5) * sx - 0.5],
            [0.0, K[1, 1] * sy, (K[1, 2] + 0.5) * sy - 0.5],
            [0.0, 0.0, 1.0],
        ]
    )

    rgb_t, depth_t, odom_t = (np.asarray(v, np.int64) for v in (rgb_t, depth_t, odom_t))
    order = np.argsort(odom_t, kind='stable')
    odom_t, odom = odom_t[order], np.asarray(odom, np.float64)[order]
    t0 = max(rgb_t.min(), depth_t.min(), odom_t.min())
    step_ns = int(round(dt_s * 1e9))
    grid = np.arange(t0, odom_t.max() + 1, step_ns, dtype=np.int64)
    ri = np.searchsorted(rgb_t, grid, side='right') - 1
    di = np.searchsorted(depth_t, grid, side='right') - 1
    age_ns = np.maximum(grid - rgb_t[ri], grid - depth_t[di])
    stale = np.nonzero(age_ns > max_frame_age_s * 1e9)[0]
    n = int(stale[0]) if len(stale) else len(grid)
    if n < 2:
        raise ValueError(f'bag {path}: fewer than 2 grid steps with fresh camera frames')
    grid, ri, di = grid[:n], ri[:n], di[:n]
    pose = _interp_pose((odom_t - t0) / 1e9, odom, (grid - t0) / 1e9)
    from ea_nav_core.data.samples import poses_to_actions

    action = np.zeros((n, 2), np.float32)
    action[:-1] = poses_to_actions(pose, dt_s)
    return EpisodeRecord(
        rgb=np.stack([rgb[i] for i in ri]),
        depth=np.stack([depth[i] for i in di]),
        pose=pose,
        action=action,
        embodiment=body.as_vector(),
        intrinsics=K,
        camera_height_m=float(cam_h),
        camera_pitch_rad=float(cam_p),
        dt_s=dt_s,
        goal_odom=None,
        category=category,
        source=str(path),
    )


def load_bag_records(
    paths: Sequence[str | Path],
    embodiments: Sequence[str],
    category: str = '',
    image_size: int = 64,
    dt_s: float = 0.1,
) -> list[EpisodeRecord]:
    """One record per bag; ``embodiments`` has one spec per bag, or one for all."""
    if len(embodiments) == 1:
        embodiments = list(embodiments) * len(paths)
    if len(embodiments) != len(paths):
        raise ValueError(
            f'--bag-embodiment needs one value per bag or one for all: '
            f'{len(paths)} bags, {len(embodiments)} embodiments'
        )
    return [
        load_bag_record(p, e, image_size=image_size, dt_s=dt_s, category=category or 'bag')
        for p, e in zip(paths, embodiments, strict=True)
    ]
