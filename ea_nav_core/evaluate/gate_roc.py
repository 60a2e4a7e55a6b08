"""How well Spatial Perception separates high-risk from safe trajectories, apart from where the
gate's threshold sits (``ea-nav gate-roc``).

Table 2 scores one operating point: "predicted minimum < delta_s" against "label minimum <
delta_s". Training that moves every prediction down raises TPR and FAR together and leaves the
separation as it was. This module scores the separation itself on the same held-out test set:

- ``AUC``: the probability that a truly high-risk trajectory gets a lower predicted minimum
  than a truly safe one (ties count half);
- ``TPR at FAR <= x``: the TPR of the best threshold whose FAR stays within ``x`` (what the
  head could reach at that FAR if the threshold were moved), and that threshold.

Each split is reported apart: the recorded plans (the expert's own trajectory, what the node
feeds the head at run time) and the augmented risk trajectories (scaled and rotated into boxes;
nearly all collide, so they are easy).
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.metrics import perception_metrics

__all__ = ['separation', 'gate_roc_rows', 'gate_roc_markdown', 'FAR_TARGETS']

FAR_TARGETS = (0.01, 0.03, 0.05)


def separation(pred_min, true_min, delta: float, far_targets=FAR_TARGETS) -> dict:
    """AUC and, per FAR target, the reachable TPR and its threshold, of (N,) minima in metres.

    NaN where a class is empty. The threshold for target ``x`` is the largest ``t`` with
    ``mean(pred_safe < t) <= x``: the ``floor(x * n_safe)``-th smallest safe prediction."""
    pred = np.asarray(pred_min, np.float64).reshape(-1)
    true = np.asarray(true_min, np.float64).reshape(-1)
    if pred.shape != true.shape:
        raise ValueError(f'pred_min {pred.shape} and true_min {true.shape} must match')
    high = true < delta
    risky, safe = pred[high], np.sort(pred[~high])
    out: dict = {'n_high': int(high.sum()), 'n_safe': int((~high).sum())}
    if len(risky) == 0 or len(safe) == 0:
        out['AUC'] = math.nan
        for x in far_targets:
            out[f'TPR@{x:g}'], out[f'thr@{x:g}'] = math.nan, math.nan
        return out
    # Mann-Whitney: share of (risky, safe) pairs ordered right, ties half
    below = np.searchsorted(safe, risky, side='right')  # safe <= r
    strictly = np.searchsorted(safe, risky, side='left')  # safe < r
    above = len(safe) - below  # safe > r: ordered right
    out['AUC'] = float((above + 0.5 * (below - strictly)).sum() / (len(risky) * len(safe)))
    for x in far_targets:
        k = int(math.floor(x * len(safe) + 1e-9))
        thr = float(safe[k]) if k < len(safe) else math.inf
        out[f'TPR@{x:g}'] = float(np.mean(risky < thr))
        out[f'thr@{x:g}'] = thr
    return out


def gate_roc_rows(pred, dist, is_plan, delta: float, max_distance_m: float) -> dict:
    """``separation`` of (N, H) predictions against (N, H) labels (clipped at the model's
    ``max_distance_m``, as in Table 2), for all samples, the recorded plans and the risk
    trajectories (``is_plan`` (N,) bool)."""
    pm = np.asarray(pred).min(axis=1)
    tm = np.minimum(np.asarray(dist).min(axis=1), max_distance_m)
    plan = np.asarray(is_plan, bool)
    rows = {}
    for name, m in (('all', np.ones_like(plan)), ('recorded plans', plan), ('risk', ~plan)):
        at_delta = perception_metrics(pm[m], tm[m], delta=delta)  # Table 2's operating point
        rows[name] = separation(pm[m], tm[m], delta)
        rows[name].update(TPR=at_delta['TPR'], FAR=at_delta['FAR'])
    return rows


def _pct(v: float) -> str:
    return '-' if not math.isfinite(v) else f'{100.0 * v:.1f}'


def gate_roc_markdown(results: dict, delta: float) -> str:
    """One table: a row per (checkpoint, split) of ``{label: gate_roc_rows(...)}``."""
    head = ['Checkpoint', 'Samples', 'High-risk', 'Safe', f'TPR @ {delta:g} m', 'FAR', 'AUC']
    head += [f'TPR @ FAR <= {100 * x:g} % (thr m)' for x in FAR_TARGETS]
    lines = ['| ' + ' | '.join(head) + ' |', '|' + '---|' * len(head)]
    for label, rows in results.items():
        for split, r in rows.items():
            cells = [f'`{label}`', split, str(r['n_high']), str(r['n_safe'])]
            cells += [_pct(r['TPR']), _pct(r['FAR'])]
            cells.append('-' if not math.isfinite(r['AUC']) else f'{r["AUC"]:.3f}')
            for x in FAR_TARGETS:
                thr = r[f'thr@{x:g}']
                cells.append(f'{_pct(r[f"TPR@{x:g}"])} ({thr:.2f})' if math.isfinite(thr) else '-')
            lines.append('| ' + ' | '.join(cells) + ' |')
    return '\n'.join(lines)
