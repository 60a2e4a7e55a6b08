"""Offline Spatial Perception / Risk-Aware Correction labels for stage 2 (a cache on disk).

For each labelled frame the cache holds the recorded trajectory with its per-waypoint
distance labels (``is_gt``) and the Risk Trajectory Augmentation's risk trajectories with their
distances and multi-hot feasible bins. Built by :func:`build_risk_labels`, which calls
``ea_nav_core.augment.risk_trajectory_augmentation`` exactly as the paper does offline (the next
H frames' depth, their poses and the camera mount, fused into a local map). Stored as one
``.npz`` (no pickles) next to a JSON line of the timing it was built for.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ea_nav_core.atomic_files import write_npz_atomic

__all__ = ['LabelledTrajectory', 'RiskLabels']


@dataclass(frozen=True)
class LabelledTrajectory:
    waypoints: np.ndarray  # (H, 2) base frame at the source frame, metres
    distances: np.ndarray  # (H,) per-waypoint clearance of the footprint, metres (< 0 inside)
    feasible: np.ndarray  # (19,) bool, correction bins whose rotated trajectory is clear


class RiskLabels:
    """Labels keyed by (record index, step). ``sources`` names the records for a safety check."""

    def __init__(
        self,
        rec: np.ndarray,
        step: np.ndarray,
        is_gt: np.ndarray,
        waypoints: np.ndarray,
        distances: np.ndarray,
        feasible: np.ndarray,
        sources: list[str],
        info: dict | None = None,
    ) -> None:
        self.rec = np.asarray(rec, np.int64)
        self.step = np.asarray(step, np.int64)
        self.is_gt = np.asarray(is_gt, bool)
        self.waypoints = np.asarray(waypoints, np.float32)
        self.distances = np.asarray(distances, np.float32)
        self.feasible = np.asarray(feasible, bool)
        self.sources = list(sources)
        self.info = dict(info or {})
        n = len(self.rec)
        for name in ('step', 'is_gt', 'waypoints', 'distances', 'feasible'):
            if len(getattr(self, name)) != n:
                raise ValueError(
                    f'risk labels: {name} has {len(getattr(self, name))} rows, rec has {n}'
                )
        self._by_frame: dict[tuple[int, int], list[int]] = {}
        for row, key in enumerate(zip(self.rec.tolist(), self.step.tolist(), strict=True)):
            self._by_frame.setdefault(key, []).append(row)

    def __len__(self) -> int:
        return len(self.rec)

    @property
    def n_risk(self) -> int:
        return int((~self.is_gt).sum())

    def frame_index(self) -> np.ndarray:
        """(F, 2) the labelled (record, step) pairs, sorted."""
        return np.array(sorted(self._by_frame), dtype=np.int64).reshape(-1, 2)

    def _traj(self, row: int) -> LabelledTrajectory:
        return LabelledTrajectory(self.waypoints[row], self.distances[row], self.feasible[row])

    def lookup(
        self, rec: int, step: int
    ) -> tuple[LabelledTrajectory | None, list[LabelledTrajectory]]:
        rows = self._by_frame.get((int(rec), int(step)), [])
        gt = [r for r in rows if self.is_gt[r]]
        risks = [self._traj(r) for r in rows if not self.is_gt[r]]
        return (self._traj(gt[0]) if gt else None), risks

    def save(self, path: str | Path) -> None:
        """Write the cache to ``path`` whole: a temporary file, then renamed (a killed build
        leaves no half-written cache behind)."""
        import json

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        write_npz_atomic(
            path,
            {
                'rec': self.rec,
                'step': self.step,
                'is_gt': self.is_gt,
                'waypoints': self.waypoints,
                'distances': self.distances,
                'feasible': self.feasible,
                'sources': np.array(self.sources, dtype=np.str_),
                'info': np.array(json.dumps(self.info, sort_keys=True)),
            },
        )

    @classmethod
    def load(cls, path: str | Path, expected_sources: list[str] | None = None) -> RiskLabels:
        import json

        with np.load(path, allow_pickle=False) as d:
            labels = cls(
                d['rec'],
                d['step'],
                d['is_gt'],
                d['waypoints'],
                d['distances'],
                d['feasible'],
                [str(s) for s in d['sources']],
                json.loads(str(d['info'])),
            )
        if expected_sources is not None and labels.sources != list(expected_sources):
            raise ValueError(
                f'risk label cache {path} was built for other episodes '
                f'({len(labels.sources)} sources, expected '
                f'{len(expected_sources)}); delete it to rebuild'
            )
        return labels
