"""Experiments 1 and 2 offline (Tables 2 and 3): Spatial Perception and Risk-Aware Correction
on held-out episodes, five body sizes.

Test samples, as the paper's i2Nav protocol: every ``test_frame_stride``-th frame of each
held-out episode is labelled once per body size, either from the simulator's exact geometry
(``labels='exact'``: the boxes of the episode, ``data.exact_labels``; what ``ea-nav eval``
scores against) or by the Risk Trajectory Augmentation's depth fusion (``labels='depth'``,
``data.risk_build``; the default of this function, which ``ea-nav calibrate`` uses), once per
body size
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

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_build import frame_labels
from ea_nav_core.data.samples import SampleTiming, build_sample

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
    labels: str = 'depth',
    progress: bool = False,
) -> TestSet:
    """Labelled test samples of ``records`` for every size of ``sizes`` (name -> profile).

    ``labels``: ``'depth'`` (depth fusion, ``risk_build.frame_labels``) or ``'exact'`` (the
    simulator's boxes, ``exact_labels.exact_frame_labels``; records without ``obstacles``
    raise ``ValueError``). The label seed of a (record i, frame t, size s_i) is
    ``[seed, i, t, s_i]`` for both."""
    from tqdm import tqdm

    from ea_nav_core.data.exact_labels import (
        box_outline_points,
        exact_frame_labels,
        relevant_box_rows,
    )

    if labels not in ('depth', 'exact'):
        raise ValueError(f"labels must be 'depth' or 'exact', got {labels!r}")
    if labels == 'exact':
        missing = [r.source for r in records if r.obstacles is None]
        if missing:
            raise ValueError(
                f'exact test labels need simulator episodes with obstacles; {len(missing)} '
                f'have none (e.g. {missing[0]!r}): regenerate them, or use depth labels'
            )
    rows: dict[str, list] = {k: [] for k in ('size', 'frame', 'emb', 'traj', 'dist', 'feas', 'gt')}
    for i, rec in enumerate(
        tqdm(records, desc=f'test labels ({labels})', unit='episode', disable=not progress)
    ):
        outlines: dict[tuple, np.ndarray] = {}
        for t in range(0, rec.length - 1, frame_stride):
            for s_i, (name, prof) in enumerate(sizes.items()):
                e = prof.embodiment
                if labels == 'exact':
                    key = (e.height, e.max_traversable_height)  # what decides the boxes
                    if key not in outlines:
                        outlines[key] = box_outline_points(relevant_box_rows(rec.obstacles, e))
                    res = exact_frame_labels(
                        rec, t, timing, [seed, i, t, s_i], max_risk, outlines[key], embodiment=e
                    )
                else:
                    res = frame_labels(rec, t, timing, [seed, i, t, s_i], max_risk, embodiment=e)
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


def predict_test_set_shared(
    model,
    records: list[EpisodeRecord],
    timing: SampleTiming,
    test: TestSet,
    batch_size: int = 64,
) -> tuple[np.ndarray, np.ndarray]:
    """``predict_test_set``, with each source frame encoded once and each (frame, size)
    context computed once.

    A frame carries about ten samples (five sizes x the recorded plan and its risk
    trajectories); the frame encoders' output is shared by all of them and the context (which
    also reads the goal and the embodiment) by those of one size; only the heads run per
    sample. Same numbers as ``predict_test_set`` up to float rounding of the batching.
    """
    model.eval()
    keys = [tuple(f) for f in test.frame.tolist()]
    frames = list(dict.fromkeys(keys))
    frame_of = {k: i for i, k in enumerate(frames)}
    order = np.array([frame_of[k] for k in keys], np.int64)
    dists = np.zeros((len(test), test.traj.shape[1]), np.float32)
    probs = np.zeros((len(test), test.feasible.shape[1]), np.float32)
    rng = np.random.default_rng(0)
    frame_batch = max(1, batch_size // 4)
    with torch.inference_mode():
        for f0 in range(0, len(frames), frame_batch):
            chunk = frames[f0 : f0 + frame_batch]
            samples = [
                build_sample(records[i], int(t), timing, rng, hindsight_prob=0.0) for i, t in chunk
            ]
            rgb = torch.from_numpy(np.stack([s['rgb'] for s in samples]))
            depth = torch.from_numpy(np.stack([s['depth'] for s in samples]))
            goal = torch.from_numpy(np.stack([s['goal'] for s in samples]))
            rgb_feats, depth_tok = model.encode_frames(rgb), model.encode_depth(depth)
            idx = np.flatnonzero((order >= f0) & (order < f0 + len(chunk)))
            groups = list(dict.fromkeys((int(order[j]), test.size[j]) for j in idx))
            group_of = {g: n for n, g in enumerate(groups)}
            first = [next(j for j in idx if (order[j], test.size[j]) == g) for g in groups]
            local = torch.from_numpy(np.array([g[0] - f0 for g in groups], np.int64))
            context, _ = model.encode_context(
                rgb_feats[local],
                depth_tok[local],
                goal[local],
                torch.from_numpy(test.embodiment[first]),
            )
            for s0 in range(0, len(idx), batch_size):
                j = idx[s0 : s0 + batch_size]
                g = torch.from_numpy(
                    np.array([group_of[(int(order[x]), test.size[x])] for x in j], np.int64)
                )
                emb = torch.from_numpy(test.embodiment[j])
                traj = torch.from_numpy(test.traj[j])
                d, z = model.predict_distances(context[g], traj, emb)
                p = torch.sigmoid(model.predict_feasibility_logits(context[g], z, traj))
                dists[j] = d.float().numpy()
                probs[j] = p.float().numpy()
    return dists, probs
