"""Why episodes time out (``ea_nav_core.evaluate.timeouts``): the causes from episode rows,
the rows ``run_episode`` writes for them, and ``ea-nav timeouts``."""

import csv
import math

import pytest

from ea_nav_core.cli import main as cli_main
from ea_nav_core.control import ControlDecision, Level, State
from ea_nav_core.evaluate.closed_loop import run_episode
from ea_nav_core.evaluate.timeouts import (
    CAUSES,
    NEEDED_COLUMNS,
    cause_profile,
    profile_markdown,
    timeout_cause,
    timeout_markdown,
    timeout_summary,
)
from ea_nav_core.sim.catalogue import body_sizes
from ea_nav_core.sim.worlds import make_world


def _row(**over):
    row = {
        'method': 'ours_scan',
        'world': 'hard',
        'seed': 7,
        'body': 'turtlebot4',
        'success': False,
        'timeout': True,
        'steps': 400,
        'risky_ticks': 200,
        'still_ticks': 6,
        'guarded_ticks': 0,
        'stops': 0,
        'path_length_m': 2.0,
        'straight_m': 6.0,
        'final_goal_m': 5.0,
    }
    row.update(over)
    return row


@pytest.mark.parametrize(
    ('over', 'cause'),
    [
        ({}, 'crawling'),
        ({'path_length_m': 6.5}, 'wandering'),
        ({'final_goal_m': 1.4}, 'nearly_there'),
        ({'final_goal_m': 1.4, 'path_length_m': 9.0}, 'nearly_there'),
        ({'stops': 100, 'final_goal_m': 1.0}, 'blocked'),
        ({'guarded_ticks': 100, 'stops': 100}, 'guard_held'),
        ({'still_ticks': 200, 'guarded_ticks': 200}, 'standing'),
        ({'still_ticks': 199}, 'crawling'),
        ({'timeout': False}, None),
    ],
)
def test_each_timeout_gets_the_first_cause_that_applies(over, cause):
    assert timeout_cause(_row(**over)) == cause
    # the same from a CSV's strings
    text = {k: str(v) for k, v in _row(**over).items()}
    assert timeout_cause(text) == cause


def test_a_row_without_the_columns_is_named():
    row = _row()
    del row['final_goal_m']
    with pytest.raises(KeyError, match='final_goal_m'):
        timeout_cause(row)


class _Guarded:
    """Drives straight at 0.1 m/s, the first ``held`` ticks reported as the guard's."""

    def __init__(self, held: int):
        self.held, self.ticks, self.last_decision = held, 0, None

    def reset(self):
        self.ticks, self.last_decision = 0, None

    def act(self, obs):
        self.ticks += 1
        state = State.GUARDED if self.ticks <= self.held else State.DRIVING
        self.last_decision = ControlDecision((0.1, 0.0), state, Level.OK, 'test')
        return self.last_decision.cmd


@pytest.mark.parametrize(('held', 'cause'), [(10, 'guard_held'), (2, 'crawling')])
def test_run_episode_writes_what_the_causes_need(held, cause):
    profile = body_sizes('turtlebot4')['Body']
    world = make_world('gap', 2)
    out = run_episode(world, profile, _Guarded(held), 'g', 'Body', max_steps=20)
    row = out.as_row()
    assert out.timeout and row['guarded_ticks'] == held and row['scan_ticks'] == 0
    gx, gy = world.goal
    x, y = out.trajectory[-1]
    assert row['final_goal_m'] == pytest.approx(math.hypot(gx - x, gy - y), abs=1e-3)
    assert row['final_goal_m'] < row['straight_m']  # it drove towards the goal
    assert set(NEEDED_COLUMNS) <= set(row)
    assert timeout_cause(row) == cause


def test_summary_and_cli_count_causes_per_cell(tmp_path, capsys):
    rows = [
        _row(seed=1),
        _row(seed=2, path_length_m=7.0),
        _row(seed=3, path_length_m=7.0),
        _row(seed=4, timeout=False),
        _row(seed=5, method='reactive', still_ticks=390),
    ]
    summary = timeout_summary(rows)
    cell = summary[('ours_scan', 'turtlebot4', 'turtlebot4', 'hard')]
    assert (cell['n'], cell['timeouts'], cell['wandering'], cell['crawling']) == (4, 3, 2, 1)
    assert cell['examples']['wandering'] == [2, 3]
    assert sum(cell[c] for c in CAUSES) == cell['timeouts']
    text = timeout_markdown(summary)
    assert '| ours_scan | turtlebot4 | hard | 4 | 3 | 0 | 0 | 0 | 0 | 2 (2, 3) | 1 (1) |' in text
    path = tmp_path / 'table4_navigation_episodes.csv'
    with path.open('w', newline='') as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    out = tmp_path / 'why.md'
    assert cli_main(['timeouts', str(path), '--method', 'reactive', '--out', str(out)]) == 0
    written = out.read_text()
    assert '| reactive | turtlebot4 | hard | 1 | 1 | 1 (5) |' in written
    assert 'ours_scan' not in written
    bad = tmp_path / 'old.csv'
    bad.write_text('method,world,seed\nours_scan,hard,1\n')
    with pytest.raises(SystemExit, match='guarded_ticks'):
        cli_main(['timeouts', str(bad)])


def test_profile_sets_each_cause_beside_the_cells_successes():
    rows = [
        _row(seed=1, steps=400, path_length_m=2.0, risky_ticks=300, shortest_m=8.0),
        _row(seed=2, steps=400, path_length_m=4.0, risky_ticks=100, shortest_m=8.0),
        _row(seed=3, success=True, timeout=False, steps=200, path_length_m=6.0, risky_ticks=20),
        _row(seed=4, collided=True, timeout=False, steps=50, path_length_m=1.0),
    ]
    prof = cause_profile(rows)[('ours_scan', 'turtlebot4', 'hard')]
    assert list(prof) == ['success', 'crawling']  # successes first; the collision left out
    crawl, ok = prof['crawling'], prof['success']
    assert crawl['episodes'] == 2 and ok['episodes'] == 1
    assert crawl['m/tick'] == pytest.approx(0.0075)  # median of 0.005 and 0.01
    assert crawl['risky share'] == pytest.approx(0.5)
    assert crawl['expert path covered'] == pytest.approx(3.0 / 8.0)
    assert crawl['detour'] == pytest.approx(8.0 / 6.0)
    assert ok['expert path covered'] == pytest.approx(1.0)  # no shortest_m: the straight line
    text = profile_markdown(cause_profile(rows))
    assert '| ours_scan | turtlebot4 | hard | crawling (2) | 0.0075 | 50 % | 38 % | 1.33 |' in text
