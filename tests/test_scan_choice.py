"""``ea-nav scan-choice``: the heading the look-around would face at a Table 5 start, the route it
points at, with the policy's and the expert's scores; the rows it reads and the table."""

import math

import numpy as np
import pytest

from ea_nav_core.evaluate.scan_choice import (
    _pointed_route,
    choose_heading,
    scan_choice,
    scan_choice_markdown,
    table5_starts,
)
from ea_nav_core.sim.worlds import make_world


def _row(method, seed, size, expected, kind='gap', robot='turtlebot4'):
    return {'method': method, 'world': kind, 'seed': str(seed), 'robot': robot, 'size': size,
            'expected_route': expected}  # fmt: skip


def test_the_start_heading_is_kept_when_it_scores_the_accept_score():
    yaws = [0.0, 1.0, 2.0]
    assert choose_heading(yaws, [0.7, 0.9, 0.1], 0.7) == (0.0, False)
    assert choose_heading(yaws, [0.69, 0.9, 0.1], 0.7) == (1.0, True)
    assert choose_heading(yaws, [-1.0, -1.0, 0.2], 0.7) == (2.0, True)


def test_the_pointed_route_is_the_region_nearest_the_heading():
    world = make_world('gap', 1600000)
    sx, sy = world.start[:2]
    for name, polygon in world.routes.items():
        cx, cy = np.asarray(polygon).mean(axis=0)
        assert _pointed_route(world, math.atan2(cy - sy, cx - sx)) == name


def test_starts_are_distinct_across_methods_and_need_an_expected_route():
    rows = [
        _row('ours_scan', 1, 'Body', 'narrow'),
        _row('ours_corr', 1, 'Body', 'narrow'),
        _row('ours_scan', 1, 'Body++', 'detour'),
        _row('ours_scan', 2, 'Body', ''),
    ]
    assert table5_starts(rows) == [
        ('gap', 1, 'turtlebot4', 'Body', 'narrow'),
        ('gap', 1, 'turtlebot4', 'Body++', 'detour'),
    ]
    with pytest.raises(ValueError, match='expected_route'):
        table5_starts([_row('ours_scan', 2, 'Body', '')])


def test_the_experts_scores_face_the_large_body_to_its_detour():
    """The expert's plan from rest is fastest along its own path: scanning every start (accept
    score above any score), its choice points at the detour the large body must take."""
    rows = [_row('ours_scan', s, 'Body++', 'detour') for s in (1600000, 1600001, 1600002)]
    choices = scan_choice(
        'ea_nav_core/checkpoints/ea_nav_tiny.safetensors', rows, headings=12, accept_score=2.0,
        image_size=32, progress=False,
    )  # fmt: skip
    assert [c.seed for c in choices] == [1600000, 1600001, 1600002]
    assert all(c.scanned for c in choices)
    assert sum(c.expert_route == 'detour' for c in choices) >= 2
    assert all(c.policy_route in make_world('gap', c.seed).routes for c in choices)
    table = scan_choice_markdown(choices, 'toy')
    assert table.startswith('# toy') and '| turtlebot4 | gap | Body++ | 3 |' in table
    assert '| all |  |  | 3 |' in table


def test_score_fit_compares_the_policys_view_scores_with_the_experts(tmp_path):
    from ea_nav_core.evaluate.scan_choice import score_fit
    from ea_nav_core.train.scan_views import generate_scan_views

    views = tmp_path / 'views'
    generate_scan_views(views, 2, ('gap',), ('go2',), seed=3, headings=4, image_size=32,
                        workers=1, progress=False)  # fmt: skip
    fit = score_fit('ea_nav_core/checkpoints/ea_nav_tiny.safetensors', views, progress=False)
    assert (fit['views'], fit['worlds']) == (8, 2)
    assert 0.0 <= fit['mae'] <= 2.0 and -1.0 <= fit['correlation'] <= 1.0
    assert fit['best_within_one_step'] in (0.0, 0.5, 1.0)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(ValueError, match='ea-nav scan-views'):
        score_fit('ea_nav_core/checkpoints/ea_nav_tiny.safetensors', tmp_path / 'empty')
