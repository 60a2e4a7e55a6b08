"""Risk Trajectory Augmentation throughput: source frames per second on one core.

Each source frame: 8 fused 64x64 depth frames -> RANSAC ground -> obstacles -> pool of
19 rotations x ``num_scales`` scales -> continuous-path collision checks -> labels of the
risk samples (feasible bins over rotations up to +-90 degrees) and of the recorded plan.
Scenes are random corridors with boxes, ray-cast to depth before the clock starts.

    python benchmarks/augment_throughput.py [--frames 300] [--scenes 20] [--robot go2]

Prints frames/s and the share of time in each step. Target: >= 200 frames/s on one core.
"""

from __future__ import annotations

import os

for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ.setdefault(_var, '1')

import argparse  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from ea_nav_core.augment import RiskAugmentConfig, risk_trajectory_augmentation  # noqa: E402
from ea_nav_core.embodiment import robot_profile  # noqa: E402
from ea_nav_core.pointcloud import CameraMount, optical_to_base_rotation  # noqa: E402

SHAPE = (64, 64)
K = np.array([[45.0, 0.0, 31.5], [0.0, 45.0, 31.5], [0.0, 0.0, 1.0]])


def _render(boxes, pose, mount: CameraMount) -> np.ndarray:
    """Depth (metres) of axis-aligned boxes and the floor z = 0 from base pose (x, y, yaw)."""
    v, u = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]].astype(float)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    d = rays @ (yaw @ optical_to_base_rotation(mount)).T
    o = yaw @ mount.translation_m + np.array([pose[0], pose[1], 0.0])
    with np.errstate(divide='ignore', invalid='ignore'):
        best = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        for box in boxes:
            lo, hi = np.array(box[0::2]), np.array(box[1::2])
            t1, t2 = (lo - o) / d, (hi - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            best = np.where((far >= near) & (near > 0) & (near < best), near, best)
    return np.where(np.isfinite(best), best, np.nan)


def make_scene(rng: np.random.Generator, mount: CameraMount):
    """(depths (8, 64, 64), poses (8, 3), plan (8, 2)) of a random corridor with boxes."""
    half = rng.uniform(0.8, 1.6)
    boxes = [(-1.0, 9.0, half, half + 0.2, 0.0, 2.0), (-1.0, 9.0, -half - 0.2, -half, 0.0, 2.0)]
    for _ in range(rng.integers(1, 4)):
        x, y = rng.uniform(1.0, 4.0), rng.uniform(-half + 0.2, half - 0.2)
        w, h = rng.uniform(0.2, 0.5, size=2)
        boxes.append((x, x + w, y - h / 2, y + h / 2, 0.0, rng.uniform(0.1, 0.8)))
    curve = rng.uniform(-0.08, 0.08)
    step = rng.uniform(0.2, 0.4)
    t = np.arange(1, 9) * step
    plan = np.c_[t, curve * t**2]
    headings = np.arctan2(2 * curve * t, 1.0)
    poses = np.c_[np.r_[0.0, plan[:-1, 0]], np.r_[0.0, plan[:-1, 1]], np.r_[0.0, headings[:-1]]]
    depths = np.stack([_render(boxes, p, mount) for p in poses])
    return depths, poses, plan


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--frames', type=int, default=300, help='source frames to time')
    parser.add_argument('--scenes', type=int, default=20, help='distinct random scenes')
    parser.add_argument('--robot', default='go2', help='robot profile for body and camera')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    cv2.setNumThreads(1)
    profile = robot_profile(args.robot)
    mount = CameraMount.from_profile(profile)
    body = profile.embodiment
    rng = np.random.default_rng(args.seed)
    scenes = [make_scene(rng, mount) for _ in range(args.scenes)]
    cfg = RiskAugmentConfig()
    for depths, poses, plan in scenes[:3]:  # warm-up (imports, caches)
        risk_trajectory_augmentation(depths, K, mount, poses, plan, body, 0, cfg)
    timings: dict[str, float] = {}
    n_risk = n_cand = 0
    start = time.perf_counter()
    cpu_start = time.process_time()
    for i in range(args.frames):
        depths, poses, plan = scenes[i % len(scenes)]
        res = risk_trajectory_augmentation(depths, K, mount, poses, plan, body, i, cfg, timings)
        n_risk += len(res.risk_samples)
        n_cand += res.n_candidates
    elapsed = time.perf_counter() - start
    cpu_s = time.process_time() - cpu_start
    cpu = platform.processor() or platform.machine()
    try:
        with open('/proc/cpuinfo') as f:
            cpu = next(line.split(':', 1)[1].strip() for line in f if 'model name' in line)
    except (OSError, StopIteration):
        pass
    print(f'machine: {cpu} ({os.cpu_count()} cores visible; timed on one thread)')
    print(
        f'robot {args.robot}: body {body.as_vector().tolist()}, {args.frames} source frames '
        f'of 8 x {SHAPE[0]}x{SHAPE[1]} depth, {cfg.num_scales} scales x 19 rotations'
    )
    print(
        f'throughput: {args.frames / elapsed:.1f} source frames/s '
        f'({1e3 * elapsed / args.frames:.2f} ms/frame), {n_risk / args.frames:.2f} risk '
        f'samples/frame, {n_cand / args.frames:.0f} candidates/frame'
    )
    print(
        f'cpu time: {args.frames / cpu_s:.1f} source frames per CPU-second '
        f'({1e3 * cpu_s / args.frames:.2f} ms/frame; differs from wall time when the '
        'machine is shared)'
    )
    total = sum(timings.values())
    for name, t in timings.items():
        print(f'  {name:<17} {100 * t / total:5.1f} %  {1e3 * t / args.frames:.3f} ms/frame')
    rate = args.frames / cpu_s
    print(f'target >= 200 frames/s per core (CPU time): {"met" if rate >= 200 else "NOT met"}')


if __name__ == '__main__':
    main()
