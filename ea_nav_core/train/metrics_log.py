"""The training metrics log: a CSV file always, a TensorBoard event file when it can be written.

TensorBoard event files need the ``tensorboard`` package (``torch.utils.tensorboard`` imports
it). It is not a dependency of ea_nav, so without it only ``metrics.csv`` is written; the CSV has
one row per logged step with a column per scalar and is what ``ea-nav eval`` reads for the loss
curves. A resumed run appends to the same CSV and drops rows past the resume step, so the file
reads as one uninterrupted run.
"""

from __future__ import annotations

import csv
from pathlib import Path

__all__ = ['MetricsLog', 'read_metrics_csv']


class MetricsLog:
    """Append-only scalar log under ``run_dir`` (``metrics.csv``, optionally ``events.*``)."""

    def __init__(
        self, run_dir: str | Path, resume_step: int | None = None, tensorboard: bool = True
    ) -> None:
        self.path = Path(run_dir) / 'metrics.csv'
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._rows: list[dict[str, float]] = []
        if resume_step is not None and self.path.exists():
            self._rows = [r for r in read_metrics_csv(self.path) if r['step'] <= resume_step]
        elif self.path.exists():
            self.path.unlink()
        self._columns: list[str] = ['step']
        for row in self._rows:
            self._add_columns(row)
        self._rewrite()
        self._tb = None
        if tensorboard:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:
                self._tb = None  # tensorboard not installed: CSV only (see module docstring)
            else:
                self._tb = SummaryWriter(str(self.path.parent), purge_step=resume_step)

    @property
    def tensorboard_enabled(self) -> bool:
        return self._tb is not None

    def _add_columns(self, row: dict) -> bool:
        new = [k for k in row if k not in self._columns]
        self._columns.extend(new)
        return bool(new)

    def _rewrite(self) -> None:
        with open(self.path, 'w', newline='') as f:
            writer = csv.DictWriter(f, fieldnames=self._columns)
            writer.writeheader()
            writer.writerows(self._rows)

    def log(self, step: int, scalars: dict[str, float]) -> None:
        row = {'step': int(step), **{k: float(v) for k, v in scalars.items()}}
        self._rows.append(row)
        if self._add_columns(row):
            self._rewrite()
        else:
            with open(self.path, 'a', newline='') as f:
                csv.DictWriter(f, fieldnames=self._columns).writerow(row)
        if self._tb is not None:
            for key, value in scalars.items():
                self._tb.add_scalar(key, float(value), int(step))

    def close(self) -> None:
        if self._tb is not None:
            self._tb.close()


def read_metrics_csv(path: str | Path) -> list[dict[str, float]]:
    """Rows of a ``metrics.csv`` as dicts of floats (``step`` as int); empty cells are skipped."""
    rows = []
    with open(path, newline='') as f:
        for raw in csv.DictReader(f):
            row = {k: float(v) for k, v in raw.items() if v not in ('', None)}
            row['step'] = int(row['step'])
            rows.append(row)
    return rows
