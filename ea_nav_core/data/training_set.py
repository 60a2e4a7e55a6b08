"""Batches for both training stages from records (and, for stage 2, risk labels).

Everything random is drawn from ``np.random.default_rng([seed, step, rank])``, so the batch of a
step is the same whether a run was interrupted and resumed or not, and each DDP rank draws its
own share of the global batch.

Stage 2 sample mix (``risk_fraction``): a sample whose frame has augmented risk trajectories
takes one of them with probability ``risk_fraction`` (its ``traj``, per-waypoint ``dist`` and
multi-hot ``feasible`` labels; ``corr_mask`` = 1); otherwise it keeps the recorded (ground truth)
trajectory with its own distance labels (``corr_mask`` = 1 only when that trajectory is itself
high-risk and has feasible bins). ``risk_fraction = 0`` is the paper's "w/o Aug" ablation:
Spatial Perception then only ever sees recorded, mostly safe, trajectories.

Risk trajectories exist for few frames (about 10 % of the simulator's expert frames), so with
``risk_frame_share`` > 0 that share of each batch is drawn from the frames that have them
(the rest from all labelled frames); without it the risk samples would be ~7 % of a batch.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M
from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_labels import RiskLabels
from ea_nav_core.data.samples import SampleTiming, build_sample

__all__ = ['TrainingSet', 'collate']

N_BINS = 19


def collate(samples: list[dict[str, np.ndarray]]) -> dict[str, torch.Tensor]:
    return {k: torch.from_numpy(np.stack([s[k] for s in samples])) for k in samples[0]}


@dataclass
class TrainingSet:
    records: list[EpisodeRecord]
    timing: SampleTiming
    hindsight_prob: float = 0.5
    risk_labels: RiskLabels | None = None
    risk_fraction: float = 0.5
    risk_threshold_m: float = DEFAULT_RISK_THRESHOLD_M  # high-risk below this (paper: delta_s)
    risk_frame_share: float = 0.0  # share of a batch drawn from frames with risk samples

    def __post_init__(self) -> None:
        if not self.records:
            raise ValueError('training set has no episodes: check --data and --categories')
        for rec in self.records:
            if abs(rec.dt_s - self.timing.dt_s) > 1e-9:
                raise ValueError(
                    f'episode {rec.source} has dt {rec.dt_s} s, the training set '
                    f'{self.timing.dt_s} s; all recordings must share one dt'
                )
        if self.risk_labels is None:
            # every step with at least one horizon step of motion left
            self.index = np.array(
                [(i, t) for i, r in enumerate(self.records) for t in range(r.length - 1)],
                dtype=np.int64,
            )
        else:
            self.index = self.risk_labels.frame_index()
        if len(self.index) == 0:
            raise ValueError('training set has no usable frames')
        self.risky_positions = np.zeros(0, np.int64)
        if self.risk_labels is not None:
            risky = {
                (int(r), int(t))
                for r, t, g in zip(
                    self.risk_labels.rec,
                    self.risk_labels.step,
                    self.risk_labels.is_gt,
                    strict=True,
                )
                if not g
            }
            self.risky_positions = np.array(
                [p for p, (r, t) in enumerate(self.index.tolist()) if (r, t) in risky], np.int64
            )

    def __len__(self) -> int:
        return len(self.index)

    def batch(
        self, step: int, batch_size: int, seed: int, rank: int = 0, with_labels: bool = False
    ) -> dict[str, torch.Tensor]:
        rng = np.random.default_rng([int(seed), int(step), int(rank)])
        picks = rng.integers(0, len(self.index), size=batch_size)
        if with_labels and self.risk_frame_share > 0 and len(self.risky_positions):
            from_risky = rng.random(batch_size) < self.risk_frame_share
            alt = self.risky_positions[rng.integers(0, len(self.risky_positions), batch_size)]
            picks = np.where(from_risky, alt, picks)
        samples = [self.sample(int(p), rng, with_labels) for p in picks]
        return collate(samples)

    def sample(
        self, position: int, rng: np.random.Generator, with_labels: bool
    ) -> dict[str, np.ndarray]:
        rec_i, t = (int(v) for v in self.index[position])
        s = build_sample(self.records[rec_i], t, self.timing, rng, self.hindsight_prob)
        del s['hindsight']
        h = self.timing.horizon
        if not with_labels:
            return s
        s['dist'] = np.zeros(h, np.float32)
        s['feasible'] = np.zeros(N_BINS, np.float32)
        s['dist_mask'] = np.float32(0.0)
        s['corr_mask'] = np.float32(0.0)
        if self.risk_labels is None:
            return s
        gt, risks = self.risk_labels.lookup(rec_i, t)
        if gt is not None:
            s['traj'] = gt.waypoints.astype(np.float32)
            s['dist'] = gt.distances.astype(np.float32)
            s['dist_mask'] = np.float32(1.0)
            if gt.distances.min() < self.risk_threshold_m and gt.feasible.any():
                s['feasible'] = gt.feasible.astype(np.float32)
                s['corr_mask'] = np.float32(1.0)
        if risks and rng.random() < self.risk_fraction:
            r = risks[int(rng.integers(len(risks)))]
            s['traj'] = r.waypoints.astype(np.float32)
            s['dist'] = r.distances.astype(np.float32)
            s['feasible'] = r.feasible.astype(np.float32)
            s['dist_mask'] = np.float32(1.0)
            s['corr_mask'] = np.float32(1.0)
        return s
