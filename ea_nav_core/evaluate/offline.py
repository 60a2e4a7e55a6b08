"""Experiments 1 and 2 offline (Tables 2 and 3): Spatial Perception and Risk-Aware Correction
on held-out episodes, five body sizes.

Test samples, as the paper's i2Nav protocol: every ``test_frame_stride``-th frame of each
held-out episode is labelled by the Risk Trajectory Augmentation once per body size
(``sim.catalogue.square_sizes``: S, S+, M, M+, L square footprints), giving the recorded plan
and up to 4 colliding risk trajectories with their distance and feasible-bin labels for that
size. The model reads the frame's RGB history, depth, goal and the size's embodiment vector,
and is given each trajectory (teacher forcing, as in training) to predict its per-waypoint
distances (Table 2: min over waypoints vs the label's min) and its bin feasibility (Table 3, on
the high-risk samples: label min < delta_s).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from ea_nav_core.train.records import EpisodeRecord
from ea_nav_core.train.risk_build import frame_labels
from ea_nav_core.train.samples import SampleTiming, build_sample

__all__ = ['TestSet', 'build_test_set', 'predict_test_set']


@dataclass
class TestSet:
    size: list[str]  # (N,) size name per sample
    frame: np.ndarray  # (N, 2) record index, step
    embodiment: np.ndarray  # (N, 4)
    traj: np.ndarray  # (N, H, 2)
    dist: np.ndarray  # (N, H) labels, metres
    feasible: np.ndarray  # (N, 19) bool
    is_gt: np.ndarray  # (N,) bool: the recorded plan (False: augmented risk trajectory)

    def __len__(self) -> int:
        return len(self.size)


def build_test_set(
    records: list[EpisodeRecord],
    timing: SampleTiming,
    sizes: dict,
    frame_stride: int,
    seed: int,
    max_risk: int = 4,
) -> TestSet:
    rows: dict[str, list] = {k: [] for k in ('size', 'frame', 'emb', 'traj', 'dist', 'feas', 'gt')}
    for i, rec in enumerate(records):
        for t in range(0, rec.length - 1, frame_stride):
            for s_i, (name, prof) in enumerate(sizes.items()):
                res = frame_labels(
                    rec, t, timing, [seed, i, t, s_i], max_risk, embodiment=prof.embodiment
                )
                if res is None:
                    continue
                for lab, gt in [(res.original, True)] + [(r, False) for r in res.risk_samples]:
                    rows['size'].append(name)
                    rows['frame'].append((i, t))
                    rows['emb'].append(prof.embodiment.as_vector())
                    rows['traj'].append(lab.waypoints.astype(np.float32))
                    rows['dist'].append(lab.distances.astype(np.float32))
                    rows['feas'].append(np.asarray(lab.feasible, bool))
                    rows['gt'].append(gt)
    h = timing.horizon
    return TestSet(
        rows['size'],
        np.array(rows['frame'], np.int64).reshape(-1, 2),
        np.array(rows['emb'], np.float32).reshape(-1, 4),
        np.array(rows['traj'], np.float32).reshape(-1, h, 2),
        np.array(rows['dist'], np.float32).reshape(-1, h),
        np.array(rows['feas'], bool).reshape(-1, 19),
        np.array(rows['gt'], bool),
    )


def predict_test_set(
    model, records: list[EpisodeRecord], timing: SampleTiming, test: TestSet, batch_size: int = 64
) -> tuple[np.ndarray, np.ndarray]:
    """(pred distances (N, H) metres, p_corr (N, 19)) with the episode's own goal."""
    model.eval()
    dists, probs = [], []
    rng = np.random.default_rng(0)
    with torch.inference_mode():
        for start in range(0, len(test), batch_size):
            idx = range(start, min(len(test), start + batch_size))
            samples = [
                build_sample(
                    records[test.frame[j, 0]],
                    int(test.frame[j, 1]),
                    timing,
                    rng,
                    hindsight_prob=0.0,
                )
                for j in idx
            ]
            rgb = torch.from_numpy(np.stack([s['rgb'] for s in samples]))
            depth = torch.from_numpy(np.stack([s['depth'] for s in samples]))
            goal = torch.from_numpy(np.stack([s['goal'] for s in samples]))
            emb = torch.from_numpy(test.embodiment[list(idx)])
            traj = torch.from_numpy(test.traj[list(idx)])
            context, _ = model.encode_context(
                model.encode_frames(rgb), model.encode_depth(depth), goal, emb
            )
            d, z = model.predict_distances(context, traj, emb)
            p = torch.sigmoid(model.predict_feasibility_logits(context, z, traj))
            dists.append(d.float().numpy())
            probs.append(p.float().numpy())
    return np.concatenate(dists), np.concatenate(probs)
