"""Fault-injection suite (issue 13): shared checkpoint, and the measured timings at the end."""

from __future__ import annotations

import pytest
from harness import TIMINGS
from test_node_support import make_untrained_checkpoint


@pytest.fixture(scope='session')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('fault_checkpoint'))


def pytest_terminal_summary(terminalreporter) -> None:
    if not TIMINGS:
        return
    write = terminalreporter.write_line
    write('')
    write('fault injection: seconds measured on cmd_vel (fault -> first zero, longest gap, ')
    write('fault end -> moving again)')
    write(f'{"case":52s} {"stop_s":>7s} {"max_gap_s":>9s} {"recovery_s":>10s}')
    for row in TIMINGS:
        cells = [row.get(k) for k in ('stop_s', 'max_gap_s', 'recovery_s')]
        text = ['-' if v is None else f'{v:.3f}' for v in cells]
        write(f'{row["case"]:52s} {text[0]:>7s} {text[1]:>9s} {text[2]:>10s}')
