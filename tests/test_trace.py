"""ea-nav trace: one closed-loop episode of the node's method, recorded tick by tick."""

from __future__ import annotations

import subprocess
import sys

import pytest

from ea_nav_core.checkpoints import default_checkpoint_path
from ea_nav_core.control import State
from ea_nav_core.evaluate.trace import TRACE_COLUMNS, trace_csv, trace_episode, trace_table

TICKS = 40  # the look-around of the Go2 takes ~60 ticks: keep the scan and a few drive ticks
SEED = 1630002  # a gap world whose start heading needs no look-around for the Go2


@pytest.fixture(scope='module')
def traced():
    return trace_episode(str(default_checkpoint_path()), 'gap', SEED, 'go2', max_steps=TICKS)


def test_a_row_per_tick_and_the_same_outcome_as_the_evaluation(traced):
    from ea_nav_core.evaluate import parallel

    assert len(traced.rows) == traced.outcome.steps == TICKS
    assert [r['tick'] for r in traced.rows] == list(range(1, TICKS + 1))
    # recording must not change what happens: the evaluation's own job gives the same episode
    job = parallel.EpisodeJob('ours_scan', 'gap', SEED, 'go2', '', max_steps=TICKS)
    plain = parallel.run_episode_job(job)
    assert plain.steps == traced.outcome.steps
    assert plain.path_length_m == pytest.approx(traced.outcome.path_length_m, abs=1e-9)
    last = traced.rows[-1]
    moved = (last['x'] - traced.rows[0]['x'], last['y'] - traced.rows[0]['y'])
    assert (moved[0] ** 2 + moved[1] ** 2) ** 0.5 <= traced.outcome.path_length_m + 1e-9


def test_each_row_says_what_was_decided_and_what_the_plan_said(traced):
    states = {str(s) for s in State}
    assert all(r['state'] in states for r in traced.rows)
    driving = [r for r in traced.rows if r['state'] == State.DRIVING]
    assert driving, 'the episode never drove: pick another seed'
    for r in driving:  # with the default command, the first action (within the Go2's 1 m/s)
        assert r['cmd_v'] == pytest.approx(min(max(r['plan_v0'], -1.0), 1.0))
        assert r['plan_v_mean'] >= min(r['plan_v0'], r['plan_v_last']) - 1e-9
    filling = [r for r in traced.rows if r['state'] == State.HISTORY_FILLING]
    assert all(r['cmd_v'] == 0.0 and r['cmd_w'] == 0.0 for r in filling)


def test_csv_and_table(traced):
    text = trace_csv(traced.rows)
    lines = text.splitlines()
    assert lines[0].split(',') == list(TRACE_COLUMNS) and len(lines) == TICKS + 1
    table = trace_table(traced, every=10)
    assert table.startswith(f'go2 in gap {SEED}: timed out after {TICKS} ticks')
    body = [line for line in table.splitlines() if line.startswith('| ') and 'tick' not in line]
    assert [int(line.split('|')[1]) for line in body] == [1, 11, 21, 31, TICKS]


def test_cli_names_a_bad_world_kind_size_or_count():
    for extra, word in (
        (['--kind', 'moon'], '--kind'),
        (['--kind', 'gap', '--size', 'XL'], '--size'),
        (['--kind', 'gap', '--every', '0'], '--every'),
    ):
        result = subprocess.run(
            [sys.executable, '-m', 'ea_nav_core.cli', 'trace', '--seed', '1', *extra],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert result.returncode != 0 and word in result.stderr, result.stderr
