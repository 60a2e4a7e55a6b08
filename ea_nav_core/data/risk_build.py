"""Build the stage 2 label cache with the Risk Trajectory Augmentation, as the paper: offline.

For every ``label_stride``-th frame t of every record, the depth of the frames at
t, t + s, ..., t + (H - 1) s (s = the horizon stride, so the fused frames span the horizon the
plan covers: "the next H frames"), their odometry poses, the camera mount and the recorded
plan (the H future poses in the base frame at t) go through
``ea_nav_core.augment.risk_trajectory_augmentation`` with the record's own embodiment and the
seed ``[seed, record index, t]``. Kept: the recorded plan with its distance labels and
feasible bins, and up to ``max_risk_per_frame`` risk trajectories. Frames where the robot is
standing (a plan shorter than 5 cm) are skipped: their "trajectory" has no direction to
rotate.

The cache is a ``risk_labels_*.npz`` next to the episodes (its name carries the parameters),
so both stage 2 runs that use the same data (with and without augmentation) share it.
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_labels import RiskLabels
from ea_nav_core.data.samples import SampleTiming, plan_waypoints

__all__ = [
    'build_risk_labels',
    'cached_risk_labels',
    'collect_labels',
    'frame_labels',
    'label_config',
]

_MIN_PLAN_M = 0.05
# The augmentation default (1.5) keeps the scaled plan near its recorded length; an expert plan
# of a slow robot (0.3 m/s x 1.6 s = 0.5 m) then never reaches obstacles 1-3 m away and the
# pool has no risk trajectory at all (measured: 0 in 294 frames). The paper samples alpha
# "around s_d", the scale at which the plan reaches the nearest obstacle, so allow up to 4x.
ALPHA_MAX = 4.0


def label_config(max_risk: int, feasible_clearance_m: float = 0.0):
    """The ``RiskAugmentConfig`` both labellers use (depth here, boxes in ``exact_labels``)."""
    from ea_nav_core.augment import RiskAugmentConfig

    return RiskAugmentConfig(
        max_risk_samples=max_risk, alpha_max=ALPHA_MAX, feasible_clearance_m=feasible_clearance_m
    )


def frame_labels(
    rec: EpisodeRecord,
    t: int,
    timing: SampleTiming,
    seed,
    max_risk: int,
    embodiment=None,
    feasible_clearance_m: float = 0.0,
):
    """The augmentation result for frame t of ``rec`` (None for a standing plan).

    ``embodiment``: label for this body instead of the record's own (evaluation sizes);
    ``feasible_clearance_m``: ``RiskAugmentConfig.feasible_clearance_m``.
    """
    from ea_nav_core.augment import risk_trajectory_augmentation
    from ea_nav_core.embodiment import Embodiment
    from ea_nav_core.pointcloud import CameraMount

    n = rec.length
    waypoints = plan_waypoints(rec, t, timing)
    if float(np.hypot(*waypoints[-1])) < _MIN_PLAN_M:
        return None
    frames = np.unique(np.minimum(t + np.arange(timing.horizon) * timing.horizon_stride, n - 1))
    body = embodiment if embodiment is not None else Embodiment.from_vector(rec.embodiment)
    mount = CameraMount(
        height_m=rec.camera_height_m, pitch_rad=rec.camera_pitch_rad, x_m=rec.camera_forward_m
    )
    cfg = label_config(max_risk, feasible_clearance_m)
    return risk_trajectory_augmentation(
        rec.depth[frames].astype(np.float32),
        rec.intrinsics,
        mount,
        rec.pose[frames].astype(np.float64),
        waypoints,
        body,
        seed=np.random.default_rng(seed),
        cfg=cfg,
    )


def collect_labels(
    records: list[EpisodeRecord],
    timing: SampleTiming,
    stride: int,
    label_fn,
    desc: str,
    info: dict,
    progress: bool = True,
) -> RiskLabels:
    """``RiskLabels`` of every ``stride``-th frame: ``label_fn(record index, t)`` returns an
    ``augment.AugmentResult`` (its original plan and its risk samples are kept) or None."""
    from tqdm import tqdm

    rows: dict[str, list] = {k: [] for k in ('rec', 'step', 'is_gt', 'wp', 'dist', 'feas')}
    jobs = [(i, t) for i, r in enumerate(records) for t in range(0, r.length - 1, stride)]
    t0 = time.perf_counter()
    for i, t in tqdm(jobs, desc=desc, unit='frame', disable=not progress):
        res = label_fn(i, t)
        if res is None:
            continue
        for lab, gt in [(res.original, True)] + [(r, False) for r in res.risk_samples]:
            rows['rec'].append(i)
            rows['step'].append(t)
            rows['is_gt'].append(gt)
            rows['wp'].append(lab.waypoints.astype(np.float32))
            rows['dist'].append(lab.distances.astype(np.float32))
            rows['feas'].append(np.asarray(lab.feasible, bool))
    h = timing.horizon
    info = {
        **info,
        'frames': len(jobs),
        'seconds': time.perf_counter() - t0,
        'stride': stride,
        'horizon_stride': timing.horizon_stride,
        'horizon': h,
    }
    return RiskLabels(
        np.array(rows['rec'], np.int64),
        np.array(rows['step'], np.int64),
        np.array(rows['is_gt'], bool),
        np.array(rows['wp'], np.float32).reshape(-1, h, 2),
        np.array(rows['dist'], np.float32).reshape(-1, h),
        np.array(rows['feas'], bool).reshape(-1, 19),
        [r.source for r in records],
        info,
    )


def build_risk_labels(
    records: list[EpisodeRecord],
    timing: SampleTiming,
    stride: int,
    max_risk: int,
    seed: int,
    progress: bool = True,
    feasible_clearance_m: float = 0.0,
) -> RiskLabels:
    def label(i: int, t: int):
        return frame_labels(
            records[i], t, timing, [seed, i, t], max_risk, None, feasible_clearance_m
        )

    info = {'max_risk': max_risk, 'seed': seed}
    if feasible_clearance_m:
        info['feasible_clearance_m'] = feasible_clearance_m
    return collect_labels(records, timing, stride, label, 'risk labels', info, progress)


def cached_risk_labels(
    cfg, records: list[EpisodeRecord], timing: SampleTiming, model_cfg, verbose: bool = True
) -> RiskLabels:
    """Load the cache for these records and parameters, building it (rank 0) when absent."""
    import torch.distributed as dist

    del model_cfg
    sources = [r.source for r in records]
    margin = float(getattr(cfg, 'feasible_clearance_m', 0.0))
    fields = {
        'sources': sources,
        'stride': cfg.label_stride,
        'seed': cfg.seed,
        'max_risk': cfg.max_risk_per_frame,
        'h': timing.horizon,
        'hs': timing.horizon_stride,
        'exact': bool(getattr(cfg, 'exact_labels', False)),
    }
    if margin:  # absent at 0, so caches built before the option existed stay valid
        fields['feasible_clearance_m'] = margin
    key = json.dumps(fields, sort_keys=True)
    digest = hashlib.sha1(key.encode()).hexdigest()[:12]
    folder = Path(cfg.data[0]) if cfg.data else Path(cfg.out_dir)
    path = folder / f'risk_labels_{digest}.npz'
    distributed = dist.is_available() and dist.is_initialized()
    rank = dist.get_rank() if distributed else 0
    if rank == 0 and not path.exists():
        if getattr(cfg, 'exact_labels', False):
            from ea_nav_core.data.exact_labels import build_exact_labels

            build = build_exact_labels
        else:
            build = build_risk_labels
        labels = build(
            records,
            timing,
            cfg.label_stride,
            cfg.max_risk_per_frame,
            cfg.seed,
            progress=verbose and cfg.progress,
            feasible_clearance_m=margin,
        )
        labels.save(path)
        if verbose:
            print(
                f'[ea-nav train] risk labels: {len(labels)} trajectories '
                f'({labels.n_risk} risk) from {labels.info["frames"]} frames in '
                f'{labels.info["seconds"]:.0f} s -> {path}'
            )
    if distributed:
        dist.barrier()
    return RiskLabels.load(path, expected_sources=sources)
