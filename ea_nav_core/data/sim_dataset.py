"""Training records from the simulator's episode files (``episode_NNNNN.npz``).

File contract (``ea_nav_core.sim.episodes``): ``rgb (T,S,S,3) uint8``, ``depth (T,S,S) float16``
metres NaN invalid, ``pose (T,3)`` odom x, y, yaw, ``action (T,2)`` the expert's (v, w),
``goal_odom (2,)``, ``embodiment (4,)``, ``intrinsics (3,3)``, ``camera_height``,
``camera_pitch_rad``, ``camera_forward_m``, ``dt`` / ``frame_dt``, ``world_kind``,
``world_seed``, ``category``, ``success``, ``collided``, ``obstacles (M,8)``.

Only successful, collision-free episodes are demonstrations: a failed expert run is dropped
(``load_sim_episodes`` reports how many), because behaviour cloning would copy the failure.
DAgger episodes (``ea_nav_core.train.dagger``) also carry ``label_poses (T, H, 3)``, the
expert's plan from every state the policy reached; they are kept even when the policy failed
(the states just before a collision are the ones it most needs to learn).
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path

import numpy as np

from ea_nav_core.data.records import EpisodeRecord

__all__ = ['EPISODE_GLOB', 'load_sim_episode', 'load_sim_episodes', 'episode_files']

EPISODE_GLOB = 'episode_*.npz'  # the files of a folder of simulator episodes

_REQUIRED = (
    'rgb',
    'depth',
    'pose',
    'action',
    'goal_odom',
    'embodiment',
    'intrinsics',
    'camera_height',
    'camera_pitch_rad',
    'dt',
)


def episode_files(root: str | Path) -> list[Path]:
    root = Path(root)
    if not root.is_dir():
        raise FileNotFoundError(
            f'episode directory {root} does not exist; create it with '
            '`ea-nav generate --out DIR ...`'
        )
    return sorted(root.glob(EPISODE_GLOB))


def _scalar(data, key: str, default=None):
    if key not in data:
        return default
    value = data[key]
    return value.item() if getattr(value, 'shape', None) == () else value


def load_sim_episode(path: str | Path) -> EpisodeRecord:
    path = Path(path)
    with np.load(path, allow_pickle=False) as data:
        missing = [k for k in _REQUIRED if k not in data]
        if missing:
            raise ValueError(f'episode file {path} lacks fields {missing}')
        obstacles = data['obstacles'] if 'obstacles' in data else None
        return EpisodeRecord(
            rgb=data['rgb'],
            depth=data['depth'],
            pose=data['pose'].astype(np.float32),
            action=data['action'].astype(np.float32),
            embodiment=data['embodiment'].astype(np.float32),
            intrinsics=data['intrinsics'].astype(np.float64),
            camera_height_m=float(_scalar(data, 'camera_height')),
            camera_pitch_rad=float(_scalar(data, 'camera_pitch_rad')),
            dt_s=round(float(_scalar(data, 'frame_dt', _scalar(data, 'dt'))), 6),  # float32 file
            camera_forward_m=float(
                _scalar(data, 'camera_forward_m', float(data['embodiment'][0]) / 2.0)
            ),
            goal_odom=data['goal_odom'].astype(np.float64),
            category=str(_scalar(data, 'category', '')),
            source=str(path),
            world_kind=str(_scalar(data, 'world_kind', '')),
            world_seed=int(_scalar(data, 'world_seed', -1)),
            success=bool(_scalar(data, 'success', True)),
            collided=bool(_scalar(data, 'collided', False)),
            obstacles=obstacles,
            label_poses=data['label_poses'].astype(np.float32) if 'label_poses' in data else None,
        )


def load_sim_episodes(
    roots: Iterable[str | Path],
    categories: Iterable[str] | None = None,
    min_steps: int = 2,
    keep_failures: bool = False,
) -> tuple[list[EpisodeRecord], dict[str, int]]:
    """All usable episodes under ``roots``; the second value counts what was kept and dropped."""
    wanted = set(categories) if categories else None
    records, counts = [], {'files': 0, 'kept': 0, 'failed': 0, 'short': 0, 'category': 0}
    for root in roots:
        for path in episode_files(root):
            counts['files'] += 1
            rec = load_sim_episode(path)
            if wanted is not None and rec.category not in wanted:
                counts['category'] += 1
                continue
            # a DAgger record's labels are the expert's whatever the policy did: always kept
            failed = not rec.success or rec.collided
            if not keep_failures and failed and rec.label_poses is None:
                counts['failed'] += 1
                continue
            if rec.length < min_steps:
                counts['short'] += 1
                continue
            records.append(rec)
            counts['kept'] += 1
    return records, counts
