"""Still views for the look-around: a world's start seen at many headings, each labelled with
the expert's plan from rest there.

Why: the node's look-around (``ea_nav_core.heading_scan``) turns once on the spot and faces the
heading whose plan is fastest, the plan made from that heading's frame alone (the policy's
history is reset each scanning tick, so its k frames are one view repeated). That choice is
the route: Table 5's misses of the shipped r11 are mostly the small body turned away from a
gap it fits, because its plan facing the gap was slow (0.55-0.80 of the speed limit against
0.83-0.89 facing the detour). The training data hardly holds that input: a DAgger or expert
episode starts with one repeated frame only at its first tick, and the scan's own ticks are
recorded with the frames of the turn before them as history. The expert, from rest, drives
off at once along its body-aware path and turns in place when it faces away from it, so its
plan's mean speed is highest facing the way this body should take: labelling every heading of
the start with it teaches the score the scan reads.

One view: the body at rest at the world's start position (``sim.episodes.episode_spec``'s
world and body), facing heading j of ``headings`` evenly spaced from a random offset; the
frame rendered there and the expert's plan from there (``sim.expert.expert_plan`` with v = w =
0), in the DAgger file format (``train.dagger``: ``label_poses``). A view is written as an
episode of rows of the same frame and label, because a training sample needs a following row
(``data.training_set``): its samples then have the view as all k frames, as the scan feeds the
policy. With ``weight`` w the file has w + 1 such rows: w identical samples, the view drawn
w times as often as one row of a drive. Views of a start from which the expert has no path are
skipped.

Files ``episode_IIIII_JJ.npz`` (world i, heading j), written atomically; existing files are
kept (a killed run resumes). Everything is drawn from (``seed``, i).
"""

from __future__ import annotations

import math
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import NamedTuple

import numpy as np

__all__ = ['generate_scan_views', 'scan_view_arrays', 'view_headings']


def view_headings(n: int, rng: np.random.Generator) -> np.ndarray:
    """``n`` headings (rad, in [-pi, pi)) evenly spaced round the circle from a random offset."""
    if n < 1:
        raise ValueError(f'scan views need at least one heading per world, got {n}')
    offset = rng.uniform(0.0, 2.0 * math.pi / n)
    yaw = offset + np.arange(n) * (2.0 * math.pi / n)
    return (yaw + math.pi) % (2.0 * math.pi) - math.pi


def scan_view_arrays(
    spec,
    headings,
    image_size: int,
    seed: int,
    horizon: int = 8,
    horizon_dt_s: float = 0.2,
    weight: int = 1,
) -> list[dict[str, np.ndarray] | None]:
    """One episode file's arrays per heading of ``headings`` (rad) at the start of ``spec``'s
    world (None where the expert has no path from there); ``weight`` + 1 rows each."""
    if weight < 1:
        raise ValueError(f'scan view weight must be >= 1, got {weight}')
    from ea_nav_core.data.view_labels import view_label
    from ea_nav_core.sim.camera import CameraConfig
    from ea_nav_core.sim.episodes import episode_metadata, spec_world
    from ea_nav_core.sim.expert import PathPlanner
    from ea_nav_core.sim.simulator import CONTROL_DT_S, Simulator

    world = spec_world(spec)
    body = spec.body
    camera = CameraConfig(image_size, image_size)
    sim = Simulator(world, body, camera, seed=seed)
    planner = PathPlanner(world, body.embodiment)
    meta = episode_metadata(world, spec, camera, CONTROL_DT_S)
    x, y = (float(a) for a in world.start[:2])
    out: list[dict[str, np.ndarray] | None] = []
    for yaw in headings:
        pose = (x, y, float(yaw))
        label = view_label(planner, body, pose, horizon, horizon_dt_s)
        if label is None:
            out.append(None)
            continue
        sim.reset(pose)
        rgb, depth = sim.render()
        rows = weight + 1
        out.append(
            {
                'rgb': np.repeat(rgb[None], rows, axis=0),
                'depth': np.repeat(depth.astype(np.float16)[None], rows, axis=0),
                'pose': np.repeat(np.array([pose], np.float32), rows, axis=0),
                'action': np.zeros((rows, 2), np.float32),
                'label_poses': np.repeat(label[None], rows, axis=0),
                **meta,
                # a view is a label, not a drive: success / collided describe no motion
                'success': np.bool_(False),
                'collided': np.bool_(False),
                'route': np.str_(''),
                'beta': np.float32(1.0),
                'scan_view': np.bool_(True),
                'view_heading': np.float32(yaw),
            }
        )
    return out


class _WorldJob(NamedTuple):
    paths: list[Path]  # one file per heading
    draw: tuple  # episode_spec's (seed, index, kinds, categories, pairs)
    yaws: np.ndarray  # the headings, rad
    image_size: int
    sim_seed: int
    horizon: int
    horizon_dt_s: float
    weight: int


def _write_world(job: _WorldJob) -> tuple[int, int]:
    from ea_nav_core.atomic_files import write_npz_atomic
    from ea_nav_core.sim.episodes import episode_spec

    seed, index, kinds, categories, pairs = job.draw
    spec = episode_spec(seed, index, kinds, categories, pairs=pairs)  # in the worker: it plans
    arrays = scan_view_arrays(
        spec, job.yaws, job.image_size, job.sim_seed, job.horizon, job.horizon_dt_s, job.weight
    )
    written = 0
    for path, data in zip(job.paths, arrays, strict=True):
        if data is not None:
            write_npz_atomic(path, data)
            written += 1
    return written, len(job.paths) - written


def generate_scan_views(
    out_dir: str | Path,
    n_worlds: int,
    kinds,
    categories,
    seed: int,
    headings: int = 12,
    weight: int = 1,
    image_size: int = 64,
    workers: int = 2,
    pairs=(),
    horizon: int = 8,
    horizon_dt_s: float = 0.2,
    progress: bool = True,
) -> dict:
    """Write ``headings`` views of each of ``n_worlds`` starts to ``out_dir`` (module
    docstring); worlds and bodies are drawn as ``episode_spec(seed, i, kinds, categories,
    pairs=pairs)``. Returns counts: worlds, views written now, views without an expert path."""
    from tqdm import tqdm

    if n_worlds < 0:
        raise ValueError(f'scan views: n_worlds must be >= 0, got {n_worlds}')
    if weight < 1:
        raise ValueError(f'scan view weight must be >= 1, got {weight}')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    jobs = []
    for i in range(n_worlds):
        rng = np.random.default_rng([int(seed), i, 29])
        yaws = view_headings(headings, rng)
        paths = [out / f'episode_{i:05d}_{j:02d}.npz' for j in range(headings)]
        if all(p.exists() for p in paths):
            continue
        draw = (seed, i, tuple(kinds), tuple(categories), tuple(pairs))
        jobs.append(
            _WorldJob(
                paths, draw, yaws, image_size, seed * 100_003 + i, horizon, horizon_dt_s, weight
            )
        )
    counts = {'worlds': n_worlds, 'new_worlds': len(jobs), 'views': 0, 'no_path': 0}
    bar = tqdm(
        total=n_worlds, initial=n_worlds - len(jobs), desc='scan views', unit='world',
        disable=not progress,
    )  # fmt: skip
    with ProcessPoolExecutor(max(1, workers)) as ex:
        for written, missing in ex.map(_write_world, jobs):
            counts['views'] += written
            counts['no_path'] += missing
            bar.update(1)
    bar.close()
    return counts
