"""Paired comparison of two evaluations: is checkpoint A better than checkpoint B?

``ea-nav compare A B`` reads the per-episode CSVs that ``ea-nav eval`` writes
(``table4_navigation_episodes.csv``, ``table5_embodiment_episodes.csv``) from two output
directories, pairs the episodes by (method, world kind, world seed, body) and reports, per cell
and pooled, each rate of A and of B, their difference in percentage points with Newcombe's 95 %
interval, and the discordant worlds (``a_only``: A has the flag and B not; ``b_only``: the
other way round).
Both evaluations must have run the same held-out worlds (``ea-nav eval`` draws them from the
same seeds): episodes found in only one are counted and left out, never paired across worlds.

The interval is Newcombe's for paired data (``metrics.paired_rate_difference_interval``); the
JSON summary also keeps his wider interval for independent samples (``lo`` / ``hi``), which
these reports gave until 2026-12-24. A table where A or B holds no episode of its method (Table
5 has no reactive rows) is left out with a line that says so; an error only when no table can
be paired.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from ea_nav_core.evaluate.report import fmt_diff, fmt_pct, markdown_table
from ea_nav_core.metrics import paired_difference

# the tables ``ea-nav eval`` writes, with the flags compared in each
TABLES = {
    'table4_navigation': ('success', 'collided', 'timeout'),
    'table5_embodiment': ('route_match', 'success', 'collided'),
}
# what a higher rate of the flag means for A
HIGHER_IS_BETTER = {'success': True, 'route_match': True, 'collided': False, 'timeout': False}


class MethodMissingError(ValueError):
    """An episode file holds no episode of the method asked for."""


@dataclass(frozen=True)
class Episode:
    cell: tuple[str, ...]  # (robot, world kind) in Table 4, (robot, world kind, size) in Table 5
    key: tuple[str, ...]  # what pairs it with the other evaluation's episode
    flags: dict[str, bool]


def _truth(value: str, path: Path, column: str) -> bool:
    if value in ('True', 'true', '1'):
        return True
    if value in ('False', 'false', '0', ''):
        return False
    raise ValueError(f'{path}: column {column!r} holds {value!r}, not True / False')


def load_episodes(path: str | Path, method: str, flags: tuple[str, ...]) -> list[Episode]:
    """The episodes of ``method`` in one ``*_episodes.csv`` file."""
    path = Path(path)
    with open(path, newline='') as f:
        rows = list(csv.DictReader(f))
    if not rows:
        raise ValueError(f'{path}: no episodes')
    need = {'method', 'world', 'seed', 'body', 'robot', *flags}
    missing = need - set(rows[0])
    if missing:
        raise ValueError(f'{path}: missing columns {sorted(missing)}')
    methods = sorted({r['method'] for r in rows})
    if method not in methods:
        raise MethodMissingError(f'{path}: no episodes of method {method!r}; it holds {methods}')
    out = []
    for r in rows:
        if r['method'] != method:
            continue
        cell = (r['robot'], r['world']) + ((r['size'],) if r.get('size') else ())
        out.append(
            Episode(
                cell=cell,
                key=(r['world'], r['seed'], r['body']),
                flags={c: _truth(r[c], path, c) for c in flags},
            )
        )
    return out


def pair(a: list[Episode], b: list[Episode]) -> tuple[list[tuple[Episode, Episode]], int, int]:
    """Episodes of ``a`` and ``b`` on the same world and body, and how many had no partner."""
    by_key = {e.key: e for e in b}
    if len(by_key) != len(b):
        raise ValueError('compare: the second evaluation holds the same episode twice')
    pairs = [(e, by_key[e.key]) for e in a if e.key in by_key]
    return pairs, len(a) - len(pairs), len(b) - len(pairs)


def paired_row(pairs: list[tuple[Episode, Episode]], flag: str) -> dict:
    """``metrics.paired_difference`` of ``flag`` over ``pairs`` (A first)."""
    return paired_difference([x.flags[flag] for x, _ in pairs], [y.flags[flag] for _, y in pairs])


def _won_lost(row: dict, flag: str) -> tuple[int, int]:
    """(worlds where A did better, worlds where B did) for ``flag``."""
    if HIGHER_IS_BETTER[flag]:
        return row['a_only'], row['b_only']
    return row['b_only'], row['a_only']


def compare_table(
    dir_a: Path, dir_b: Path, table: str, method_a: str, method_b: str
) -> tuple[str, dict]:
    """Markdown section and summary (pooled rows per flag) of one table."""
    flags = TABLES[table]
    name = f'{table}_episodes.csv'
    a = load_episodes(dir_a / name, method_a, flags)
    b = load_episodes(dir_b / name, method_b, flags)
    pairs, only_a, only_b = pair(a, b)
    if not pairs:
        raise ValueError(f'{name}: no episode of A shares its world and body with one of B')
    cells = sorted({x.cell for x, _ in pairs})
    headers = ['Cell', 'n']
    for flag in flags:
        headers += [f'{flag} A', f'{flag} B', 'A - B, pp [paired 95 %]', 'A better / B better']
    rows, pooled = [], {}
    for cell in [*cells, None]:
        sel = [p for p in pairs if cell is None or p[0].cell == cell]
        row = ['**all**' if cell is None else ' '.join(cell), len(sel)]
        for flag in flags:
            r = paired_row(sel, flag)
            better_a, better_b = _won_lost(r, flag)
            row += [fmt_pct(r['a']), fmt_pct(r['b'])]
            row.append(fmt_diff(r['d'], r['lo_paired'], r['hi_paired']))
            row.append(f'{better_a} / {better_b}')
            if cell is None:
                pooled[flag] = r
        rows.append(row)
    text = f'## {table}\n\n'
    if only_a or only_b:
        text += (
            f'{only_a} episodes of A and {only_b} of B had no partner on the same world and '
            'body and are left out.\n\n'
        )
    return text + markdown_table(headers, rows), pooled


def compare(
    dir_a: str | Path,
    dir_b: str | Path,
    method_a: str = 'ours_corr',
    method_b: str | None = None,
    tables: tuple[str, ...] = tuple(TABLES),
) -> tuple[str, dict]:
    """Markdown report and pooled summary of every table both directories hold."""
    dir_a, dir_b = Path(dir_a), Path(dir_b)
    method_b = method_b or method_a
    for d in (dir_a, dir_b):
        if not d.is_dir():
            raise FileNotFoundError(f'compare: {d} is not a directory (an ea-nav eval --out)')
    sections, summary, left_out = [], {}, []
    for table in tables:
        name = f'{table}_episodes.csv'
        if not ((dir_a / name).exists() and (dir_b / name).exists()):
            continue
        try:
            text, pooled = compare_table(dir_a, dir_b, table, method_a, method_b)
        except MethodMissingError as exc:
            left_out.append(exc)
            continue
        sections.append(text)
        summary[table] = pooled
    if not sections and left_out:
        raise left_out[0]
    if not sections:
        raise FileNotFoundError(
            f'compare: {dir_a} and {dir_b} share no *_episodes.csv of {sorted(TABLES)}'
        )
    sections += [f'Left out: {exc}.\n' for exc in left_out]
    head = (
        f'# {dir_a} ({method_a}) against {dir_b} ({method_b})\n\n'
        'Paired by world kind, world seed and body. Rates in %; A - B in percentage points '
        "with Newcombe's 95 % interval for paired data (his hybrid score method; until "
        '2026-12-24 these reports gave his wider interval for independent samples, which the '
        'JSON summary keeps as lo / hi); the last column of each flag counts the worlds where '
        'only one of the two did better.\n\n'
    )
    return head + '\n'.join(sections), summary
