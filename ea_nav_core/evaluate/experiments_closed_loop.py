"""Experiments 3 (navigation, Table 4), 4 (embodiment awareness, Fig. 8 / Table 5) and the SR
half of 5 (pretraining ablation, Fig. 7(b)), in closed loop on held-out worlds.

Every method runs on the same worlds of a cell (the first worlds from the cell's seed on which
the privileged expert finds a path for the body, training world seeds skipped). Episodes run in
the worker pool (``parallel.WorkerPool``); each rate is reported with its Wilson 95 % interval,
each difference of rates with Newcombe's interval (``metrics``).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ea_nav_core.embodiment import ROBOT_PROFILES
from ea_nav_core.evaluate.config import NAV_KINDS
from ea_nav_core.evaluate.navigation import rate_summary, select_worlds
from ea_nav_core.evaluate.parallel import EpisodeJob, run_episode_job
from ea_nav_core.evaluate.report import (
    fmt,
    fmt_diff,
    fmt_pct,
    fmt_rate,
    markdown_table,
    pyplot,
    save_figure,
    write_markdown,
)

__all__ = [
    'navigation_experiment',
    'embodiment_experiment',
    'pretrain_closed_loop',
    'pretrain_experiment',
    'paired_effect',
    'route_match',
    'NAV_METHODS',
    'NAV_KINDS',
    'EMBODIMENT_KINDS',
    'BODY_SIZES',
]

NAV_METHODS = {
    'ours_corr': 'Ours (w/ corr)',
    'ours_stoponly': 'Ours (stop-turn only)',
    'ours_nocorr': 'Ours (w/o corr)',
    'ours_nocapture': 'Ours (w/ corr, w/o goal capture)',
    'ours_noguard': 'Ours (w/ corr, w/o depth guard)',
    'ours_verified': 'Ours (w/ corr, guard, verified correction and speed cap)',
    'ours_scan': "Ours (w/ corr, look around first: the node's default)",
    'ours_scan_goal': 'Ours (look around first, the best heading nearest the goal)',
    'ours_scan_stoponly': 'Ours (look around first, stop-turn only)',
    'ours_scan_nocorr': 'Ours (look around first, w/o corr)',
    'ours_scan_rescan': 'Ours (look around first and again when stuck)',
    'ours_scan_rescan_any': 'Ours (look around first and again when stuck, any heading)',
    'ours_notoken': 'Ours (w/o embodiment token, w/ corr)',
    'reactive': 'Depth-only reactive',
    'expert': 'Privileged expert (upper bound)',
}
EMBODIMENT_KINDS = ('gap', 'overhang', 'curb')
BODY_SIZES = ('Body', 'Body+', 'Body++')
_CI_NOTE = (
    'Rates in % with their Wilson 95 % interval in brackets; differences in percentage points '
    "with Newcombe's hybrid Wilson score 95 % interval, paired by world (his method for paired "
    'data: every method runs on the same worlds, and the verdicts use it); "unpaired" columns '
    'give the interval that treats the two methods as independent (wider, conservative).'
)


def _worlds_table(first: str, skipped_no_path: str, worlds_info: dict) -> str:
    """Markdown table of the world seeds of each cell and how many were skipped."""
    return markdown_table(
        [first, 'Seeds', 'Training seeds skipped', skipped_no_path],
        [
            [k, f'{v["seeds"][0]}..{v["seeds"][-1]}', v['skipped_training'], v['skipped_no_path']]
            for k, v in worlds_info.items()
        ],
    )


def _write_csv(path: Path, rows: list[dict]) -> None:
    import csv

    if not rows:
        return
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def route_match(outcome, expected: str | None) -> bool:
    """Reached the goal (success, so no collision) by the size-appropriate route."""
    return bool(outcome.success and not outcome.collided and expected is not None) and (
        outcome.route == expected
    )


def paired_effect(a: list, b: list, flag: str = 'success') -> dict:
    """``flag`` rate of ``a`` minus that of ``b``, episodes paired by world (same order).

    Returns d, lo, hi (Newcombe's interval), n and the discordant worlds: ``a_only`` (a has the
    flag, b not) and ``b_only`` (``metrics.paired_difference``).
    """
    from ea_nav_core.metrics import paired_difference

    if [o.world_seed for o in a] != [o.world_seed for o in b]:
        raise ValueError('paired_effect: the two methods ran on different worlds')
    return paired_difference([getattr(o, flag) for o in a], [getattr(o, flag) for o in b])


def _verdict(effect: dict, better: str = 'higher') -> str:
    """What the paired interval of ``effect`` (``metrics.paired_difference``) resolves."""
    if effect['d'] != effect['d']:
        return 'undefined'
    if effect['lo_paired'] > 0:
        return f'{better} (paired interval above 0)'
    if effect['hi_paired'] < 0:
        return f'{"lower" if better == "higher" else "higher"} (paired interval below 0)'
    return 'no difference resolved at this n (paired interval contains 0)'


def _paired(effect: dict) -> str:
    return fmt_diff(effect['d'], effect['lo_paired'], effect['hi_paired'])


def _cell_log(log, label: str, s: dict) -> None:
    log(
        f'{label}: SR {s["SR"]:.2f} CR {s["CR"]:.2f} TO {s["TO"]:.2f} (n {s["n"]}, '
        f'corrections {s["corrections"]}, stop turns {s["stops"]})'
    )


# ------------------------------------------------------------------------------ Table 4
def navigation_experiment(
    cfg, pool, methods: list[str], exclude: set[int], log
) -> tuple[Path, dict]:
    """Table 4: SR / CR / timeouts with intervals per (robot, world kind, method)."""
    out = Path(cfg.out)
    jobs, worlds_info = _navigation_jobs(cfg, pool, methods, exclude)
    outs = pool.map(run_episode_job, jobs, desc='navigation episodes')
    by: dict[tuple, list] = {}
    for job, o in zip(jobs, outs, strict=True):
        by.setdefault((job.robot, job.kind, job.method), []).append(o)
    results: dict = {}
    kinds = list(cfg.nav_kinds)
    for robot in cfg.robot:
        for kind in kinds:
            for m in methods:
                s = rate_summary(by[(robot, kind, m)])
                results.setdefault(robot, {}).setdefault(kind, {})[m] = s
                _cell_log(log, f'{robot} {kind} {m}', s)
    rows_csv = [{**o.as_row(), 'robot': j.robot} for j, o in zip(jobs, outs, strict=True)]
    _write_csv(out / 'table4_navigation_episodes.csv', rows_csv)
    effects = {}
    sections = _navigation_intro(cfg, worlds_info)
    for robot in cfg.robot:
        sections.append(f'## `{robot}`')
        sections += _navigation_robot_tables(results[robot], methods, kinds)
        effects[robot] = _effects_section(robot, methods, kinds, by, sections)
    sections += _timeouts_section(rows_csv)
    png = out / 'table4_navigation.png'
    _navigation_plot(cfg, results, methods, png)
    sections.append(f'![navigation]({png.name})')
    md = write_markdown(
        out / 'table4_navigation.md', 'Table 4: closed-loop navigation (sim)', sections
    )
    return md, {'results': results, 'effects': effects, 'worlds': worlds_info}


def _timeouts_section(rows: list[dict]) -> list[str]:
    """Why the episodes timed out, per cell (``ea_nav_core.evaluate.timeouts``)."""
    from ea_nav_core.evaluate.timeouts import timeouts_report

    return [
        '## Why the timeouts',
        'Each timeout in the first of these causes that applies '
        '(`ea_nav_core/evaluate/timeouts.py`): *standing* (no motion commanded for half its '
        'ticks), *guard_held* (the depth guard replaced the command in a quarter of them), '
        '*blocked* (risky with no feasible bin in a quarter), *nearly_there* (ended within a '
        'quarter of the start-goal distance), *wandering* (drove at least that distance), '
        '*crawling* (the rest: turned, crept or dithered). In brackets: up to three world '
        'seeds of each, to trace.',
        timeouts_report(rows),
    ]


def _navigation_jobs(cfg, pool, methods: list[str], exclude: set[int]) -> tuple[list, dict]:
    """The episodes of Table 4 (every method on the same held-out worlds of each cell) and
    the worlds chosen per (robot, kind)."""
    jobs: list[EpisodeJob] = []
    worlds_info: dict = {}
    for robot in cfg.robot:
        for kind in cfg.nav_kinds:
            seed0 = cfg.world_seed0 + 10_000 * NAV_KINDS.index(kind)
            worlds, counts = select_worlds(pool, kind, robot, cfg.episodes, seed0, exclude)
            worlds_info[f'{robot}/{kind}'] = {
                'seed0': seed0,
                'seeds': [s for s, _ in worlds],
                **counts,
            }
            for m in methods:
                for s, plan in worlds:
                    jobs.append(
                        EpisodeJob(
                            m, kind, s, robot, '', plan[''][1], cfg.image_size, cfg.max_steps
                        )
                    )
    return jobs, worlds_info


def _navigation_intro(cfg, worlds_info: dict) -> list[str]:
    """The opening sections of Table 4: the protocol, the methods, the worlds."""
    return [
        f'Bodies: {", ".join(f"`{r}`" for r in cfg.robot)}; world kinds '
        f'{", ".join(f"`{k}`" for k in cfg.nav_kinds)}; {cfg.episodes} held-out worlds per '
        f'(body, kind), seeds counted up from {cfg.world_seed0} (+10000 per kind; the same '
        'seeds for every body), skipping training world seeds and worlds where the privileged '
        'expert finds no path for the body. Every method runs on the same worlds. An episode '
        'ends at the goal (success), at the first collision (CR) or at the step limit '
        '(timeout, TO). ' + _CI_NOTE,
        '- **Ours (w/ corr)**: the deployed behaviour (risky plan: rotate by the smallest '
        'feasible correction bin; none feasible: stop and turn in place).\n'
        '- **Ours (stop-turn only)**: every risky plan stops and turns in place; the correction '
        'head never rotates a plan (it still picks the side of the turn, as in the deployed '
        'stop turn).\n'
        '- **Ours (w/o corr)**: risky plans are driven as predicted.\n'
        "- **Ours (look around first, ...)**: the same three with the node's look-around "
        'before driving to each goal (the first is what the node runs).\n'
        '- Ticks: *corrections* = ticks whose plan was rotated by a non-zero bin, *stop turns* '
        '= ticks with no forward motion because of risk, *risky* = ticks whose raw plan was '
        "predicted under the risk threshold; totals over the cell's episodes.",
        _worlds_table('Body / kind', 'No expert path skipped', worlds_info),
    ]


def _navigation_robot_tables(res: dict, methods: list[str], kinds: list[str]) -> list[str]:
    """One body's SR table (method x kind) and its detailed table (method, kind)."""
    sr_table = markdown_table(
        ['Method'] + [f'{k} SR' for k in kinds],
        [
            [NAV_METHODS[m]] + [fmt_rate(res[k][m]['success'], res[k][m]['n']) for k in kinds]
            for m in methods
        ],
    )
    rows = []
    for m in methods:
        for k in kinds:
            s = res[k][m]
            rows.append(
                [
                    NAV_METHODS[m],
                    k,
                    s['n'],
                    fmt_rate(s['success'], s['n']),
                    fmt_rate(s['collided'], s['n']),
                    fmt_rate(s['timeout'], s['n']),
                    fmt_pct(s['SPL']),
                    s['corrections'],
                    s['stops'],
                    s['risky_ticks'],
                    s['ticks'],
                ]
            )
    detail = markdown_table(
        [
            'Method',
            'World',
            'n',
            'SR',
            'CR',
            'Timeout',
            'SPL',
            'Correction ticks',
            'Stop-turn ticks',
            'Risky ticks',
            'Ticks',
        ],
        rows,
    )
    return [sr_table, detail]


def _pooled(by: dict, robot: str, method: str, kinds: list[str]) -> list:
    return [o for k in kinds for o in by[(robot, k, method)]]


def _effects_section(
    robot: str, methods: list[str], kinds: list[str], by: dict, sections: list[str]
) -> dict:
    """The paired comparisons of the ablations, appended to ``sections``; returns them."""
    pairs = [
        ('ours_corr', 'ours_stoponly', "the correction head's own effect"),
        ('ours_stoponly', 'ours_nocorr', "the stop turn's effect"),
        ('ours_corr', 'ours_nocorr', "correction + stop turn together (the paper's ablation)"),
        ('ours_corr', 'ours_nocapture', "goal capture's own effect"),
        ('ours_corr', 'ours_noguard', "the depth guard's own effect"),
        ('ours_verified', 'ours_corr', 'verified correction and the speed cap (off by default)'),
        ('ours_scan', 'ours_corr', 'looking around before driving'),
        ('ours_scan_goal', 'ours_scan', "the scan's preference for the goal's direction"),
        ('ours_scan', 'ours_scan_stoponly', "the correction head's own effect, as the node runs"),
        ('ours_scan', 'ours_scan_nocorr', 'correction + stop turn together, as the node runs'),
        ('ours_scan_rescan', 'ours_scan', 'looking around again when stuck'),
        ('ours_scan_rescan_any', 'ours_scan', 'looking around again when stuck, any heading'),
    ]
    effects: dict = {}
    for a, b, what in pairs:
        if a not in methods or b not in methods:
            continue
        rows = []
        eff_pair: dict = {}
        for kind in (*kinds, 'all'):
            ea = _pooled(by, robot, a, kinds) if kind == 'all' else by[(robot, kind, a)]
            eb = _pooled(by, robot, b, kinds) if kind == 'all' else by[(robot, kind, b)]
            sr = paired_effect(ea, eb, 'success')
            cr = paired_effect(ea, eb, 'collided')
            eff_pair[kind] = {'SR': sr, 'CR': cr}
            sa, sb = sum(o.success for o in ea), sum(o.success for o in eb)
            rows.append(
                [
                    kind,
                    sr['n'],
                    fmt_rate(sa, sr['n']),
                    fmt_rate(sb, sr['n']),
                    _paired(sr),
                    fmt_diff(sr['d'], sr['lo'], sr['hi']),
                    f'{sr["a_only"]} / {sr["b_only"]}',
                    _paired(cr),
                    _verdict(sr),
                ]
            )
        effects[f'{a}-{b}'] = eff_pair
        sections.append(
            f'**{NAV_METHODS[a]} minus {NAV_METHODS[b]}** on `{robot}`: {what}. '
            '"Worlds won" counts the worlds where only one of the two succeeded.'
        )
        sections.append(
            markdown_table(
                [
                    'World',
                    'n',
                    f'SR {NAV_METHODS[a]}',
                    f'SR {NAV_METHODS[b]}',
                    'Delta SR (pp), paired 95 %',
                    'Delta SR, unpaired 95 %',
                    'Worlds won (first / second)',
                    'Delta CR (pp), paired 95 %',
                    'SR verdict (paired)',
                ],
                rows,
            )
        )
    if 'ours_corr' in methods and 'ours_nocorr' in methods:
        goal = []
        for kind in [k for k in ('hard', 'indoor') if k in kinds]:
            a, b = by[(robot, kind, 'ours_corr')], by[(robot, kind, 'ours_nocorr')]
            sa, sb = np.mean([o.success for o in a]), np.mean([o.success for o in b])
            ca, cb = np.mean([o.collided for o in a]), np.mean([o.collided for o in b])
            sr_ok = sa >= 1.25 * sb and sa > 0
            eff = effects['ours_corr-ours_nocorr'][kind]['SR']
            goal.append(
                f'- `{kind}`: SR {fmt_pct(sa)} vs {fmt_pct(sb)} % (goal w/ corr >= 1.25x w/o: '
                f'{"met" if sr_ok else "not met"} on the point estimates; difference '
                f'{_paired(eff)} pp, paired: {_verdict(eff)}); CR '
                f'{fmt_pct(ca)} vs {fmt_pct(cb)} % (goal at most half: '
                f'{"met" if ca <= 0.5 * cb else "not met"})'
            )
        sections.append(f'**Goal check** on `{robot}`:\n' + '\n'.join(goal))
    return effects


def _navigation_plot(cfg, results: dict, methods: list[str], png: Path) -> None:
    plt = pyplot()
    robots = list(results)
    fig, axes = plt.subplots(len(robots), 2, figsize=(12, 3.8 * len(robots)), squeeze=False)
    width = 0.8 / len(methods)
    for r_i, robot in enumerate(robots):
        for c_i, (rate, label) in enumerate((('SR', 'SR (%)'), ('CR', 'CR (%)'))):
            ax = axes[r_i, c_i]
            for i, m in enumerate(methods):
                xs = np.arange(len(cfg.nav_kinds)) + i * width
                vals = np.array([100 * results[robot][k][m][rate] for k in cfg.nav_kinds])
                ci = np.array([results[robot][k][m][f'{rate}_ci'] for k in cfg.nav_kinds]) * 100
                err = np.stack([vals - ci[:, 0], ci[:, 1] - vals])
                ax.bar(xs, vals, width, yerr=err, capsize=2, label=m)
            ax.set_xticks(np.arange(len(cfg.nav_kinds)) + 0.4 - width / 2, cfg.nav_kinds)
            ax.set_ylabel(label)
            ax.set_ylim(0, 100)
            ax.set_title(f'{robot}: {rate} with Wilson 95 % intervals', fontsize=9)
        axes[r_i, 0].legend(fontsize=7)
    fig.suptitle(f'Closed-loop navigation, {cfg.episodes} worlds per cell')
    save_figure(fig, png)


# --------------------------------------------------------------------------- Table 5 / Fig. 8
def embodiment_experiment(
    cfg, pool, methods: list[str], exclude: set[int], log
) -> tuple[Path, dict]:
    """Fig. 8 / Table 5: route match, SR, CR per (robot, world kind, size, method).

    The size-appropriate route is the one the privileged expert's plan takes for that body in
    that world; an episode is a route match only when it reaches the goal by that route."""
    from ea_nav_core.evaluate.route_view import route_view_markdown, route_view_summary
    from ea_nav_core.sim.plot import plot_topdown
    from ea_nav_core.sim.worlds import make_world

    out = Path(cfg.out)
    jobs, expected, cells, worlds_info = _embodiment_jobs(cfg, pool, methods, exclude)
    outs = pool.map(run_episode_job, jobs, desc='embodiment episodes')
    by, rows_csv = _route_matches(jobs, outs, expected)
    _write_csv(out / 'table5_embodiment_episodes.csv', rows_csv)
    results: dict = {}
    rows = []
    for m in methods:
        for robot, kind in cells:
            for size in BODY_SIZES:
                cell, row = _embodiment_cell(by[(robot, kind, size, m)])
                results['/'.join((m, robot, kind, size))] = cell
                _cell_log(log, f'{m} {robot} {kind} {size}', cell)
                rows.append([NAV_METHODS[m], robot, kind, size, *row])
    overall, overall_rows = _embodiment_overall(methods, results)
    plots = _embodiment_plots(cfg, cells, worlds_info, by, methods, out, make_world, plot_topdown)
    md = write_markdown(
        out / 'table5_embodiment.md',
        'Figure 8 / Table 5: embodiment awareness (sim)',
        [
            f'{cfg.embodiment_episodes} held-out worlds per (robot, kind), seeds from '
            f'{cfg.world_seed0 + 100_000} (+10000 per kind, +30000 per robot slot: '
            f'{", ".join(EMBODIMENT_ROBOT_SLOTS)}), the same worlds for Body, '
            'Body+ (L, W x1.5) and Body++ (x2): worlds where the privileged expert has a path '
            'for all three sizes through one of the route regions. The size-appropriate route '
            "is the one the expert's plan takes for that body in that world. **Route match**: "
            'the episode reached the goal (success, no collision) by that route; a stuck, '
            'timed-out or collided episode is never a match, whatever region it visited. '
            '"Stalled timeouts": timeouts that commanded (almost) no motion, the goal still '
            'more than 1 m away, for at least half their ticks. '
            '"Wrong-route successes": reached the goal by another route. ' + _CI_NOTE,
            markdown_table(
                [
                    'Method',
                    'Robot',
                    'World',
                    'Size',
                    'n',
                    'Route match',
                    'SR',
                    'CR',
                    'Timeout',
                    'Stalled timeouts',
                    'Wrong-route successes',
                    'Expected routes',
                    'Routes of successes',
                    'Regions visited (all episodes)',
                ],
                rows,
            ),
            '**Over all cells** (pooled episodes; route match per size over both robots and '
            'three kinds):',
            markdown_table(
                [
                    'Method',
                    'n',
                    'Route match',
                    *(f'Route match {s}' for s in BODY_SIZES),
                    'SR',
                    'CR',
                    'Stalled timeouts',
                ],
                overall_rows,
            ),
            _embodiment_checks(overall),
            route_view_markdown(route_view_summary(rows_csv, world_of=make_world))
            + '\n\nThe policy has no map: it heads for a route it sees but has to find one it '
            'does not (``ea_nav_core.evaluate.route_view``).',
            _worlds_table('Robot / kind', 'Skipped (no path / route)', worlds_info),
            '\n'.join(f'![{p}]({p})' for p in plots),
        ],
    )
    return md, {'cells': results, 'overall': overall, 'worlds': worlds_info}


# Table 5's world seeds of a robot come from its slot here, not from its place in
# ``embodiment_robots``: a run of the Go2 alone gets the Go2's worlds of the two-robot run
# (until 2026-12-25 the place in the list counted, so it got the TurtleBot 4's). The first two
# slots are the default list's order, so every default run keeps its worlds.
EMBODIMENT_ROBOT_SLOTS = ('turtlebot4', 'go2', 'turtlebot3_burger')


def embodiment_robot_slot(robot: str) -> int:
    """The robot's fixed slot in Table 5's world seeds (``EMBODIMENT_ROBOT_SLOTS``; a robot
    of ``ROBOT_PROFILES`` not listed there follows them in that catalogue's order)."""
    if robot in EMBODIMENT_ROBOT_SLOTS:
        return EMBODIMENT_ROBOT_SLOTS.index(robot)
    rest = [r for r in ROBOT_PROFILES if r not in EMBODIMENT_ROBOT_SLOTS]
    if robot not in rest:
        raise KeyError(f'robot {robot!r} is not in ROBOT_PROFILES')
    return len(EMBODIMENT_ROBOT_SLOTS) + rest.index(robot)


def _embodiment_jobs(cfg, pool, methods: list[str], exclude: set[int]):
    """The episodes of Table 5 (every method and size on the same worlds of each cell):
    ``(jobs, expected route per (robot, kind, size, seed), cells, worlds per cell)``."""
    jobs: list[EpisodeJob] = []
    expected: dict[tuple, str | None] = {}
    cells: list[tuple[str, str]] = []
    worlds_info: dict = {}
    for robot in cfg.embodiment_robots:
        r_i = embodiment_robot_slot(robot)
        for k_i, kind in enumerate(EMBODIMENT_KINDS):
            seed0 = cfg.world_seed0 + 100_000 + 10_000 * (3 * r_i + k_i)
            worlds, counts = select_worlds(
                pool,
                kind,
                robot,
                cfg.embodiment_episodes,
                seed0,
                exclude,
                sizes=BODY_SIZES,
                need_route=True,
            )
            cells.append((robot, kind))
            worlds_info[f'{robot}/{kind}'] = {
                'seed0': seed0,
                'seeds': [s for s, _ in worlds],
                **counts,
            }
            for m in methods:
                for size in BODY_SIZES:
                    for s, plan in worlds:
                        expected[(robot, kind, size, s)] = plan[size][0]
                        jobs.append(
                            EpisodeJob(
                                m,
                                kind,
                                s,
                                robot,
                                size,
                                plan[size][1],
                                cfg.image_size,
                                cfg.max_steps,
                            )
                        )
    return jobs, expected, cells, worlds_info


def _route_matches(jobs: list, outs: list, expected: dict) -> tuple[dict, list[dict]]:
    """Each episode with its expected route and whether it matched: grouped by (robot, kind,
    size, method) as (outcome, expected, match) items, and as the episode CSV's rows."""
    by: dict[tuple, list] = {}
    rows_csv = []
    for job, o in zip(jobs, outs, strict=True):
        exp = expected[(job.robot, job.kind, job.size, job.seed)]
        match = route_match(o, exp)
        by.setdefault((job.robot, job.kind, job.size, job.method), []).append((o, exp, match))
        rows_csv.append(
            {
                **o.as_row(),
                'robot': job.robot,
                'size': job.size,
                'expected_route': exp,
                'route_match': match,
            }
        )
    return by, rows_csv


def _embodiment_cell(items: list) -> tuple[dict, list]:
    """One (method, robot, kind, size) cell from its (outcome, expected route, match) items:
    its summary and its Table 5 row from ``n`` on."""
    from ea_nav_core.metrics import wilson_interval

    outs_c = [o for o, _, _ in items]
    s = rate_summary(outs_c)
    k_match = sum(match for _, _, match in items)
    wrong = sum(o.success and not match for o, _, match in items)
    taken = [o.route or 'none' for o in outs_c]
    taken_ok = [o.route or 'none' for o in outs_c if o.success]
    exp = [str(e) for _, e, _ in items]
    cell = {
        **s,
        'route_match_k': int(k_match),
        'route_match': k_match / s['n'],
        'route_match_ci': wilson_interval(k_match, s['n']),
        'wrong_route_successes': int(wrong),
        'taken': taken,
        'expected': exp,
    }
    row = [
        s['n'],
        fmt_rate(k_match, s['n']),
        fmt_rate(s['success'], s['n']),
        fmt_rate(s['collided'], s['n']),
        fmt_rate(s['timeout'], s['n']),
        s['stalled'],
        wrong,
        _counts(exp),
        _counts(taken_ok) or '-',
        _counts(taken),
    ]
    return cell, row


def _embodiment_overall(methods: list[str], results: dict) -> tuple[dict, list]:
    """Per method, the cells pooled: rates with intervals, and the 'over all cells' rows."""
    from ea_nav_core.metrics import wilson_interval

    overall: dict = {}
    overall_rows = []
    for m in methods:
        cells_m = [v for k, v in results.items() if k.startswith(m + '/')]
        n = sum(v['n'] for v in cells_m)
        k_match = sum(v['route_match_k'] for v in cells_m)
        k_coll = sum(v['collided'] for v in cells_m)
        k_succ = sum(v['success'] for v in cells_m)
        k_to = sum(v['timeout'] for v in cells_m)
        k_stall = sum(v['stalled'] for v in cells_m)
        overall[m] = {
            'n': n,
            'route_match': k_match / n if n else float('nan'),
            'route_match_ci': wilson_interval(k_match, n),
            'CR': k_coll / n if n else float('nan'),
            'CR_ci': wilson_interval(k_coll, n),
            'SR': k_succ / n if n else float('nan'),
            'timeouts': int(k_to),
            'stalled_timeouts': int(k_stall),
        }
        per_size = []
        for size in BODY_SIZES:
            cs = [
                v for k, v in results.items() if k.startswith(m + '/') and k.endswith('/' + size)
            ]
            ns, ks = sum(v['n'] for v in cs), sum(v['route_match_k'] for v in cs)
            per_size.append(fmt_rate(ks, ns))
        overall_rows.append(
            [
                NAV_METHODS[m],
                n,
                fmt_rate(k_match, n),
                *per_size,
                fmt_rate(k_succ, n),
                fmt_rate(k_coll, n),
                f'{k_stall} of {k_to}',
            ]
        )
    return overall, overall_rows


def _embodiment_checks(overall: dict) -> str:
    """The goal check of what the node runs (``ours_scan`` if evaluated, else ``ours_corr``)
    and the expert's ceiling, as Markdown ('' if neither)."""
    checks = []
    deployed = next((m for m in ('ours_scan', 'ours_corr') if m in overall), None)
    if deployed is not None:
        o = overall[deployed]
        checks.append(
            f'**Goal check** ({NAV_METHODS[deployed]}): route match over all cells '
            f'{fmt_pct(o["route_match"])} % {_ci(o["route_match_ci"])} (goal >= 90 %: '
            f'{"met" if o["route_match"] >= 0.9 else "not met"}); CR over all cells '
            f'{fmt_pct(o["CR"])} % {_ci(o["CR_ci"])} (goal <= 10 %: '
            f'{"met" if o["CR"] <= 0.1 else "not met"}).'
        )
    if 'expert' in overall:
        checks.append(
            f'The privileged expert, tracking its own plan, matches its route in '
            f'{fmt_pct(overall["expert"]["route_match"])} % of the episodes: the ceiling of the '
            'metric with this tracker and these route regions.'
        )
    return '\n'.join(checks) if checks else ''


def _ci(ci) -> str:
    from ea_nav_core.evaluate.report import fmt_ci

    return fmt_ci(ci)


def _counts(names: list[str]) -> str:
    return ', '.join(f'{r}:{names.count(r)}' for r in sorted(set(names)))


def _embodiment_plots(cfg, cells, worlds_info, by, methods, out, make_world, plot_topdown):
    """Top-down plot of the first world of each (robot, kind): one learned method's routes."""
    learned = [m for m in methods if m.startswith('ours')]
    method = learned[0] if learned else methods[0]
    plots = []
    for robot, kind in cells:
        seed = worlds_info[f'{robot}/{kind}']['seeds'][0]
        traj, risky = {}, []
        for size in BODY_SIZES:
            o, exp, match = by[(robot, kind, size, method)][0]
            state = 'success' if o.success else 'collision' if o.collided else 'timeout'
            traj[f'{size} ({o.route or "none"}, {state}; expected {exp})'] = o.trajectory
            risky.extend(o.risky_xy)
        png = out / f'fig8_{robot}_{kind}.png'
        plot_topdown(
            make_world(kind, seed),
            traj,
            png,
            risky_points=np.concatenate(risky) if risky else None,
            title=f'{robot} in {kind} (seed {seed}), {method}: routes by size',
        )
        plots.append(png.name)
    return plots


# --------------------------------------------------------------------------- Fig. 7(b), SR
def pretrain_closed_loop(
    cfg, pool, methods: dict[str, str], exclude: set[int], log
) -> dict[str, dict]:
    """SR (no correction) of the stage-1 checkpoints: ``methods`` maps a pool method key to its
    run directory; returns run -> kind -> ``rate_summary``. Body: ``cfg.robot[0]``."""
    robot = cfg.robot[0] if cfg.robot else 'turtlebot4'
    jobs = []
    for k_i, kind in enumerate(('easy', 'hard')):
        seed0 = cfg.world_seed0 + 200_000 + 10_000 * k_i
        worlds, _ = select_worlds(pool, kind, robot, cfg.ablation_episodes, seed0, exclude)
        for m in methods:
            for s, plan in worlds:
                jobs.append(
                    EpisodeJob(m, kind, s, robot, '', plan[''][1], cfg.image_size, cfg.max_steps)
                )
    outs = pool.map(run_episode_job, jobs, desc='pretrain ablation episodes')
    by: dict[tuple, list] = {}
    for job, o in zip(jobs, outs, strict=True):
        by.setdefault((methods[job.method], job.kind), []).append(o)
    sr: dict[str, dict] = {}
    for (run, kind), outs_c in by.items():
        s = rate_summary(outs_c)
        sr.setdefault(run, {})[kind] = s
        _cell_log(log, f'stage1 {Path(run).name} {kind}', s)
    return sr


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
                ' / '.join(
                    f'{k} {fmt_rate(v["success"], v["n"])}' for k, v in sr.get(run, {}).items()
                ),
            ]
        )
    axes[0].set_xlabel('step')
    axes[0].set_ylabel('BC loss (train, normalised deltas MSE)')
    axes[0].set_yscale('log')
    axes[0].legend()
    labels = [Path(r).name for r in runs]
    axes[1].bar(labels, [val_loss.get(r, np.nan) for r in runs])
    axes[1].set_ylabel('held-out BC loss')
    out = Path(cfg.out)
    save_figure(fig, out / 'fig7b_pretrain_ablation.png')
    robot = cfg.robot[0] if cfg.robot else 'turtlebot4'
    return write_markdown(
        out / 'fig7b_pretrain_ablation.md',
        'Figure 7(b): embodiment token in pretraining (sim)',
        [
            'Stage 1 only (behaviour cloning of the action branch), same data, seed and steps; '
            'the only difference is `use_embodiment_token`. Train loss = mean of the last 5 '
            'logged values; held-out loss on the held-out test episodes; closed-loop SR '
            f'without correction ({cfg.ablation_episodes} worlds per kind, `{robot}`, seeds '
            f'from {cfg.world_seed0 + 200_000}), in % with the Wilson 95 % interval.',
            markdown_table(['Run', 'Train BC loss (end)', 'Held-out BC loss', 'SR (%)'], rows),
            '![pretrain ablation](fig7b_pretrain_ablation.png)',
        ],
    )
