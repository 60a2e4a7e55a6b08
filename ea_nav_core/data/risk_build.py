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

The cache is one ``risk_labels_group_*.npz`` per data folder, next to its episodes (its name
carries their content and the parameters: ``label_cache``), so both stage 2 runs that use the
same data (with and without augmentation) share it, and a later run that adds a folder labels
only that folder.
"""

from __future__ import annotations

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
    index_offset: int = 0,
    desc: str = 'risk labels',
) -> RiskLabels:
    """Depth-path labels of ``records``; ``index_offset``: the index of ``records[0]`` in the
    whole training list (the seed of frame t of its record j is ``[seed, index_offset + j, t]``,
    ``label_cache``)."""

    def label(i: int, t: int):
        return frame_labels(
            records[i], t, timing, [seed, index_offset + i, t], max_risk, None,
            feasible_clearance_m,
        )  # fmt: skip

    info = {'max_risk': max_risk, 'seed': seed}
    if feasible_clearance_m:
        info['feasible_clearance_m'] = feasible_clearance_m
    return collect_labels(records, timing, stride, label, desc, info, progress)


def cached_risk_labels(
    cfg, records: list[EpisodeRecord], timing: SampleTiming, model_cfg, verbose: bool = True
) -> RiskLabels:
    """The labels of ``records`` for these parameters: each data folder's from its cache
    (``label_cache``), the missing ones built (rank 0) and saved first."""
    import torch.distributed as dist

    from ea_nav_core.data.label_cache import group_cache_path, label_groups, merge_labels

    del model_cfg
    margin = float(getattr(cfg, 'feasible_clearance_m', 0.0))
    exact = bool(getattr(cfg, 'exact_labels', False))
    fields = {
        'stride': cfg.label_stride,
        'seed': cfg.seed,
        'max_risk': cfg.max_risk_per_frame,
        'h': timing.horizon,
        'hs': timing.horizon_stride,
        'exact': exact,
    }
    if margin:
        fields['feasible_clearance_m'] = margin
    if exact:
        from ea_nav_core.data.exact_labels import build_exact_labels as build
    else:
        build = build_risk_labels
    groups = label_groups(records)
    fallback = Path(cfg.out_dir) / 'label_cache'
    paths = [group_cache_path(records, g, fields, fallback) for g in groups]
    distributed = dist.is_available() and dist.is_initialized()
    rank = dist.get_rank() if distributed else 0
    if rank == 0:
        built = []
        for group, path in zip(groups, paths, strict=True):
            if path.exists():
                continue
            labels = build(
                records[group.start : group.stop],
                timing,
                cfg.label_stride,
                cfg.max_risk_per_frame,
                cfg.seed,
                progress=verbose and cfg.progress,
                feasible_clearance_m=margin,
                index_offset=group.start,
                desc=f'{"exact " if exact else ""}risk labels ({group.folder.name})',
            )
            labels.save(path)
            built.append(labels)
        if verbose:
            frames = sum(lab.info['frames'] for lab in built)
            seconds = sum(lab.info['seconds'] for lab in built)
            print(
                f'[ea-nav train] risk labels: {len(groups) - len(built)} of {len(groups)} data '
                f'folders from their caches, {len(built)} labelled ({frames} frames in '
                f'{seconds:.0f} s)'
            )
    if distributed:
        dist.barrier()
    parts = []
    for group, path in zip(groups, paths, strict=True):
        labels = RiskLabels.load(path)
        if len(labels.sources) != group.stop - group.start:
            raise ValueError(
                f'risk label cache {path} holds {len(labels.sources)} episodes, its folder '
                f'{group.folder} has {group.stop - group.start}; delete the file to rebuild'
            )
        parts.append((group.start, labels))
    return merge_labels(parts, [r.source for r in records])
