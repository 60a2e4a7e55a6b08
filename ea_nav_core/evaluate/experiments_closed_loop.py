"""Experiments 3 (navigation), 4 (embodiment awareness) and 5 (pretraining ablation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ea_nav_core.embodiment import robot_profile
from ea_nav_core.evaluate.navigation import (
    episode_worlds,
    expected_route,
    nav_summary,
    run_methods,
)
from ea_nav_core.evaluate.report import fmt, fmt_pct, markdown_table, pyplot, write_markdown
from ea_nav_core.sim.catalogue import body_sizes

__all__ = ['navigation_experiment', 'embodiment_experiment', 'pretrain_experiment', 'NAV_METHODS']

NAV_METHODS = {
    'ours_corr': 'Ours (w/ corr)',
    'ours_nocorr': 'Ours (w/o corr)',
    'ours_notoken': 'Ours (w/o embodiment token, w/ corr)',
    'expert': 'Privileged expert (upper bound)',
    'reactive': 'Depth-only reactive',
}
NAV_KINDS = ('easy', 'hard', 'indoor')


def navigation_experiment(cfg, policies: dict, exclude: set[int], log) -> tuple[Path, dict]:
    """Table 4: SR / SPL / CR per world kind for the five methods."""
    profile = robot_profile(cfg.robot)
    methods = [m for m in NAV_METHODS if m in policies or m in ('expert', 'reactive')]
    results: dict[str, dict[str, dict]] = {}
    rows_csv = []
    for k_i, kind in enumerate(NAV_KINDS):
        worlds = episode_worlds(
            kind, profile, cfg.episodes, cfg.world_seed0 + 10_000 * k_i, exclude
        )
        outs = run_methods(
            methods, kind, profile, cfg.robot, worlds, policies, cfg.image_size, log, cfg.max_steps
        )
        for m in methods:
            results.setdefault(m, {})[kind] = nav_summary([o for o in outs if o.method == m])
        rows_csv += [o.as_row() for o in outs]
    header = ['Method'] + [f'{k} {x}' for k in NAV_KINDS for x in ('SR', 'SPL', 'CR')]
    rows = [
        [NAV_METHODS[m]]
        + [
            v
            for k in NAV_KINDS
            for v in (
                fmt_pct(results[m][k]['SR']),
                fmt_pct(results[m][k]['SPL']),
                fmt_pct(results[m][k]['CR']),
            )
        ]
        for m in methods
    ]
    goal = []
    if 'ours_corr' in results and 'ours_nocorr' in results:
        for kind in ('hard', 'indoor'):
            a, b = results['ours_corr'][kind], results['ours_nocorr'][kind]
            if b['SR'] > 0:
                rel = (a['SR'] - b['SR']) / b['SR']
                rel_txt, sr_ok = f'{100 * rel:+.0f} %', rel >= 0.25
            else:  # w/o corr never succeeded: any success with it is an infinite gain
                rel_txt, sr_ok = ('+inf' if a['SR'] > 0 else 'undefined (both 0)'), a['SR'] > 0
            cr_ok = a['CR'] <= 0.5 * b['CR']
            goal.append(
                f'- `{kind}`: SR w/ corr {fmt_pct(a["SR"])} % vs w/o {fmt_pct(b["SR"])} '
                f'% (relative {rel_txt}, goal >= +25 %: '
                f'{"met" if sr_ok else "not met"}); CR {fmt_pct(a["CR"])} % vs '
                f'{fmt_pct(b["CR"])} % (goal at most half: '
                f'{"met" if cr_ok else "not met"})'
            )
    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    width = 0.8 / len(methods)
    for i, m in enumerate(methods):
        xs = np.arange(len(NAV_KINDS)) + i * width
        axes[0].bar(xs, [100 * results[m][k]['SR'] for k in NAV_KINDS], width, label=m)
        axes[1].bar(xs, [100 * results[m][k]['CR'] for k in NAV_KINDS], width, label=m)
    for ax, name in zip(axes, ('SR (%)', 'CR (%)'), strict=True):
        ax.set_xticks(np.arange(len(NAV_KINDS)) + 0.4 - width / 2, NAV_KINDS)
        ax.set_ylabel(name)
        ax.set_ylim(0, 100)
    axes[0].legend(fontsize=7)
    fig.suptitle(f'Closed-loop navigation, {cfg.robot}, {cfg.episodes} episodes per cell')
    fig.tight_layout()
    out = Path(cfg.out)
    fig.savefig(out / 'table4_navigation.png', dpi=110)
    plt.close(fig)
    _write_csv(out / 'table4_navigation_episodes.csv', rows_csv)
    md = write_markdown(
        out / 'table4_navigation.md',
        'Table 4: closed-loop navigation (sim)',
        [
            f'Body: `{cfg.robot}`; {cfg.episodes} held-out worlds per kind (seeds from '
            f'{cfg.world_seed0}, +10000 per kind), the same worlds for every method. An episode '
            'ends at the goal (success), at the first collision (counted by CR) or at the step '
            'limit. SR, SPL, CR in %.',
            markdown_table(header, rows),
            '![navigation](table4_navigation.png)',
            '**Goal check** (with-correction SR >= 1.25x without in `hard` and `indoor`, '
            'CR at most half):\n'
            + ('\n'.join(goal) if goal else '- not evaluated (missing models)'),
        ],
    )
    return md, results


def _write_csv(path: Path, rows: list[dict]) -> None:
    import csv

    if not rows:
        return
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


EMBODIMENT_KINDS = ('gap', 'overhang', 'curb')


def embodiment_experiment(cfg, policies: dict, exclude: set[int], log) -> tuple[Path, dict]:
    """Fig. 8 / Table 5: route by size, SR and CR per size in gap / overhang / curb."""
    from ea_nav_core.sim.plot import plot_topdown

    results = {}
    rows = []
    rows_csv = []
    plots = []
    out = Path(cfg.out)
    for r_i, robot in enumerate(cfg.embodiment_robots):
        sizes = body_sizes(robot)
        for k_i, kind in enumerate(EMBODIMENT_KINDS):
            seed0 = cfg.world_seed0 + 100_000 + 10_000 * (3 * r_i + k_i)
            # the same worlds for the three sizes: take seeds where every size has a path
            base = sizes['Body']
            worlds = []
            seed = seed0
            while len(worlds) < cfg.embodiment_episodes and seed < seed0 + 2000:
                cand = episode_worlds(kind, base, 1, seed, exclude)[0]
                seed = cand[0].seed + 1
                if all(expected_route(cand[0], p) is not None for p in sizes.values()):
                    worlds.append(cand[0])
            traj_for_plot = {}
            risky_for_plot = []
            for size, prof in sizes.items():
                from ea_nav_core.evaluate.controllers import path_length_m
                from ea_nav_core.sim.expert import Expert

                ws = [(w, path_length_m(Expert(w, prof).path)) for w in worlds]
                outs = run_methods(
                    ['ours_corr'],
                    kind,
                    prof,
                    f'{robot}:{size}',
                    ws,
                    policies,
                    cfg.image_size,
                    log,
                    cfg.max_steps,
                )
                expected = [expected_route(w, prof) for w in worlds]
                match = [o.route == e for o, e in zip(outs, expected, strict=True)]
                s = nav_summary(outs)
                taken = [o.route or 'none' for o in outs]
                results[(robot, kind, size)] = {
                    **s,
                    'route_match': float(np.mean(match)),
                    'expected': expected,
                    'taken': taken,
                }
                rows.append(
                    [
                        robot,
                        kind,
                        size,
                        fmt_pct(float(np.mean(match))),
                        ', '.join(f'{r}:{taken.count(r)}' for r in sorted(set(taken))),
                        ', '.join(
                            f'{r}:{expected.count(r)}' for r in sorted({str(e) for e in expected})
                        ),
                        fmt_pct(s['SR']),
                        fmt_pct(s['CR']),
                    ]
                )
                for o, e in zip(outs, expected, strict=True):
                    rows_csv.append({**o.as_row(), 'expected_route': e})
                traj_for_plot[f'{size} ({outs[0].route or "none"})'] = outs[0].trajectory
                for r in outs[0].risky_xy:
                    risky_for_plot.append(r)
            png = out / f'fig8_{robot}_{kind}.png'
            rp = np.concatenate(risky_for_plot) if risky_for_plot else None
            plot_topdown(
                worlds[0],
                traj_for_plot,
                png,
                risky_points=rp,
                title=f'{robot} in {kind} (seed {worlds[0].seed}): routes by size',
            )
            plots.append(png.name)
    good = [v for v in results.values()]
    overall_match = float(np.mean([v['route_match'] for v in good]))
    overall_cr = float(np.mean([v['CR'] for v in good]))
    _write_csv(out / 'table5_embodiment_episodes.csv', rows_csv)
    md = write_markdown(
        out / 'table5_embodiment.md',
        'Figure 8 / Table 5: embodiment awareness (sim)',
        [
            f'{cfg.embodiment_episodes} held-out worlds per (robot, kind); the same worlds for '
            'Body, Body+ (L, W x1.5) and Body++ (x2). The size-appropriate route is the one the '
            "privileged expert's plan takes for that body. Policy: ours with correction.",
            markdown_table(
                [
                    'Robot',
                    'World',
                    'Size',
                    'Route match (%)',
                    'Routes taken',
                    'Expected routes',
                    'SR (%)',
                    'CR (%)',
                ],
                rows,
            ),
            f'**Goal check**: route match over all cells {fmt_pct(overall_match)} % '
            f'(goal >= 90 %: {"met" if overall_match >= 0.9 else "not met"}); mean CR '
            f'{fmt_pct(overall_cr)} % '
            f'(goal <= 10 %: {"met" if overall_cr <= 0.1 else "not met"}).',
            '\n'.join(f'![{p}]({p})' for p in plots),
        ],
    )
    return md, results


def pretrain_experiment(cfg, runs: list[str], val_loss: dict, sr: dict) -> Path:
    """Fig. 7(b): stage-1 training loss curves, held-out BC loss and SR, with/without token."""
    from ea_nav_core.train.metrics_log import read_metrics_csv

    plt = pyplot()
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.6))
    rows = []
    for run in runs:
        label = Path(run).name
        data = read_metrics_csv(Path(run) / 'metrics.csv')
        steps = [r['step'] for r in data if 'loss_action' in r]
        loss = [r['loss_action'] for r in data if 'loss_action' in r]
        axes[0].plot(steps, loss, label=label)
        tail = float(np.mean(loss[-5:])) if loss else float('nan')
        rows.append(
            [
                label,
                fmt(tail, 4),
                fmt(val_loss.get(run), 4),
                ' / '.join(f'{k} {fmt_pct(v["SR"])}' for k, v in sr.get(run, {}).items()),
            ]
        )
    axes[0].set_xlabel('step')
    axes[0].set_ylabel('BC loss (train, normalised deltas MSE)')
    axes[0].set_yscale('log')
    axes[0].legend()
    labels = [Path(r).name for r in runs]
    axes[1].bar(labels, [val_loss.get(r, np.nan) for r in runs])
    axes[1].set_ylabel('held-out BC loss')
    fig.tight_layout()
    out = Path(cfg.out)
    fig.savefig(out / 'fig7b_pretrain_ablation.png', dpi=110)
    plt.close(fig)
    return write_markdown(
        out / 'fig7b_pretrain_ablation.md',
        'Figure 7(b): embodiment token in pretraining (sim)',
        [
            'Stage 1 only (behaviour cloning of the action branch), same data, seed and steps; '
            'the only difference is `use_embodiment_token`. Train loss = mean of the last 5 '
            'logged values; held-out loss on the held-out test episodes; closed-loop SR '
            f'without correction ({cfg.ablation_episodes} worlds per kind, `{cfg.robot}`).',
            markdown_table(['Run', 'Train BC loss (end)', 'Held-out BC loss', 'SR (%)'], rows),
            '![pretrain ablation](fig7b_pretrain_ablation.png)',
        ],
    )
