"""Where stage 2's label cache lives: one file per data folder, found again by later runs.

Stage 2 labels every ``label_stride``-th frame of its data (``risk_build``, ``exact_labels``);
with the simulator's exact geometry that runs at about 200 frames/s on two cores (r11: 131 k
frames, 12 minutes). Each run of the shipped chain (``scripts/rebuild_shipped.sh``) trains
stage 2 on the expert data and every earlier DAgger round, whose labels do not change from one
run to the next. One cache for the whole list (as before 2026-12-24) was rebuilt whenever a
folder was added; now the records are split into groups, one per data folder (consecutive
records from one parent directory), and each group has its own cache file in that folder. A
later run that lists the same folder at the same place finds it and labels only what is new.

A group's cache is named by a digest of
- what its labels are computed from, per record: depth, poses, the expert's plan
  (``label_poses``), embodiment, the simulator's boxes, intrinsics, camera mount, time step
  (``record_digest``: a file copied, hard-linked or moved keeps its cache valid, one changed in
  any of these does not);
- the index of its first record in the whole list: frame t of record i draws its risk
  trajectories from the seed ``[seed, i, t]``, so a group's labels are the ones the whole list
  would give only at that place (the merged cache is the same, row for row, as one built in a
  single pass: ``tests/test_label_cache.py``);
- the label parameters (stride, seed, cap of risk samples, horizon, horizon stride, label
  source, feasibility margin).

Only a folder of simulator episodes (``episode_*.npz`` files) that can be written holds its
caches; the records of bags (whose folder is the user's) and of read-only data keep theirs under
the run's own ``label_cache/``.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_labels import RiskLabels
from ea_nav_core.data.sim_dataset import EPISODE_GLOB

__all__ = ['LabelGroup', 'group_cache_path', 'label_groups', 'merge_labels', 'record_digest']


@dataclass(frozen=True)
class LabelGroup:
    folder: Path  # the records' parent directory
    start: int  # index of the group's first record in the whole list
    stop: int  # one past its last


def label_groups(records: list[EpisodeRecord]) -> list[LabelGroup]:
    """Consecutive records with one parent directory (of ``EpisodeRecord.source``) per group."""
    groups: list[LabelGroup] = []
    for i, rec in enumerate(records):
        folder = Path(rec.source).parent
        if groups and groups[-1].folder == folder:
            groups[-1] = LabelGroup(folder, groups[-1].start, i + 1)
        else:
            groups.append(LabelGroup(folder, i, i + 1))
    return groups


def record_digest(rec: EpisodeRecord) -> str:
    """sha1 of what the record's labels are computed from (module docstring)."""
    h = hashlib.sha1()
    for name in ('depth', 'pose', 'label_poses', 'embodiment', 'obstacles', 'intrinsics'):
        value = getattr(rec, name)
        h.update(name.encode())
        if value is None:
            h.update(b'none')
            continue
        a = np.ascontiguousarray(value)
        h.update(f'{a.dtype.str}{a.shape}'.encode())
        h.update(a.view(np.uint8).reshape(-1).data)
    mount = (rec.camera_height_m, rec.camera_pitch_rad, rec.camera_forward_m, rec.dt_s)
    h.update(np.asarray(mount, np.float64).tobytes())
    return h.hexdigest()


def group_cache_path(
    records: list[EpisodeRecord], group: LabelGroup, fields: dict, fallback_dir: Path
) -> Path:
    """The cache file of ``group``: in its folder when that is a writable folder of episode
    files, else in ``fallback_dir``; named by the digest of its records, its place and
    ``fields``."""
    key = {
        **fields,
        'start': group.start,
        'records': [record_digest(r) for r in records[group.start : group.stop]],
    }
    digest = hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:16]
    name = f'risk_labels_group_{digest}.npz'
    folder = group.folder
    episodes = all(Path(r.source).match(EPISODE_GLOB) for r in records[group.start : group.stop])
    if episodes and folder.is_dir() and os.access(folder, os.W_OK):
        return folder / name
    return Path(fallback_dir) / name


def merge_labels(parts: list[tuple[int, RiskLabels]], sources: list[str]) -> RiskLabels:
    """One ``RiskLabels`` from per-group ones; ``parts`` pairs each with its first record's
    index in ``sources`` (its ``rec`` column counts from 0 within the group)."""
    if not parts:
        raise ValueError('merge_labels needs at least one group')
    cat = {
        name: np.concatenate([getattr(lab, name) for _, lab in parts])
        for name in ('step', 'is_gt', 'waypoints', 'distances', 'feasible')
    }
    rec = np.concatenate([lab.rec + start for start, lab in parts])
    first = parts[0][1].info
    info = {k: v for k, v in first.items() if k not in ('frames', 'seconds')}
    info['frames'] = int(sum(lab.info.get('frames', 0) for _, lab in parts))
    info['seconds'] = float(sum(lab.info.get('seconds', 0.0) for _, lab in parts))
    info['groups'] = len(parts)
    return RiskLabels(
        rec,
        cat['step'],
        cat['is_gt'],
        cat['waypoints'],
        cat['distances'],
        cat['feasible'],
        sources,
        info,
    )
