"""Route match split by the expected route being in view at the start (evaluate.route_view)."""

import csv
import math

import numpy as np
import pytest

from ea_nav_core.cli import main as cli_main
from ea_nav_core.evaluate.route_view import (
    route_bearing,
    route_in_view,
    route_view_markdown,
    route_view_summary,
)
from ea_nav_core.sim.worlds import World, make_world


def square(cx, cy, half=0.5):
    return np.array([[cx - half, cy - half], [cx + half, cy - half], [cx + half, cy + half],
                     [cx - half, cy + half]])  # fmt: skip


def world(yaw_deg: float, seed: int = 0) -> World:
    """Start at the origin heading ``yaw_deg``; 'detour' 4 m to the left (+y), 'narrow' 3 m
    ahead along +x, 'far' 12 m along +x."""
    return World(
        kind='custom',
        seed=seed,
        obstacles=(),
        start=(0.0, 0.0, math.radians(yaw_deg)),
        goal=(6.0, 0.0),
        bounds=(-15.0, 15.0, -15.0, 15.0),
        routes={'detour': square(0.0, 4.0), 'narrow': square(3.0, 0.0), 'far': square(12.0, 0.0)},
    )


def test_bearing_is_from_the_start_heading_ccw_positive():
    assert route_bearing(world(0.0), 'detour') == pytest.approx((90.0, 4.0))
    assert route_bearing(world(90.0), 'detour') == pytest.approx((0.0, 4.0))
    assert route_bearing(world(180.0), 'detour')[0] == pytest.approx(-90.0)
    assert route_bearing(world(-170.0), 'narrow')[0] == pytest.approx(170.0)  # wrapped
    with pytest.raises(KeyError, match='over'):
        route_bearing(world(0.0), 'over')


def test_in_view_needs_the_field_of_view_and_the_range():
    assert route_in_view(world(0.0), 'narrow')
    assert not route_in_view(world(0.0), 'detour')  # 90 deg off an 87 deg camera
    assert route_in_view(world(50.0), 'detour')  # 40 deg off
    assert not route_in_view(world(40.0), 'detour')  # 50 deg off
    assert route_in_view(world(0.0), 'detour', hfov_deg=181.0)
    assert not route_in_view(world(0.0), 'far')  # 12 m: beyond the 10 m depth range
    assert route_in_view(world(0.0), 'far', max_range_m=13.0)


def test_summary_counts_matches_per_method_group_and_view():
    worlds = {0: world(0.0, 0), 1: world(90.0, 1), 2: world(0.0, 2)}
    rows = [
        # seed 0: detour out of view; seed 1: detour in view; seed 2: direct, in view
        {'method': 'a', 'world': 'custom', 'seed': '0', 'expected_route': 'detour',
         'route_match': 'False'},
        {'method': 'a', 'world': 'custom', 'seed': '1', 'expected_route': 'detour',
         'route_match': 'True'},
        {'method': 'a', 'world': 'custom', 'seed': '1', 'expected_route': 'detour',
         'route_match': 'False'},
        {'method': 'a', 'world': 'custom', 'seed': '2', 'expected_route': 'narrow',
         'route_match': True},
        {'method': 'b', 'world': 'custom', 'seed': '0', 'expected_route': 'detour',
         'route_match': True},
        {'method': 'b', 'world': 'custom', 'seed': '2', 'expected_route': '',
         'route_match': False},  # no expected route: left out
    ]  # fmt: skip
    built = []

    def world_of(kind, seed):
        built.append((kind, seed))
        return worlds[seed]

    s = route_view_summary(rows, world_of=world_of)
    assert sorted(built) == [('custom', 0), ('custom', 1), ('custom', 2)]  # each world once
    cell = s['a']['detour']['in_view']
    assert (cell['n'], cell['matches'], cell['rate']) == (2, 1, 0.5)
    assert s['a']['detour']['out_of_view']['matches'] == 0
    assert s['a']['direct']['in_view']['rate'] == 1.0
    assert set(s['b']) == {'detour'} and s['b']['detour']['out_of_view']['n'] == 1
    lo, hi = s['a']['detour']['in_view']['ci']
    assert 0.0 < lo < 0.5 < hi < 1.0
    text = route_view_markdown(s)
    assert '| a | detour | yes | 2 | 50.0 [' in text and '| b | detour | no | 1 | 100.0 [' in text
    with pytest.raises(ValueError, match='route_match'):
        route_view_summary([{**rows[0], 'route_match': 'maybe'}], world_of=world_of)


def test_cli_reads_an_episode_csv_and_names_missing_columns(tmp_path, capsys):
    path = tmp_path / 'table5_embodiment_episodes.csv'
    gap = make_world('gap', 600000)
    expected = 'detour' if 'detour' in gap.routes else sorted(gap.routes)[0]
    with path.open('w', newline='') as f:
        w = csv.DictWriter(f, ['method', 'world', 'seed', 'expected_route', 'route_match'])
        w.writeheader()
        w.writerow({'method': 'ours_corr', 'world': 'gap', 'seed': 600000,
                    'expected_route': expected, 'route_match': True})  # fmt: skip
    out = tmp_path / 'view.md'
    assert cli_main(['route-view', str(path), '--out', str(out)]) == 0
    view = 'yes' if route_in_view(gap, expected) else 'no'
    group = 'detour' if expected == 'detour' else 'direct'
    assert f'| ours_corr | {group} | {view} | 1 | 100.0 [' in out.read_text()
    bad = tmp_path / 'bad.csv'
    bad.write_text('method,world\nours_corr,gap\n')
    with pytest.raises(SystemExit, match='seed'):
        cli_main(['route-view', str(bad)])
