"""ea-nav-demo over several seeds (domain 55): seed parsing, the totals, one short real run."""

from __future__ import annotations

import json
import re

import pytest

from ea_nav_ros.demo import BodyRun, main, parse_seeds, seed_totals
from ea_nav_ros.demo_baseline import baseline_lines, reactive_baseline


def test_parse_seeds_takes_ranges_lists_and_both():
    assert parse_seeds(['0-9']) == list(range(10))
    assert parse_seeds(['0', '1', '2']) == [0, 1, 2]
    assert parse_seeds(['3-5', '1', '4', '0,2']) == [3, 4, 5, 1, 0, 2]  # in order, no repeats
    for bad in (['5-3'], ['x'], ['-1'], ['1-']):
        with pytest.raises(ValueError):
            parse_seeds(bad)


def test_seed_totals_count_route_match_success_and_collisions():
    def run(success, collided, route, expert):
        r = BodyRun('small', [0.3, 0.3, 0.2, 0.02], success=success, collided=collided)
        r.route, r.expert_route = route, expert
        r.path_length_m, r.shortest_path_m = 5.0, 4.0
        return r

    totals = seed_totals(
        [
            run(True, False, 'narrow', 'narrow'),
            run(False, True, 'detour', 'narrow'),
            run(True, True, 'detour', 'detour'),  # arrived after a collision: no match
            run(False, False, 'detour', 'detour'),  # right route, never arrived: no match
            run(True, False, 'detour', 'detour'),
            run(False, False, None, None),  # no route region visited: no match
        ]
    )
    assert totals['episodes'] == 6
    assert (totals['route_match'], totals['success'], totals['collided']) == (2, 3, 2)
    assert totals['SR'] == pytest.approx(0.5) and totals['CR'] == pytest.approx(2 / 6)
    assert totals['SPL'] == pytest.approx(3 / 6 * 4.0 / 5.0)


def test_bad_seeds_are_a_usage_error(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--seeds', '4-2'])
    assert exit_info.value.code == 2
    assert '--seeds' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['--seed', '1', '--seeds', '2'])  # one or the other


def test_the_reactive_baseline_runs_the_demo_worlds_and_bodies_deterministically():
    scales = {'small': 1.0, 'large': 2.0}
    first = reactive_baseline('gap', [0, 1], 'turtlebot4', scales, max_seconds=3.0)
    assert [(e['seed'], e['label']) for e in first['episodes']] == [
        (0, 'small'),
        (0, 'large'),
        (1, 'small'),
        (1, 'large'),
    ]
    # 3 s is too short to reach a goal metres away: the time limit is the demo's
    assert first['totals']['both'] == {
        'episodes': 4,
        'route_match': 0,
        'success': 0,
        'collided': sum(e['collided'] for e in first['episodes']),
    }
    # gap seed 0, the README's demo: the expert's route is the passage for x1, the detour for x2
    assert (first['episodes'][0]['expert_route'], first['episodes'][1]['expert_route']) == (
        'narrow',
        'detour',
    )
    assert reactive_baseline('gap', [0, 1], 'turtlebot4', scales, max_seconds=3.0) == first
    lines = baseline_lines(
        {
            k: {'episodes': 4, 'success': 3, 'collided': 0, 'route_match': 2}
            for k in first['totals']
        },
        first,
    )
    assert 'SR node 3/4 [30, 95 %] vs reactive 0/4 [0, 49 %]' in lines[-1]


def test_baseline_needs_seeds(capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(['--baseline'])
    assert exit_info.value.code == 2
    assert '--baseline compares totals over --seeds' in capsys.readouterr().err


@pytest.mark.ros
def test_two_seeds_write_a_folder_each_and_print_counts(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', '55')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = tmp_path / 'demo'
    args = ['--out', str(out), '--seeds', '0-1', '--max-seconds', '1.0']
    args += ['--max-wall-seconds', '30', '--baseline']
    assert main(args) == 0
    printed = capsys.readouterr().out
    assert 'seeds 0-1 (2 seeds, 4 episodes)' in printed
    for name in ('small', 'large'):
        assert re.search(rf'{name} +route match \d/2, SR \d/2 \(\d+%\), CR \d/2 \(\d+%\)', printed)
    assert re.search(r'both +route match \d/4, SR \d/4', printed)
    summary = json.loads((out / 'summary.json').read_text())
    assert summary['seeds'] == [0, 1]
    assert [(e['seed'], e['label']) for e in summary['episodes']] == [
        (0, 'small'),
        (0, 'large'),
        (1, 'small'),
        (1, 'large'),
    ]
    assert summary['totals']['both']['episodes'] == 4
    assert 'depth-only reactive baseline on the same worlds and bodies' in printed
    assert re.search(r'both +SR node \d/4 \[\d+, \d+ %\] vs reactive \d/4', printed)
    assert summary['baseline']['totals']['both']['episodes'] == 4
    for seed in (0, 1):
        seed_dir = out / f'seed_{seed}'
        per_seed = json.loads((seed_dir / 'summary.json').read_text())
        assert per_seed['seed'] == seed and len(per_seed['runs']) == 2
        assert (seed_dir / 'routes.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
        assert (seed_dir / 'run_small').is_dir() and (seed_dir / 'run_large').is_dir()
        for run in per_seed['runs']:
            assert run['ticks'] >= 5  # 1 s of sim time at 10 Hz, in lockstep
    # a second run into the same folders is refused, nothing is overwritten
    assert main(args) == 1
