"""Tables 2 and 3 from the offline test set (see ``offline.py``).

Rates come with their Wilson 95 % interval (``metrics.wilson_interval``) from the counts
behind them; ``LABEL_TEXT`` says in the report where the test labels come from
(``EvalConfig.test_labels``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ea_nav_core.evaluate.report import (
    fmt,
    fmt_pct,
    fmt_rate,
    markdown_table,
    pyplot,
    save_figure,
    write_markdown,
)

__all__ = ['perception_table', 'correction_table', 'LABEL_TEXT']

# The goals the tables are checked against (this project's, README "Training and evaluation"):
# Spatial Perception TPR and FAR at every size; correction CSR as a share of the samples that
# have any feasible bin (a body that fits nowhere caps CSR), and its mean deviation angle.
TPR_GOAL = 0.85
FAR_GOAL = 0.03
CSR_OF_CEILING_GOAL = 0.80
MDA_GOAL_DEG = 15.0

LABEL_TEXT = {
    'exact': (
        "labelled from the simulator's exact geometry (the episode's boxes this body can hit, "
        '`data.exact_labels`: footprint clearance along each trajectory, scaled and rotated '
        'risk trajectories, feasible bins), not from the depth-fusion labeller'
    ),
    'depth': (
        'labelled by the Risk Trajectory Augmentation from the recorded depth (the training '
        "labeller: RANSAC ground, fused occupancy), so the scores inherit that labeller's errors"
    ),
}


def _rate(num_mask, den_mask, digits: int = 1) -> str:
    num_mask, den_mask = np.asarray(num_mask, bool), np.asarray(den_mask, bool)
    return fmt_rate(int((num_mask & den_mask).sum()), int(den_mask.sum()), digits)


def _per_size(test, fn):
    sizes = list(dict.fromkeys(test.size))
    names = np.array(test.size)
    return {s: fn(names == s) for s in sizes}


def perception_table(
    cfg,
    test,
    pred_aug: np.ndarray,
    pred_noaug: np.ndarray | None,
    n_frames: int,
    n_episodes: int,
    max_distance_m: float = 3.0,
    labels: str = 'exact',
) -> tuple[Path, dict]:
    """Table 2. Labels are clipped at the model's ``max_distance_m`` (as its training
    targets are), so MAE does not count distances the model is never asked to tell apart."""
    from ea_nav_core.metrics import perception_metrics

    delta = cfg.risk_threshold
    true_min = np.minimum(test.dist.min(axis=1), max_distance_m)
    res_aug = _per_size(
        test, lambda m: perception_metrics(pred_aug[m].min(1), true_min[m], delta=delta)
    )
    res_no = (
        _per_size(
            test, lambda m: perception_metrics(pred_noaug[m].min(1), true_min[m], delta=delta)
        )
        if pred_noaug is not None
        else None
    )
    counts = _per_size(
        test,
        lambda m: (int(m.sum()), int((true_min[m] < delta).sum()), int((true_min[m] < 0).sum())),
    )
    rows = _perception_rows(
        test, true_min, delta, counts, (pred_aug, res_aug), (pred_noaug, res_no)
    )
    out = Path(cfg.out)
    _perception_plot(test, true_min, delta, pred_aug, pred_noaug, res_aug, res_no, out)
    md = write_markdown(
        out / 'table2_perception.md',
        'Table 2: Spatial Perception (sim)',
        [
            f'Held-out test set: {n_episodes} episodes (generator seed {cfg.test_seed}, robot '
            f'platforms, easy/hard/indoor), {n_frames} source frames (every '
            f'{cfg.test_frame_stride}th), each {LABEL_TEXT[labels]}, for every size (square '
            f'footprints on `{cfg.size_base}` height). High-risk: label min distance < {delta} '
            f'm; TPR, TPR*, FAR in % with the Wilson 95 % interval, MAE in m (labels clipped at '
            f'{max_distance_m:g} m as in training).',
            markdown_table(_perception_header(res_no is not None), rows),
            '![perception](table2_perception.png)',
            f'**Goal check** (TPR >= {TPR_GOAL:.0%} and FAR <= {FAR_GOAL:.0%} at every size, '
            'Aug >= 2x no-Aug TPR; the paper reports FAR under 2 %):\n'
            + '\n'.join(_perception_checks(res_aug, res_no)),
        ],
    )
    return md, {'aug': res_aug, 'noaug': res_no, 'counts': counts}


def _perception_header(with_noaug: bool) -> list[str]:
    header = [
        'Size',
        'Samples',
        'High-risk',
        'Collision',
        'TPR (Aug)',
        'TPR* (Aug)',
        'FAR (Aug)',
        'MAE m (Aug)',
    ]
    if with_noaug:
        header += ['TPR (no Aug)', 'TPR* (no Aug)', 'FAR (no Aug)', 'MAE m (no Aug)']
    return header


def _perception_rows(test, true_min, delta, counts, aug, noaug) -> list[list]:
    """One Table 2 row per size: counts, then TPR / TPR* / FAR / MAE with and without Aug.

    ``aug`` and ``noaug``: (predictions, per-size metrics); ``noaug``'s are None when absent.
    """
    names_all = np.array(test.size)

    def cells(pred, r, m):
        hi_pred = pred[m].min(1) < delta
        t = true_min[m]
        return [
            _rate(hi_pred, t < delta),
            _rate(hi_pred, t < 0),
            _rate(hi_pred, t >= delta, 2),
            fmt(r['MAE']),
        ]

    (pred_aug, res_aug), (pred_noaug, res_no) = aug, noaug
    rows = []
    for s, r in res_aug.items():
        m = names_all == s
        row = [s, *counts[s], *cells(pred_aug, r, m)]
        if res_no is not None:
            row += cells(pred_noaug, res_no[s], m)
        rows.append(row)
    return rows


def _perception_checks(res_aug: dict, res_no: dict | None) -> list[str]:
    """The goal check lines of Table 2, one per size."""
    checks = []
    for s, r in res_aug.items():
        ok = r['TPR'] >= TPR_GOAL and r['FAR'] <= FAR_GOAL
        line = (
            f'- {s}: TPR {fmt_pct(r["TPR"])} %, FAR {fmt_pct(r["FAR"], 2)} % -> '
            f'{"met" if ok else "not met"}'
        )
        if res_no is not None:
            a, b = r['TPR'], res_no[s]['TPR']
            if not (a == a and b == b):  # NaN: no high-risk sample of this size
                line += '; TPR ratio undefined (no high-risk sample)'
            elif b > 0:
                line += (
                    f'; TPR Aug / no Aug = {a / b:.2f}x (goal >= 2x: '
                    f'{"met" if a / b >= 2 else "not met"})'
                )
            else:
                line += f'; no-Aug TPR is 0 (goal >= 2x: {"met" if a > 0 else "not met"})'
        checks.append(line)
    return checks


def _perception_plot(test, true_min, delta, pred_aug, pred_noaug, res_aug, res_no, out: Path):
    """``table2_perception.png``: TPR per size, and predicted vs true minimum distance for
    the middle size."""
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    sizes = list(res_aug)
    x = np.arange(len(sizes))
    axes[0].bar(x - 0.2, [100 * res_aug[s]['TPR'] for s in sizes], 0.4, label='w/ Aug')
    if res_no is not None:
        axes[0].bar(x + 0.2, [100 * res_no[s]['TPR'] for s in sizes], 0.4, label='w/o Aug')
    axes[0].set_xticks(x, sizes)
    axes[0].set_ylabel('TPR (%)')
    axes[0].axhline(85, color='k', lw=0.8, ls='--')
    axes[0].legend()
    names = np.array(test.size)
    m = names == sizes[len(sizes) // 2]
    axes[1].scatter(true_min[m], pred_aug[m].min(1), s=4, alpha=0.5, label='w/ Aug')
    if pred_noaug is not None:
        axes[1].scatter(true_min[m], pred_noaug[m].min(1), s=4, alpha=0.5, label='w/o Aug')
    axes[1].plot([-0.5, 3], [-0.5, 3], 'k', lw=0.8)
    axes[1].axvline(delta, color='r', lw=0.8, ls=':')
    axes[1].axhline(delta, color='r', lw=0.8, ls=':')
    axes[1].set_xlabel(f'true min distance (m), size {sizes[len(sizes) // 2]}')
    axes[1].set_ylabel('predicted min distance (m)')
    axes[1].legend()
    save_figure(fig, out / 'table2_perception.png')


def correction_table(cfg, test, p_corr: np.ndarray, labels: str = 'exact') -> tuple[Path, dict]:
    delta = cfg.risk_threshold
    tau = cfg.correction_threshold
    res, rows = _correction_results(test, p_corr, delta, tau, np.random.default_rng(cfg.seed))
    out = Path(cfg.out)
    _correction_plot(res, out)
    md = write_markdown(
        out / 'table3_correction.md',
        'Table 3: Risk-Aware Correction (sim)',
        [
            f'The high-risk samples of the Table 2 test set (label min < {delta} m; '
            f'{LABEL_TEXT[labels]}). Rates in % with the Wilson 95 % interval. Ours: bins '
            f'with p > tau = {tau}, the smallest |angle| (docs/DESIGN.md rule); no decodable bin '
            'counts as a failure. Random: a uniform angle in [-45, 45] deg snapped to the nearest '
            'bin. '
            '"Any feasible" is the share of samples where at least one bin is feasible (the '
            'ceiling of CSR).',
            markdown_table(
                [
                    'Size',
                    'High-risk samples',
                    'Any feasible (%)',
                    'CSR (%)',
                    'MDA (deg)',
                    'IoU_bin (%)',
                    'Random CSR (%)',
                    'Random MDA (deg)',
                ],
                rows,
            ),
            '![correction](table3_correction.png)',
            f'**Goal check** (CSR >= {CSR_OF_CEILING_GOAL:.0%} of the "any feasible" ceiling, '
            f'MDA <= {MDA_GOAL_DEG:g} deg, above random at every size):\n'
            + '\n'.join(_correction_checks(res)),
        ],
    )
    return md, res


def _correction_results(test, p_corr, delta: float, tau: float, rng) -> tuple[dict, list]:
    """Per size, ours and the random baseline on the high-risk samples: (results, rows)."""
    from ea_nav_core.metrics import correction_metrics, random_correction_baseline

    true_min = test.dist.min(axis=1)
    risky = true_min < delta
    names = np.array(test.size)
    res = {}
    rows = []
    for s in dict.fromkeys(test.size):
        m = (names == s) & risky
        ours = correction_metrics(p_corr[m], test.feasible[m], tau)
        rand = random_correction_baseline(test.feasible[m], rng)
        any_feasible = float(test.feasible[m].any(1).mean()) if m.any() else float('nan')
        n = int(m.sum())
        res[s] = {'ours': ours, 'random': rand, 'n': n, 'any_feasible': any_feasible}
        k_any = int(test.feasible[m].any(1).sum())
        rows.append(
            [
                s,
                n,
                fmt_rate(k_any, n),
                fmt_rate(int(round(ours['CSR'] * n)) if n else 0, n),
                fmt(ours['MDA'], 1),
                fmt_pct(ours['IoU_bin']),
                fmt_rate(int(round(rand['CSR'] * n)) if n else 0, n),
                fmt(rand['MDA'], 1),
            ]
        )
    return res, rows


def _correction_checks(res: dict) -> list[str]:
    """The goal check lines of Table 3, one per size."""
    checks = []
    for s, r in res.items():
        o, q = r['ours'], r['random']
        need = CSR_OF_CEILING_GOAL * r['any_feasible']
        ok = o['CSR'] >= need and o['MDA'] <= MDA_GOAL_DEG and o['CSR'] > q['CSR']
        checks.append(
            f'- {s}: CSR {fmt_pct(o["CSR"])} % (goal {fmt_pct(need)} %, random '
            f'{fmt_pct(q["CSR"])} %), MDA {fmt(o["MDA"], 1)} deg -> {"met" if ok else "not met"}'
        )
    return checks


def _correction_plot(res: dict, out: Path) -> None:
    """``table3_correction.png``: CSR per size, ours against random."""
    plt = pyplot()
    fig, ax = plt.subplots(figsize=(6, 3.6))
    sizes = list(res)
    x = np.arange(len(sizes))
    ax.bar(x - 0.2, [100 * res[s]['ours']['CSR'] for s in sizes], 0.4, label='Ours')
    ax.bar(x + 0.2, [100 * res[s]['random']['CSR'] for s in sizes], 0.4, label='Random')
    goal = [100 * CSR_OF_CEILING_GOAL * res[s]['any_feasible'] for s in sizes]
    ax.scatter(x - 0.2, goal, marker='_', s=600, color='k', label='goal', zorder=3)
    ax.set_xticks(x, sizes)
    ax.set_ylabel('CSR (%)')
    ax.legend()
    save_figure(fig, out / 'table3_correction.png')
