"""Why episodes time out (``ea_nav_core.evaluate.timeouts``): the causes from episode rows,
the rows ``run_episode`` writes for them, and ``ea-nav timeouts``."""

import csv
import math

import pytest

from ea_nav_core.cli import main as cli_main
from ea_nav_core.control import ControlDecision, Level, State
from ea_nav_core.evaluate.closed_loop import run_episode, steps_allowed
from ea_nav_core.evaluate.timeouts import (
    CAUSES,
    NEEDED_COLUMNS,
    budget_markdown,
    cause_profile,
    profile_markdown,
    success_by_budget,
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


def test_budget_counts_successes_within_a_multiple_of_each_limit():
    # TurtleBot 4 (0.31 m/s), 3.1 m: the usual limit is (2 x 10 s + 10 s) / 0.1 s = 300 steps
    assert steps_allowed(3.1, 0.31) == 300 and steps_allowed(3.1, 0.31, factor=2.0) == 600
    rows = [
        _row(seed=1, success=True, timeout=False, steps=200, straight_m=3.1),
        _row(seed=2, success=True, timeout=False, steps=420, straight_m=3.1),  # late
        _row(seed=3, steps=600, straight_m=3.1),  # timed out at twice the limit
        _row(seed=4, collided=True, timeout=False, steps=100, straight_m=3.1),
    ]
    key = ('ours_scan', 'turtlebot4', 'turtlebot4', 'hard')
    curve = success_by_budget(rows, [1, 1.5, 2, 3])[key]
    assert [curve[f]['success'] for f in (1, 1.5, 2, 3)] == [1, 2, 2, 2]
    assert curve[1.5]['SR'] == pytest.approx(0.5) and curve[1.5]['n'] == 4
    assert [curve[f]['lower_bound'] for f in (1, 1.5, 2, 3)] == [False, False, False, True]
    assert 'RM' not in curve[1]  # Table 4's rows have no expected route
    text = budget_markdown({key: curve})
    assert '| ours_scan | turtlebot4 | hard | 4 | 25.0 [4.6, 69.9] | 50.0' in text
    assert '>= 50.0' in text  # 3 x: seed 3 was stopped at 2 x


def test_budget_gives_table5_route_match_per_body_and_pooled():
    # Table 5's rows: the robot and its size; a late success or one by the wrong route is
    # no match at 1 x; with 1.5 x the late one by its expected route becomes one
    t5 = dict(robot='turtlebot4', world='curb', straight_m=3.1, expected_route='detour')
    rows = [
        _row(seed=1, size='Body', success=True, timeout=False, steps=200, route='detour', **t5),
        _row(seed=2, size='Body', success=True, timeout=False, steps=420, route='detour', **t5),
        _row(seed=3, size='Body', success=True, timeout=False, steps=250, route='over', **t5),
        _row(seed=1, size='Body+', success=True, timeout=False, steps=280, route='detour', **t5),
        _row(seed=2, size='Body+', steps=600, route='none', **t5),
    ]
    curve = success_by_budget(rows, [1, 1.5])
    body = curve[('ours_scan', 'turtlebot4', 'Body', 'curb')]
    plus = curve[('ours_scan', 'turtlebot4', 'Body+', 'curb')]
    assert [body[f]['success'] for f in (1, 1.5)] == [2, 3]
    assert [body[f]['route_match'] for f in (1, 1.5)] == [1, 2]
    assert [plus[f]['route_match'] for f in (1, 1.5)] == [1, 1]
    assert plus[1.5]['RM'] == pytest.approx(0.5)
    text = budget_markdown(curve)
    assert '| Method | Body | World | n | 1 x limit: SR | 1 x: route match |' in text
    assert '| ours_scan | turtlebot4 Body | curb | 3 | 66.7 [20.8, 93.9] | 33.3' in text
    # pooled over the method's two cells: 5 episodes, 2 then 3 route matches
    assert '| ours_scan | all | all | 5 | 60.0 [23.1, 88.2] | 40.0 [11.8, 76.9] |' in text
    assert '80.0 [37.6, 96.4] | 60.0 [23.1, 88.2] |' in text


def test_pooled_budget_row_gives_no_route_match_when_a_cell_has_none():
    t5 = _row(seed=1, size='Body', success=True, timeout=False, steps=200, straight_m=3.1)
    t5.update(robot='turtlebot4', world='curb', expected_route='detour', route='detour')
    t4 = _row(seed=2, success=True, timeout=False, steps=200, straight_m=3.1)
    text = budget_markdown(success_by_budget([t5, t4], [1]))
    assert '| ours_scan | all | all | 2 | 100.0 [34.2, 100.0] | - |' in text
    assert '| ours_scan | turtlebot4 | hard | 1 | 100.0 [20.7, 100.0] | - |' in text


def test_cli_prints_the_budget_table(tmp_path, capsys):
    rows = [_row(seed=1, success=True, timeout=False, steps=420, straight_m=3.1)]
    path = tmp_path / 'table4_navigation_episodes.csv'
    with path.open('w', newline='') as f:
        w = csv.DictWriter(f, list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    assert cli_main(['timeouts', str(path), '--budget', '1', '1.5']) == 0
    out = capsys.readouterr().out
    assert '| Method | Body | World | n | 1 x limit | 1.5 x limit |' in out
    assert '| ours_scan | turtlebot4 | hard | 1 | 0.0 [0.0, 79.3] | 100.0 [20.7, 100.0] |' in out
    with pytest.raises(KeyError, match='ROBOT_PROFILES'):
        success_by_budget([_row(robot='hovercraft')], [1])
