"""Calibrating tau (the correction feasibility threshold) on a validation split.

The validation episodes are labelled exactly as the offline test set (``offline.py``: every
``frame_stride``-th frame, the five square sizes, recorded plan + up to 4 risk trajectories;
``labels='auto'``, the default, takes the simulator's exact box geometry when every episode
carries its obstacles, as Tables 2-3 do, and the depth-fusion labeller otherwise, e.g. bags),
the model predicts p_corr for the high-risk samples (label min distance < ``risk_threshold``),
and every tau of a grid is scored with ``metrics.correction_metrics`` pooled over the sizes.

Offline criterion: the tau with the highest CSR among those whose MDA is <= ``max_mda_deg``
(15 deg, the paper's goal); ties go to the larger tau (fewer, surer corrections). When no tau
meets the MDA bound, the one with the smallest MDA.

Closed-loop criterion (``closed_loop_episodes`` > 0, what the shipped value used): the
candidates ``CLOSED_LOOP_TAUS`` plus the offline choice are each run with correction on, in
``closed_loop_episodes`` validation worlds per kind of ``closed_loop_kinds`` (world seeds from
``closed_loop_seed0`` = 700 000, +10 000 per kind: neither training nor the evaluation's
500 000+ worlds), and the tau with the highest mean SR wins (ties: the larger tau). The offline
CSR measures whether the decoded bin is feasible on teacher-forced samples; the closed loop
also pays for the corrections that steer into obstacles, which is what decides navigation.

The chosen value is written into the checkpoint's
metadata as ``correction_threshold`` (``policy.CORRECTION_THRESHOLD_KEY``), which
``Policy.load`` uses as its default, with ``correction_threshold_criterion`` and
``correction_threshold_data`` saying how it was found.

The validation split must be episodes the model was not trained on and not the held-out test
set: the shipped value comes from ``ea-nav generate --out data/val --episodes 16 --seed 2
--categories turtlebot3_burger turtlebot4 go2`` (the fine-tuning distribution, a new seed).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M

__all__ = ['TAU_GRID', 'TauSweep', 'choose_tau', 'calibrate_checkpoint']

TAU_GRID = tuple(round(0.05 * i, 2) for i in range(1, 20))  # 0.05 .. 0.95
CLOSED_LOOP_TAUS = (0.3, 0.5, 0.7)  # closed-loop candidates besides the offline choice
CLOSED_LOOP_SEED0 = 700_000
_LABEL_WORDS = {
    'exact': "the simulator's exact box geometry",
    'depth': 'the depth image (depth-fusion labeller)',
}


@dataclass(frozen=True)
class TauSweep:
    tau: float  # chosen
    rows: list[dict]  # per grid tau: tau, CSR, MDA (deg), IoU_bin, decoded (share)
    n_samples: int  # high-risk validation samples
    criterion: str
    offline_tau: float | None = None  # the offline choice when the closed loop decided
    closed_loop: dict | None = None  # tau -> {kind: {'SR', 'CR'}, 'mean_SR'}


def closed_loop_scores(
    model,
    taus,
    kinds=('hard', 'indoor'),
    episodes: int = 30,
    seed0: int = CLOSED_LOOP_SEED0,
    robot: str = 'turtlebot4',
    exclude: set[int] | frozenset = frozenset(),
) -> dict[float, dict]:
    """SR / CR with correction on per tau, on validation worlds (see the module docstring)."""
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.evaluate.closed_loop import run_episode
    from ea_nav_core.evaluate.controllers import PolicyController
    from ea_nav_core.evaluate.navigation import episode_worlds
    from ea_nav_core.policy import Policy

    profile = robot_profile(robot)
    worlds = {
        kind: episode_worlds(kind, profile, episodes, seed0 + 10_000 * i, exclude)
        for i, kind in enumerate(kinds)
    }
    scores: dict[float, dict] = {}
    for tau in taus:
        ctrl = PolicyController(Policy(model, correction_threshold=tau), profile, True, 'ours')
        res: dict = {}
        for kind, pairs in worlds.items():
            outs = [
                run_episode(w, profile, ctrl, 'ours', 'Body', shortest_m=length, seed=w.seed)
                for w, length in pairs
            ]
            res[kind] = {
                'SR': float(np.mean([o.success for o in outs])),
                'CR': float(np.mean([o.collided for o in outs])),
            }
        res['mean_SR'] = float(np.mean([res[k]['SR'] for k in kinds]))
        scores[float(tau)] = res
    return scores


def choose_tau(p_corr, feasible, taus=TAU_GRID, max_mda_deg: float = 15.0) -> TauSweep:
    """Score every tau on (N, 19) p_corr against (N, 19) bool feasible labels (high-risk
    samples only) and pick one by the module's criterion."""
    from ea_nav_core.metrics import correction_metrics

    p = np.asarray(p_corr, np.float64)
    feas = np.asarray(feasible, bool)
    if len(p) == 0:
        raise ValueError('choose_tau: no high-risk validation sample (p_corr is empty)')
    if not taus:
        raise ValueError('choose_tau: taus is empty')
    rows = []
    for tau in taus:
        r = correction_metrics(p, feas, float(tau))
        decoded = float((p > tau).any(axis=1).mean())
        rows.append({'tau': float(tau), **r, 'decoded': decoded})
    ok = [r for r in rows if r['MDA'] == r['MDA'] and r['MDA'] <= max_mda_deg]
    if ok:
        best = max(ok, key=lambda r: (r['CSR'], r['tau']))
        crit = f'max CSR subject to MDA <= {max_mda_deg:g} deg (ties: larger tau)'
    else:
        best = min(rows, key=lambda r: r['MDA'] if r['MDA'] == r['MDA'] else math.inf)
        crit = f'no tau has MDA <= {max_mda_deg:g} deg: the smallest MDA'
    return TauSweep(best['tau'], rows, len(p), crit)


def calibrate_checkpoint(
    checkpoint: str | Path,
    val_data: list[str],
    out: str | Path | None = None,
    *,
    exclude_data: list[str] | None = None,
    frame_stride: int = 3,
    risk_threshold: float = DEFAULT_RISK_THRESHOLD_M,
    max_mda_deg: float = 15.0,
    size_base: str = 'turtlebot4',
    seed: int = 0,
    report: str | Path | None = None,
    closed_loop_episodes: int = 0,
    closed_loop_kinds: tuple[str, ...] = ('hard', 'indoor'),
    labels: str = 'auto',
) -> TauSweep:
    """Choose tau for ``checkpoint`` on the episodes under ``val_data`` and write the
    checkpoint (same weights, metadata plus ``correction_threshold``) to ``out`` (default: in
    place). Episodes whose world seed appears in ``exclude_data`` (the training sets) are
    dropped; none left raises ``ValueError``. ``labels``: ``'exact'``, ``'depth'`` or
    ``'auto'`` (exact when every episode has its obstacles; see the module docstring).

    Why exact by default: against depth-fusion labels the sweep's CSR is flat (8-11 % for
    every tau on the 24 validation episodes of ``ea-nav rebuild``, for the shipped model and
    for two retrained ones), so the chosen tau was noise (0.75, 0.3, 0.05); against the exact
    geometry the same head scores 70-90 % (Table 3) and the curve has a shape."""
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.evaluate.offline import build_test_set, predict_test_set
    from ea_nav_core.model.checkpoint import load_checkpoint, save_checkpoint
    from ea_nav_core.sim.catalogue import square_sizes
    from ea_nav_core.sim.simulator import CONTROL_DT_S

    if frame_stride < 1:
        raise ValueError(f'calibrate.frame_stride must be >= 1, got {frame_stride}')
    if labels not in ('auto', *_LABEL_WORDS):
        raise ValueError(f"calibrate labels must be 'auto', 'exact' or 'depth', got {labels!r}")
    model = load_checkpoint(checkpoint)
    records, exclude = _validation_records(val_data, exclude_data)
    labels = _label_source(labels, records)
    timing = model_timing(model.cfg, CONTROL_DT_S)
    test = build_test_set(
        records, timing, square_sizes(size_base), frame_stride, seed, labels=labels
    )
    _, p_corr = predict_test_set(model, records, timing, test)
    risky = test.dist.min(axis=1) < risk_threshold
    sweep = choose_tau(p_corr[risky], test.feasible[risky], max_mda_deg=max_mda_deg)
    if closed_loop_episodes > 0:
        sweep = _closed_loop_choice(
            model, sweep, closed_loop_kinds, closed_loop_episodes, exclude, size_base
        )
    data = {
        'val_data': [str(v) for v in val_data],
        'episodes': len(records),
        'frame_stride': frame_stride,
        'labels': labels,
        'high_risk_samples': sweep.n_samples,
        'risk_threshold': risk_threshold,
        'offline_tau': sweep.offline_tau if sweep.offline_tau is not None else sweep.tau,
        'closed_loop': sweep.closed_loop,
    }
    save_checkpoint(model, out or checkpoint, _calibrated_metadata(checkpoint, sweep, data))
    if report is not None:
        _write_report(report, checkpoint, val_data, len(records), sweep, labels)
    return sweep


def _label_source(labels: str, records) -> str:
    """``labels`` resolved: ``'auto'`` is ``'exact'`` when every record has its obstacles."""
    if labels != 'auto':
        return labels
    return 'exact' if all(r.obstacles is not None for r in records) else 'depth'


def _validation_records(val_data: list[str], exclude_data: list[str] | None):
    """The episodes under ``val_data`` minus the world seeds of ``exclude_data``, and those
    seeds; ``ValueError`` when none is left."""
    from ea_nav_core.data.sim_dataset import load_sim_episodes
    from ea_nav_core.evaluate.run import training_world_seeds

    records, _ = load_sim_episodes(val_data)
    exclude = training_world_seeds(exclude_data or [])
    records = [r for r in records if r.world_seed not in exclude]
    if not records:
        raise ValueError(
            f'calibrate: no validation episode left under {val_data} (after dropping the '
            f'world seeds of {exclude_data})'
        )
    return records, exclude


def _closed_loop_choice(model, sweep: TauSweep, kinds, episodes: int, exclude, robot: str):
    """The closed-loop criterion: the best mean SR among ``CLOSED_LOOP_TAUS`` and the offline
    choice of ``sweep``, as a new ``TauSweep`` that keeps the offline rows."""
    taus = sorted({*CLOSED_LOOP_TAUS, sweep.tau})
    scores = closed_loop_scores(model, taus, kinds, episodes, exclude=exclude, robot=robot)
    best = max(taus, key=lambda t: (scores[t]['mean_SR'], t))
    crit = (
        f'max closed-loop SR (correction on, {episodes} validation worlds per '
        f'kind {"/".join(kinds)}, `{robot}`, seeds from '
        f'{CLOSED_LOOP_SEED0}; ties: larger tau) among {taus}; {taus} includes the offline '
        f'choice {sweep.tau:g} ({sweep.criterion})'
    )
    return TauSweep(best, sweep.rows, sweep.n_samples, crit, sweep.tau, scores)


def _calibrated_metadata(checkpoint, sweep: TauSweep, data: dict) -> dict:
    """The checkpoint's metadata with the chosen tau, its criterion and ``data`` (JSON)."""
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import CORRECTION_THRESHOLD_KEY

    meta = read_metadata(checkpoint)
    extra = {k: v for k, v in meta.items() if k not in ('format', 'ea_nav_config')}
    extra[CORRECTION_THRESHOLD_KEY] = f'{sweep.tau:g}'
    extra['correction_threshold_criterion'] = sweep.criterion
    extra['correction_threshold_data'] = json.dumps(data)
    return extra


def _write_report(
    path, checkpoint, val_data, n_episodes: int, sweep: TauSweep, labels: str
) -> Path:
    from ea_nav_core.evaluate.report import fmt, fmt_pct, markdown_table, write_markdown

    rows = [
        [
            f'{r["tau"]:.2f}'
            + (' (chosen)' if r['tau'] == sweep.tau else '')
            + (' (offline choice)' if r['tau'] == sweep.offline_tau else ''),
            fmt_pct(r['CSR']),
            fmt(r['MDA'], 1),
            fmt_pct(r['IoU_bin']),
            fmt_pct(r['decoded']),
        ]
        for r in sweep.rows
    ]
    return write_markdown(
        path,
        'Calibration of tau (correction threshold)',
        [
            f'Checkpoint `{checkpoint}`; validation episodes `{" ".join(map(str, val_data))}` '
            f'({n_episodes} episodes, not trained on, not the held-out test set); '
            f'{sweep.n_samples} high-risk samples pooled over the five sizes S..L, labelled '
            f'from {_LABEL_WORDS[labels]}. '
            f'Criterion: {sweep.criterion}. Chosen tau = **{sweep.tau:g}**. "Decoded": share '
            'of samples with some bin above tau (the rest stop and turn in place).',
            markdown_table(['tau', 'CSR (%)', 'MDA (deg)', 'IoU_bin (%)', 'Decoded (%)'], rows),
            *_closed_loop_section(sweep),
        ],
    )


def _closed_loop_section(sweep: TauSweep) -> list[str]:
    from ea_nav_core.evaluate.report import fmt_pct, markdown_table

    if not sweep.closed_loop:
        return []
    kinds = [k for k in next(iter(sweep.closed_loop.values())) if k != 'mean_SR']
    rows = [
        [
            f'{tau:g}' + (' (chosen)' if tau == sweep.tau else ''),
            *[f'{fmt_pct(r[k]["SR"])} / {fmt_pct(r[k]["CR"])}' for k in kinds],
            fmt_pct(r['mean_SR']),
        ]
        for tau, r in sweep.closed_loop.items()
    ]
    return [
        f'Closed loop on validation worlds (offline choice {sweep.offline_tau:g}), SR / CR %:',
        markdown_table(['tau', *[f'{k} SR / CR' for k in kinds], 'mean SR'], rows),
    ]
