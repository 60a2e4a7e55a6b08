"""Why closed-loop episodes time out: each timeout put in one of six causes, from its row.

A timeout is an episode that neither arrived nor collided within the step limit
(``closed_loop.step_limit``). Its row (``EpisodeOutcome.as_row``, or a line of
``table4_navigation_episodes.csv`` / ``table5_embodiment_episodes.csv``) holds the tick counts
and distances that tell the kinds apart; the first cause that applies is the episode's:

==============  =========================================================================
cause           the row
==============  =========================================================================
standing        ``still_ticks`` >= half the steps: it commanded no motion with the goal
                far (``EpisodeOutcome.stalled``)
guard_held      ``guarded_ticks`` >= a quarter of the steps: the depth guard replaced the
                policy's command that often (``ea_nav_core.safety``)
blocked         ``stops`` >= a quarter of the steps: risky plans with no feasible
                correction bin, turned in place (state ``blocked``)
nearly_there    ``final_goal_m`` <= a quarter of ``straight_m``: most of the way done and
                out of time (slow, or circling near the goal)
wandering       ``path_length_m`` >= ``straight_m``: drove at least the start-goal distance
                and did not get there (loops, a wrong way, back and forth along a wall)
crawling        the rest: covered less than the start-goal distance in twice its time at the
                speed limit (turning on the spot, creeping, dithering)
==============  =========================================================================

The fractions are ``STANDING_FRACTION``, ``GUARD_FRACTION``, ``BLOCKED_FRACTION`` and
``NEARLY_THERE_FRACTION``. ``ea-nav timeouts CSV`` prints the table for a finished evaluation;
Table 4's report has it too. ``cause_profile`` puts each cause's medians (metres a tick, share
of ticks with a risky raw plan, of the expert's path covered, how much longer the expert's path
is than the straight line) beside the same cell's successes: what a timeout looks like. Rows
written before 2026-12-24 lack ``guarded_ticks``, ``straight_m`` and ``final_goal_m``:
``timeout_cause`` names what is missing.

``success_by_budget`` asks what more time would give: from a run with a longer step limit
(``ea-nav eval --max-steps``), the success rate had each episode been allowed ``factor`` x its
usual limit (``closed_loop.steps_allowed``). An episode is the same until its limit (the
simulator and the policy are seeded), so one long run gives every shorter budget; a factor past
what the run allowed an episode that timed out is marked as a lower bound.
"""

from __future__ import annotations

import statistics
from collections.abc import Iterable, Mapping

__all__ = [
    'CAUSES',
    'NEEDED_COLUMNS',
    'timeout_cause',
    'timeout_summary',
    'timeout_markdown',
    'cause_profile',
    'profile_markdown',
    'success_by_budget',
    'timeouts_report',
    'budget_markdown',
]

CAUSES = ('standing', 'guard_held', 'blocked', 'nearly_there', 'wandering', 'crawling')
STANDING_FRACTION = 0.5
GUARD_FRACTION = 0.25
BLOCKED_FRACTION = 0.25
NEARLY_THERE_FRACTION = 0.25
NEEDED_COLUMNS = (
    'method',
    'world',
    'seed',
    'body',
    'timeout',
    'steps',
    'still_ticks',
    'guarded_ticks',
    'stops',
    'path_length_m',
    'straight_m',
    'final_goal_m',
    'success',
    'risky_ticks',
)
EXAMPLES = 3  # world seeds listed per cause, to trace


def _flag(value) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ('true', '1')
    return bool(value)


def timeout_cause(row: Mapping) -> str | None:
    """The cause of a timed-out episode (module docstring), None for one that did not time
    out. ``row``: an episode row, values as written (strings from a CSV) or as computed."""
    missing = [c for c in NEEDED_COLUMNS if c not in row]
    if missing:
        raise KeyError(f'episode row lacks {missing} (an evaluation from before 2026-12-24?)')
    if not _flag(row['timeout']):
        return None
    steps = max(1, int(float(row['steps'])))
    if float(row['still_ticks']) >= STANDING_FRACTION * steps:
        return 'standing'
    if float(row['guarded_ticks']) >= GUARD_FRACTION * steps:
        return 'guard_held'
    if float(row['stops']) >= BLOCKED_FRACTION * steps:
        return 'blocked'
    straight = float(row['straight_m'])
    if float(row['final_goal_m']) <= NEARLY_THERE_FRACTION * straight:
        return 'nearly_there'
    if float(row['path_length_m']) >= straight:
        return 'wandering'
    return 'crawling'


def _cell(row: Mapping) -> tuple[str, str, str, str]:
    """(method, robot, body, world); Table 5's rows name the body by its ``size``."""
    robot = str(row.get('robot') or row['body'])
    body = str(row.get('size') or row['body'])
    return str(row['method']), robot, body, str(row['world'])


def timeout_summary(rows: Iterable[Mapping]) -> dict:
    """{(method, robot, body, world): {'n', 'timeouts', cause: count, 'examples': {cause:
    [seed, ...]}}} over the rows, in the order the cells first appear."""
    out: dict = {}
    for row in rows:
        cell = out.setdefault(
            _cell(row),
            {'n': 0, 'timeouts': 0, **{c: 0 for c in CAUSES}, 'examples': {}},
        )
        cell['n'] += 1
        cause = timeout_cause(row)
        if cause is None:
            continue
        cell['timeouts'] += 1
        cell[cause] += 1
        seeds = cell['examples'].setdefault(cause, [])
        if len(seeds) < EXAMPLES:
            seeds.append(int(float(row['seed'])))
    return out


def timeout_markdown(summary: dict) -> str:
    """A Markdown table of ``timeout_summary``: a row per cell, a column per cause (count,
    then up to three world seeds of it in brackets)."""
    header = ['Method', 'Body', 'World', 'n', 'Timeouts', *CAUSES]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for (method, robot, body, world), cell in summary.items():
        who = robot if robot == body else f'{robot} {body}'
        cols = []
        for cause in CAUSES:
            seeds = cell['examples'].get(cause, [])
            cols.append(f'{cell[cause]} ({", ".join(map(str, seeds))})' if seeds else '0')
        lines.append(
            '| '
            + ' | '.join([method, who, world, str(cell['n']), str(cell['timeouts']), *cols])
            + ' |'
        )
    return '\n'.join(lines)


PROFILE_COLUMNS = ('episodes', 'm/tick', 'risky share', 'expert path covered', 'detour')


def _profile_of(row: Mapping) -> dict:
    steps = max(1, int(float(row['steps'])))
    path = float(row['path_length_m'])
    straight = max(1e-6, float(row['straight_m']))
    expert = float(row.get('shortest_m') or 0.0) or straight
    return {
        'm/tick': path / steps,
        'risky share': float(row['risky_ticks']) / steps,
        'expert path covered': path / expert,
        'detour': expert / straight,
    }


def cause_profile(rows: Iterable[Mapping]) -> dict:
    """{(method, robot, world): {'success' or cause: {column: median}}} with the
    ``PROFILE_COLUMNS``: episodes, path length per tick, ``risky_ticks`` / steps, path length /
    the expert's (``shortest_m``; 0 or missing: the straight line), the expert's path / the
    straight line. Collisions are left out."""
    groups: dict = {}
    for row in rows:
        method, robot, _, world = _cell(row)
        if _flag(row['success']):
            key = 'success'
        else:
            key = timeout_cause(row)
            if key is None:
                continue
        groups.setdefault((method, robot, world), {}).setdefault(key, []).append(row)
    out: dict = {}
    for cell, by_key in groups.items():
        for key in ('success', *CAUSES):
            rs = by_key.get(key)
            if not rs:
                continue
            each = [_profile_of(r) for r in rs]
            med = {c: statistics.median(e[c] for e in each) for c in PROFILE_COLUMNS[1:]}
            out.setdefault(cell, {})[key] = {'episodes': len(rs), **med}
    return out


def profile_markdown(profile: dict) -> str:
    """A Markdown table of ``cause_profile``: a row per cell and cause, successes first."""
    header = ['Method', 'Body', 'World', 'Episodes', *PROFILE_COLUMNS[1:]]
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    for (method, robot, world), by_key in profile.items():
        for key, med in by_key.items():
            cols = [
                f'{key} ({med["episodes"]})',
                f'{med["m/tick"]:.4f}',
                f'{100 * med["risky share"]:.0f} %',
                f'{100 * med["expert path covered"]:.0f} %',
                f'{med["detour"]:.2f}',
            ]
            lines.append('| ' + ' | '.join([method, robot, world, *cols]) + ' |')
    return '\n'.join(lines)


def timeouts_report(rows: list[Mapping]) -> str:
    """The causes table (``timeout_markdown``) and, below it, each cause's medians beside the
    successes (``profile_markdown``): what ``ea-nav timeouts`` prints and Table 4 ends with."""
    return (
        timeout_markdown(timeout_summary(rows))
        + '\n\nMedians per cause beside the successes of the same cell (metres a tick; share of '
        "ticks with a risky raw plan; of the expert's path length covered; the expert's path "
        'over the straight line):\n\n' + profile_markdown(cause_profile(rows))
    )


def success_by_budget(rows: Iterable[Mapping], factors: Iterable[float]) -> dict:
    """{(method, robot, body, world): {factor: {'n', 'success', 'SR', 'SR_ci', 'lower_bound'}
    (+ 'route_match', 'RM', 'RM_ci' for Table 5's rows)}}: successes within ``factor`` x the
    usual step limit of each episode (module docstring); a Table 5 row (one with
    ``expected_route``) is a route match when it is such a success by its expected route. The
    robot's speed limit comes from ``embodiment.ROBOT_PROFILES`` (its ``robot`` column)."""
    from ea_nav_core.embodiment import ROBOT_PROFILES
    from ea_nav_core.evaluate.closed_loop import steps_allowed
    from ea_nav_core.metrics import wilson_interval

    factors = sorted({float(f) for f in factors})
    cells: dict = {}
    for row in rows:
        key = _cell(row)
        if key[1] not in ROBOT_PROFILES:
            raise KeyError(f'robot {key[1]!r} of an episode row is not in ROBOT_PROFILES')
        cells.setdefault(key, []).append(row)
    out: dict = {}
    for key, rs in cells.items():
        v_max = ROBOT_PROFILES[key[1]].max_linear_speed
        routed = all('expected_route' in r for r in rs)
        for f in factors:
            wins = matches = censored = 0
            for r in rs:
                steps = int(float(r['steps']))
                allowed = steps_allowed(float(r['straight_m']), v_max, factor=f)
                if _flag(r['success']) and steps <= allowed:
                    wins += 1
                    matches += routed and r['route'] == r['expected_route']
                elif _flag(r['timeout']) and steps + 1 < allowed:
                    # the run stopped it before this budget ran out (one step of slack:
                    # straight_m is written to the millimetre, so the limit is +-1 step)
                    censored += 1
            cell = {
                'n': len(rs),
                'success': wins,
                'SR': wins / len(rs),
                'SR_ci': wilson_interval(wins, len(rs)),
                'lower_bound': censored > 0,
            }
            if routed:
                cell.update(
                    route_match=matches,
                    RM=matches / len(rs),
                    RM_ci=wilson_interval(matches, len(rs)),
                )
            out.setdefault(key, {})[f] = cell
    return out


def _pooled_budget(curve: dict) -> dict:
    """The cells of ``success_by_budget`` pooled per method (counts summed; route match only
    when every cell of the method has it)."""
    from ea_nav_core.metrics import wilson_interval

    pooled: dict = {}
    for (method, *_), by in curve.items():
        for f, c in by.items():
            p = pooled.setdefault((method, 'all', 'all', 'all'), {}).setdefault(
                f, {'n': 0, 'success': 0, 'lower_bound': False, 'route_match': 0, 'routed': True}
            )
            p['n'] += c['n']
            p['success'] += c['success']
            p['lower_bound'] |= c['lower_bound']
            p['routed'] &= 'route_match' in c
            p['route_match'] += c.get('route_match', 0)
    for by in pooled.values():
        for p in by.values():
            p['SR'], p['SR_ci'] = p['success'] / p['n'], wilson_interval(p['success'], p['n'])
            if not p.pop('routed'):
                del p['route_match']
            else:
                p['RM'] = p['route_match'] / p['n']
                p['RM_ci'] = wilson_interval(p['route_match'], p['n'])
    return pooled


def budget_markdown(curve: dict) -> str:
    """A Markdown table of ``success_by_budget``: a row per cell and one per method pooled
    over its cells (when it has more than one), SR % [Wilson 95 %] per factor ('>=' where the
    run did not allow that much time), and for Table 5's rows the route match beside it."""
    factors = sorted({f for by in curve.values() for f in by})
    routed = any('RM' in c for by in curve.values() for c in by.values())
    header = ['Method', 'Body', 'World', 'n']
    for f in factors:
        header += [f'{f:g} x limit: SR', f'{f:g} x: route match'] if routed else [f'{f:g} x limit']
    lines = ['| ' + ' | '.join(header) + ' |', '|' + '---|' * len(header)]
    methods = [key[0] for key in curve]
    pooled = {k: v for k, v in _pooled_budget(curve).items() if methods.count(k[0]) > 1}

    def rate(c, name, mark):
        lo, hi = c[f'{name}_ci']
        return f'{mark}{100 * c[name]:.1f} [{100 * lo:.1f}, {100 * hi:.1f}]'

    for (method, robot, body, world), by in {**curve, **pooled}.items():
        who = robot if robot == body else f'{robot} {body}'
        cols = []
        for f in factors:
            c = by[f]
            mark = '>= ' if c['lower_bound'] else ''
            cols.append(rate(c, 'SR', mark))
            if routed:
                cols.append(rate(c, 'RM', mark) if 'RM' in c else '-')
        n = next(iter(by.values()))['n']
        lines.append('| ' + ' | '.join([method, who, world, str(n), *cols]) + ' |')
    return '\n'.join(lines)
