"""A synthetic RealSense-style recording: a robot driving down a corridor towards a box.

Rendered with numpy alone (per-pixel ray / plane and ray / box intersections), written with
`msg_adapters.bags.BagWriter`. Usage::

    python -m ea_nav_core.bagtools.synthetic OUT --seconds 3

Scene, odom frame (REP-103: x forward along the corridor, y left, z up, metres): flat ground at
z = 0 (0.5 m checker), walls at y = +-1.0 m, 1.2 m high, an end wall at x = 8 m, and a
0.4 x 0.6 x 0.5 m box centred on x = 3.2 m, y = 0. The robot starts at the origin facing +x and
drives at 0.2 m/s; base_link -> camera: 0.1 m forward, 0.3 m up, level. Depth is the optical-z
distance in millimetres (16UC1, 0 = no return: sky); the depth image is registered to the colour
image (same intrinsics). The goal (odom frame) is x = 5 m, y = 0, behind the box.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from msg_adapters import builders
from msg_adapters.bag_jazzy import QOS_LATCHED, QOS_SENSOR_DATA
from msg_adapters.bags import BAG_EPOCH_NS, BagWriter, bag_metadata, jazzy_typestore
from msg_adapters.topics import (
    COLOR_FRAME,
    DEPTH_FRAME,
    ODOM_FRAME,
    TOPIC_CAMERA_INFO,
    TOPIC_DEPTH,
    TOPIC_GOAL,
    TOPIC_ODOM,
    TOPIC_RGB,
)

# odometry pose and twist covariance (x, y, z, roll, pitch, yaw): a wheel base's, roughly
ODOM_COVARIANCE = np.diag([1e-4, 1e-4, 1e-6, 1e-6, 1e-6, 1e-4]).reshape(-1)


@dataclass(frozen=True)
class Scene:
    corridor_half_width_m: float = 1.0
    wall_height_m: float = 1.2
    end_wall_x_m: float = 8.0
    box_min_m: tuple[float, float, float] = (3.0, -0.3, 0.0)
    box_max_m: tuple[float, float, float] = (3.4, 0.3, 0.5)
    camera_forward_m: float = 0.1  # base_link -> camera optical centre, x
    camera_height_m: float = 0.3  # base_link -> camera optical centre, z
    max_depth_m: float = 10.0


@dataclass(frozen=True)
class Camera:
    width: int = 160
    height: int = 120
    fx: float = 120.0
    fy: float = 120.0

    @property
    def cx(self) -> float:
        return (self.width - 1) / 2.0

    @property
    def cy(self) -> float:
        return (self.height - 1) / 2.0


_COLOURS = {  # (dark, light) checker colours, RGB
    'ground': ((90, 90, 90), (150, 150, 150)),
    'wall': ((60, 90, 160), (110, 150, 210)),
    'end': ((40, 130, 60), (90, 190, 110)),
    'box': ((170, 60, 30), (230, 130, 50)),
}
_SKY = np.array((200, 220, 240), dtype=np.uint8)


def render_rgbd(
    x_m: float, y_m: float, yaw_rad: float, camera: Camera, scene: Scene
) -> tuple[np.ndarray, np.ndarray]:
    """(H, W, 3) uint8 RGB and (H, W) uint16 depth [mm] seen from base pose (x, y, yaw) in odom."""
    u, v = np.meshgrid(np.arange(camera.width), np.arange(camera.height))
    # Ray directions in the camera optical frame (x right, y down, z forward), z component 1,
    # so the ray parameter t is the optical-z depth.
    dx_opt = (u - camera.cx) / camera.fx
    dy_opt = (v - camera.cy) / camera.fy
    # Optical -> camera body (x forward, y left, z up), then yaw into odom.
    fwd, left, up = np.ones_like(dx_opt), -dx_opt, -dy_opt
    c, s = np.cos(yaw_rad), np.sin(yaw_rad)
    dir_x = c * fwd - s * left
    dir_y = s * fwd + c * left
    dir_z = up
    ox = x_m + c * scene.camera_forward_m
    oy = y_m + s * scene.camera_forward_m
    oz = scene.camera_height_m

    shape = dx_opt.shape
    best_t = np.full(shape, np.inf)
    surface = np.full(shape, '', dtype=object)
    hit_a = np.zeros(shape)  # texture coordinates on the hit surface [m]
    hit_b = np.zeros(shape)

    def consider(t: np.ndarray, valid: np.ndarray, name: str, a: np.ndarray, b: np.ndarray):
        closer = valid & (t > 1e-6) & (t < best_t)
        best_t[closer] = t[closer]
        surface[closer] = name
        hit_a[closer] = a[closer]
        hit_b[closer] = b[closer]

    with np.errstate(divide='ignore', invalid='ignore'):
        t = -oz / dir_z  # ground plane z = 0
        consider(t, dir_z < 0, 'ground', ox + t * dir_x, oy + t * dir_y)
        for wall_y in (scene.corridor_half_width_m, -scene.corridor_half_width_m):
            t = (wall_y - oy) / dir_y
            hz = oz + t * dir_z
            valid = (dir_y != 0) & (hz >= 0) & (hz <= scene.wall_height_m)
            consider(t, valid, 'wall', ox + t * dir_x, hz)
        t = (scene.end_wall_x_m - ox) / dir_x
        hz = oz + t * dir_z
        hy = oy + t * dir_y
        valid = (dir_x > 0) & (hz >= 0) & (hz <= scene.wall_height_m)
        consider(t, valid & (np.abs(hy) <= scene.corridor_half_width_m), 'end', hy, hz)
        # Box: slab method over the three axes.
        lo = np.array(scene.box_min_m)
        hi = np.array(scene.box_max_m)
        t_near = np.full(shape, -np.inf)
        t_far = np.full(shape, np.inf)
        for origin, direction, a_lo, a_hi in zip(
            (ox, oy, oz), (dir_x, dir_y, dir_z), lo, hi, strict=True
        ):
            t1 = (a_lo - origin) / direction
            t2 = (a_hi - origin) / direction
            t_near = np.maximum(t_near, np.nan_to_num(np.minimum(t1, t2), nan=-np.inf))
            t_far = np.minimum(t_far, np.nan_to_num(np.maximum(t1, t2), nan=np.inf))
        valid = t_near <= t_far
        hx = ox + t_near * dir_x
        hy = oy + t_near * dir_y
        hz = oz + t_near * dir_z
        consider(t_near, valid, 'box', hx + hy, hz)

    rgb = np.empty((*shape, 3), dtype=np.uint8)
    rgb[:] = _SKY
    cell_m = {'ground': 0.5, 'wall': 0.25, 'end': 0.25, 'box': 0.1}
    for name, (dark, light) in _COLOURS.items():
        mask = surface == name
        size = cell_m[name]
        parity = (np.floor(hit_a / size) + np.floor(hit_b / size)).astype(np.int64) % 2
        colours = np.where(parity[..., None] == 0, np.array(dark), np.array(light))
        # Distance shading keeps surfaces apart in the image: 100 % at 0 m, 60 % at 8 m.
        shade = np.clip(1.0 - 0.05 * best_t, 0.6, 1.0)[..., None]
        rgb[mask] = (colours * shade)[mask].astype(np.uint8)
    depth_m = np.where(np.isfinite(best_t) & (best_t <= scene.max_depth_m), best_t, 0.0)
    depth_mm = np.round(depth_m * 1000.0).astype(np.uint16)
    return rgb, depth_mm


def write_corridor_bag(
    out: Path | str,
    seconds: float = 3.0,
    *,
    speed_mps: float = 0.2,
    camera_rate_hz: float = 15.0,
    odom_rate_hz: float = 30.0,
    camera: Camera | None = None,
    scene: Scene | None = None,
    goal_xy_m: tuple[float, float] = (5.0, 0.0),
) -> dict[str, int]:
    """Render and write the recording to `out` (a new rosbag2 MCAP directory); returns counts."""
    if seconds <= 0 or camera_rate_hz <= 0 or odom_rate_hz <= 0:
        raise ValueError(
            f'seconds, camera_rate_hz and odom_rate_hz must be > 0, got {seconds}, '
            f'{camera_rate_hz}, {odom_rate_hz}'
        )
    camera = camera or Camera()
    scene = scene or Scene()
    typestore = jazzy_typestore()
    events: list[tuple[int, int, str]] = [(BAG_EPOCH_NS, 0, TOPIC_GOAL)]
    for rate, order, kind in ((odom_rate_hz, 1, TOPIC_ODOM), (camera_rate_hz, 2, 'camera')):
        frames = round(seconds * rate)  # 3 s at 15 Hz: 45 frames, stamps k / rate
        events += [(BAG_EPOCH_NS + round(k * 1e9 / rate), order, kind) for k in range(frames)]
    events.sort()

    custom = bag_metadata(
        'ea_nav_core.bagtools.synthetic', seconds=f'{seconds:g}', speed_mps=f'{speed_mps:g}'
    )
    # offered QoS as a RealSense / base driver offers it (sensor data), a latched goal
    qos = {t: QOS_SENSOR_DATA for t in (TOPIC_RGB, TOPIC_DEPTH, TOPIC_CAMERA_INFO, TOPIC_ODOM)}
    qos[TOPIC_GOAL] = QOS_LATCHED
    with BagWriter(out, typestore=typestore, custom_data=custom, qos=qos) as writer:
        for stamp_ns, _, kind in events:
            x_m = speed_mps * (stamp_ns - BAG_EPOCH_NS) * 1e-9
            for topic, msg in _messages(
                kind, stamp_ns, x_m, speed_mps, goal_xy_m, camera, scene, typestore
            ):
                writer.write(topic, stamp_ns, msg)
        counts = dict(writer.message_counts)
    return counts


def _messages(kind, stamp_ns, x_m, speed_mps, goal_xy_m, camera, scene, types):
    """(topic, message) pairs of one event: the goal, an odometry message, or a camera frame
    (RGB, 16UC1 depth, camera info) seen from (x_m, 0) heading +x."""
    if kind == TOPIC_GOAL:
        return [(TOPIC_GOAL, builders.pose_stamped(*goal_xy_m, 0.0, stamp_ns, ODOM_FRAME, types))]
    if kind == TOPIC_ODOM:
        odom = builders.odometry(
            x_m, 0.0, 0.0, speed_mps, 0.0, stamp_ns, types=types, covariance=ODOM_COVARIANCE
        )
        return [(TOPIC_ODOM, odom)]
    rgb, depth_mm = render_rgbd(x_m, 0.0, 0.0, camera, scene)
    K = np.array([[camera.fx, 0, camera.cx], [0, camera.fy, camera.cy], [0, 0, 1]], np.float64)
    info = builders.intrinsics_to_camera_info(
        K, camera.width, camera.height, stamp_ns, COLOR_FRAME, types
    )
    depth = builders.depth_to_image(depth_mm / 1000.0, stamp_ns, DEPTH_FRAME, types=types)
    return [
        (TOPIC_RGB, builders.rgb_to_image(rgb, stamp_ns, COLOR_FRAME, types=types)),
        (TOPIC_DEPTH, depth),
        (TOPIC_CAMERA_INFO, info),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m ea_nav_core.bagtools.synthetic',
        description='Write a synthetic RGB-D corridor recording (rosbag2 MCAP directory).',
    )
    parser.add_argument('out', type=Path, help='output bag directory (must not exist)')
    parser.add_argument('--seconds', type=float, default=3.0, help='duration [s]')
    parser.add_argument('--speed', type=float, default=0.2, help='forward speed [m/s]')
    parser.add_argument('--camera-rate', type=float, default=15.0, help='RGB-D rate [Hz]')
    parser.add_argument('--odom-rate', type=float, default=30.0, help='odometry rate [Hz]')
    parser.add_argument('--width', type=int, default=160, help='image width [px]')
    parser.add_argument('--height', type=int, default=120, help='image height [px]')
    parser.add_argument('--focal', type=float, default=120.0, help='fx = fy [px]')
    args = parser.parse_args(argv)
    camera = Camera(width=args.width, height=args.height, fx=args.focal, fy=args.focal)
    counts = write_corridor_bag(
        args.out,
        args.seconds,
        speed_mps=args.speed,
        camera_rate_hz=args.camera_rate,
        odom_rate_hz=args.odom_rate,
        camera=camera,
    )
    size = sum(f.stat().st_size for f in args.out.iterdir())
    summary = ', '.join(f'{topic}: {n}' for topic, n in sorted(counts.items()))
    print(f'wrote {args.out} ({size / 1e6:.2f} MB): {summary}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
