"""Expert episodes written to disk for training, and the command line that makes them.

``python -m ea_nav_core.sim.episodes OUT --n 100 --kinds easy,hard,indoor,gap --seed 0``

One ``episode_NNNNN.npz`` (five-digit index; ``np.savez_compressed``, no pickles) per
episode; episode i is the same for the same (seed, i) whatever else is generated, and files
already present are skipped (each is written under a temporary name and renamed, so a
killed run leaves no torn file). Keys (T recorded steps, S = image_size, M boxes):

- ``rgb`` (T, S, S, 3) uint8, ``depth`` (T, S, S) float16 metres (z-depth, NaN invalid)
- ``pose`` (T, 3) float32 odom x_m, y_m, yaw_rad when the frame was taken (odom = world at
  the start, see ``simulator.py``); ``true_pose`` (T, 3) the same in the world frame
- ``action`` (T, 2) float32 (v m/s, w rad/s) the expert commanded at that step (already within
  the body's speed and acceleration limits; (0, 0) on the final, arrived step)
- ``step_index`` (T,) int32 control step of each record (0, k, 2k ... with ``frame_every`` k)
- ``goal_odom`` (2,) float32, ``embodiment`` (4,) float32 [L, W, H, P_max] m,
  ``limits`` (4,) float32 [v_max m/s, w_max rad/s, a_v m/s^2, a_w rad/s^2]
- ``intrinsics`` (3, 3) float64, ``hfov_deg``, ``camera_height`` m, ``camera_pitch_rad``
  (positive looks down), ``camera_forward_m`` (ahead of the base centre)
- ``dt`` control step (0.1 s), ``frame_dt`` = dt * frame_every
- ``world_kind``, ``world_seed``, ``category`` (str), ``route`` (str, '' when the world has no
  labelled routes or none was visited), ``success``, ``collided`` (bool)
- ``obstacles`` (M, 8) float32 rows [cx, cy, cz, hx, hy, hz, yaw_rad, pattern] (world frame box
  centre, half sizes, yaw; pattern 0 solid, 1 stripes, 2 checker)
"""

from __future__ import annotations

import argparse
import dataclasses
import math
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tqdm import tqdm

from ea_nav_core.atomic_files import write_npz_atomic
from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.sim.body import OdometryDrift
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix
from ea_nav_core.sim.catalogue import CATEGORIES, SCALED_ROBOT, sample_body
from ea_nav_core.sim.expert import Expert
from ea_nav_core.sim.simulator import CONTROL_DT_S, Simulator
from ea_nav_core.sim.worlds import WORLD_KINDS, World, make_world, route_taken

__all__ = [
    'EpisodeSpec',
    'episode_spec',
    'spec_world',
    'rollout_expert',
    'episode_metadata',
    'generate_episodes',
    'main',
]

DEFAULT_KINDS = ('easy', 'hard', 'indoor', 'gap')


@dataclass(frozen=True)
class EpisodeSpec:
    """What episode ``index`` of a run contains; drawn from (seed, index) alone."""

    index: int
    kind: str
    world_seed: int
    body: RobotProfile
    start_yaw_rad: float | None = None  # None: the world's own start heading


def episode_spec(
    seed: int,
    index: int,
    kinds,
    categories,
    max_tries: int = 10,
    random_heading_prob: float = 0.0,
    pairs=(),
) -> EpisodeSpec:
    """Kind, world seed and randomised body of episode ``index``; retries worlds without a path.

    Kind and category are drawn independently from ``kinds`` and ``categories``, or, when
    ``pairs`` (``(kind, category)`` tuples) is given, together as one pair of it: a mix can then
    put a body in the world kind where its size decides the route. With probability
    ``random_heading_prob`` the start heading is uniform in [-pi, pi) instead of the world's
    (roughly towards the goal): the expert then shows turning on the spot and choosing a way
    from any heading. 0 draws nothing extra (older data sets stay the same).
    """
    rng = np.random.default_rng([int(seed), int(index)])
    if pairs:
        kind, category = pairs[int(rng.integers(len(pairs)))]
    else:
        kind = kinds[int(rng.integers(len(kinds)))]
        category = categories[int(rng.integers(len(categories)))]
    body = sample_body(category, rng)
    world_seed = int(rng.integers(2**31 - 1))
    for _ in range(max_tries):
        world = make_world(kind, world_seed)
        if Expert(world, body).path is not None:
            break
        world_seed = int(rng.integers(2**31 - 1))
    start_yaw = None
    if random_heading_prob > 0 and rng.random() < random_heading_prob:
        start_yaw = float(rng.uniform(-math.pi, math.pi))
    return EpisodeSpec(index, kind, world_seed, body, start_yaw)


def spec_world(spec: EpisodeSpec) -> World:
    """The world of ``spec``, started at its drawn heading when it has one."""
    world = make_world(spec.kind, spec.world_seed)
    if spec.start_yaw_rad is not None:
        world = dataclasses.replace(world, start=(*world.start[:2], spec.start_yaw_rad))
    return world


def rollout_expert(
    world: World,
    body: RobotProfile,
    camera: CameraConfig | None,
    max_steps: int = 600,
    frame_every: int = 1,
    drift: OdometryDrift | None = None,
    seed: int = 0,
) -> dict[str, np.ndarray]:
    """Run the expert from the world's start until arrival, collision or ``max_steps``.

    Returns the per-step arrays of the episode file (without images when ``camera`` is None)
    plus ``success``, ``collided`` and ``route``.
    """
    if frame_every < 1:
        raise ValueError(f'frame_every must be >= 1, got {frame_every}')
    sim = Simulator(world, body, camera, drift=drift, seed=seed)
    expert = Expert(world, body)
    rgbs, depths, poses, true_poses, actions, steps = [], [], [], [], [], []
    trail = [sim.pose[:2]]
    for t in range(max_steps + 1):
        arrived = sim.arrived
        if arrived or t == max_steps:
            v, w = 0.0, 0.0
        else:
            v, w = expert.act(*sim.pose, sim.v, sim.w)
        if t % frame_every == 0 or arrived:
            if camera is not None:
                rgb, depth = sim.render()
                rgbs.append(rgb)
                depths.append(depth.astype(np.float16))
            poses.append(sim.odometry.as_tuple()[:3])
            true_poses.append(sim.pose)
            actions.append((v, w))
            steps.append(t)
        if arrived or t == max_steps:
            break
        result = sim.step(v, w)
        trail.append(result.pose[:2])
        if result.collided:
            break
    out = {
        'pose': np.array(poses, np.float32),
        'true_pose': np.array(true_poses, np.float32),
        'action': np.array(actions, np.float32),
        'step_index': np.array(steps, np.int32),
        'success': np.bool_(sim.arrived and sim.collision_count == 0),
        'collided': np.bool_(sim.collision_count > 0),
        'route': np.str_(route_taken(world, np.array(trail)) or ''),
    }
    if camera is not None:
        out['rgb'] = np.stack(rgbs)
        out['depth'] = np.stack(depths)
    return out


def episode_metadata(world, spec, camera: CameraConfig, frame_dt_s: float) -> dict:
    """The per-episode fields every episode file carries besides its frames (expert or DAgger):
    goal, body, limits, camera, timing, world identity and boxes."""
    body = spec.body
    return {
        'goal_odom': np.array(world.goal, np.float32),
        'embodiment': body.embodiment.as_vector(),
        'limits': np.array(
            [
                body.max_linear_speed,
                body.max_angular_speed,
                body.max_linear_accel,
                body.max_angular_accel,
            ],
            np.float32,
        ),
        'intrinsics': intrinsics_matrix(camera),
        'hfov_deg': np.float32(camera.hfov_deg),
        'camera_height': np.float32(body.camera_height),
        'camera_pitch_rad': np.float32(math.radians(body.camera_pitch_deg)),
        'camera_forward_m': np.float32(body.embodiment.length / 2.0),
        'dt': np.float32(CONTROL_DT_S),
        'frame_dt': np.float32(frame_dt_s),
        'world_kind': np.str_(spec.kind),
        'world_seed': np.int64(spec.world_seed),
        'category': np.str_(body.name),
        'obstacles': world.obstacle_array(),
    }


def _write_episode(args) -> tuple[str, bool, bool]:
    path, spec, image_size, frame_every, max_steps, camera_kwargs, drift = args
    world = spec_world(spec)
    camera = CameraConfig(image_size, image_size, **camera_kwargs)
    data = rollout_expert(world, spec.body, camera, max_steps, frame_every, drift, spec.world_seed)
    data.update(episode_metadata(world, spec, camera, CONTROL_DT_S * frame_every))
    write_npz_atomic(path, data)
    return str(path), bool(data['success']), bool(data['collided'])


def generate_episodes(
    out_dir,
    n: int,
    kinds=DEFAULT_KINDS,
    categories=None,
    seed: int = 0,
    image_size: int = 64,
    frame_every: int = 1,
    workers: int = 1,
    max_steps: int = 600,
    depth_noise_per_m: float = 0.0,
    dropout: float = 0.0,
    drift: OdometryDrift | None = None,
    progress: bool = True,
    random_heading_prob: float = 0.0,
) -> list[Path]:
    """Write episodes 0 .. n-1 to ``out_dir`` (created); returns the n paths in order.

    ``kinds`` from ``WORLD_KINDS``, ``categories`` from ``catalogue.CATEGORIES`` (default all).
    Existing ``episode_NNNNN.npz`` files are kept as they are (resume).
    """
    kinds = tuple(kinds)
    categories = tuple(CATEGORIES) if categories is None else tuple(categories)
    for k in kinds:
        if k not in WORLD_KINDS:
            raise ValueError(f'kinds: {k!r} is not a world kind; choose from {WORLD_KINDS}')
    for c in categories:
        if c not in CATEGORIES and c != SCALED_ROBOT:
            raise ValueError(f'categories: {c!r} is unknown; choose from {sorted(CATEGORIES)}')
    if n < 0 or image_size < 1 or frame_every < 1 or workers < 1 or max_steps < 1:
        raise ValueError(
            'n >= 0, image_size >= 1, frame_every >= 1, workers >= 1 and '
            'max_steps >= 1 are required'
        )
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f'episode_{i:05d}.npz' for i in range(n)]
    todo = [i for i in range(n) if not paths[i].exists()]
    camera_kwargs = {'depth_noise_per_m': depth_noise_per_m, 'dropout': dropout}

    def jobs():
        for i in todo:
            spec = episode_spec(
                seed, i, kinds, categories, random_heading_prob=random_heading_prob
            )
            yield paths[i], spec, image_size, frame_every, max_steps, camera_kwargs, drift

    bar = tqdm(total=n, initial=n - len(todo), desc='episodes', unit='ep', disable=not progress)
    ok = 0
    with bar:
        if workers == 1:
            results = map(_write_episode, jobs())
        else:
            pool = ProcessPoolExecutor(max_workers=workers)
            results = pool.map(_write_episode, jobs())
        try:
            for _, success, _ in results:
                ok += success
                bar.update(1)
                bar.set_postfix(success=f'{ok}/{bar.n - (n - len(todo))}')
        finally:
            if workers > 1:
                pool.shutdown()
    return paths


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(
        prog='python -m ea_nav_core.sim.episodes',
        description='Generate expert episodes (RGB-D, odometry, actions) in the MuJoCo sim.',
    )
    parser.add_argument('out', help='output folder (created; existing episodes are kept)')
    parser.add_argument('--n', type=int, default=100, help='number of episodes')
    parser.add_argument(
        '--kinds',
        default=','.join(DEFAULT_KINDS),
        help=f'comma-separated world kinds from {",".join(WORLD_KINDS)}',
    )
    parser.add_argument(
        '--categories', default=','.join(CATEGORIES), help='comma-separated embodiment categories'
    )
    parser.add_argument('--seed', type=int, default=0)
    parser.add_argument('--image-size', type=int, default=64, help='square image side, px')
    parser.add_argument('--frame-every', type=int, default=1, help='record every k-th step')
    parser.add_argument('--workers', type=int, default=1, help='processes')
    parser.add_argument('--max-steps', type=int, default=600, help='control steps (0.1 s)')
    parser.add_argument(
        '--depth-noise',
        type=float,
        default=0.0,
        help='depth noise sigma = this * z^2 (m); 0.003 resembles a D435',
    )
    parser.add_argument('--dropout', type=float, default=0.0, help='depth dropout probability')
    parser.add_argument('--odom-drift', action='store_true', help='odometry with drift')
    args = parser.parse_args(argv)
    paths = generate_episodes(
        args.out,
        args.n,
        [k for k in args.kinds.split(',') if k],
        [c for c in args.categories.split(',') if c],
        args.seed,
        args.image_size,
        args.frame_every,
        args.workers,
        args.max_steps,
        args.depth_noise,
        args.dropout,
        OdometryDrift() if args.odom_drift else None,
    )
    print(f'{len(paths)} episodes in {args.out}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
