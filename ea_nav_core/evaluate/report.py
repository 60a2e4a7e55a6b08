"""Markdown tables and matplotlib figures for ``reports/`` (headless, Agg backend)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

__all__ = [
    'markdown_table',
    'fmt_pct',
    'fmt',
    'fmt_rate',
    'fmt_ci',
    'fmt_diff',
    'write_markdown',
    'pyplot',
    'save_figure',
]


def pyplot():
    import matplotlib

    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    return plt


def save_figure(fig, path: str | Path, dpi: int = 110) -> None:
    """Lay ``fig`` out tightly, write it to ``path`` (PNG at ``dpi``) and close it."""
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    pyplot().close(fig)


def fmt_pct(x: float | None, digits: int = 1) -> str:
    """A fraction in [0, 1] as a percentage; '--' when undefined."""
    if x is None or x != x:
        return '--'
    return f'{100.0 * x:.{digits}f}'


def fmt_ci(ci, digits: int = 1) -> str:
    """A (lo, hi) interval of fractions as '[lo, hi]' in percent."""
    lo, hi = ci
    return f'[{fmt_pct(lo, digits)}, {fmt_pct(hi, digits)}]'


def fmt_rate(k: int, n: int, digits: int = 1) -> str:
    """k / n as 'rate [lo, hi]' in percent with the Wilson 95 % interval; '--' when n is 0."""
    from ea_nav_core.metrics import wilson_interval

    if not n:
        return '--'
    return f'{fmt_pct(k / n, digits)} {fmt_ci(wilson_interval(k, n), digits)}'


def fmt_diff(d: float, lo: float, hi: float, digits: int = 1) -> str:
    """A difference of rates (fractions) as '+d [lo, hi]' in percentage points."""
    if d != d:
        return '--'
    return f'{100 * d:+.{digits}f} [{100 * lo:+.{digits}f}, {100 * hi:+.{digits}f}]'


def fmt(x: float | None, digits: int = 3) -> str:
    if x is None or x != x:
        return '--'
    return f'{x:.{digits}f}'


def markdown_table(headers: Sequence[str], rows: Sequence[Sequence[object]]) -> str:
    head = '| ' + ' | '.join(str(h) for h in headers) + ' |'
    rule = '|' + '|'.join('---' for _ in headers) + '|'
    body = ['| ' + ' | '.join(str(c) for c in row) + ' |' for row in rows]
    return '\n'.join([head, rule, *body]) + '\n'


def write_markdown(path: str | Path, title: str, sections: Sequence[str]) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f'# {title}\n\n' + '\n'.join(s.rstrip() + '\n' for s in sections))
    return path
