"""Procedural worlds: determinism, start/goal layout, height classes and route labels."""

import math

import numpy as np
import pytest

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.sim.footprint import distance_to_boxes
from ea_nav_core.sim.worlds import (
    WORLD_KINDS,
    Box,
    height_class,
    make_world,
    point_in_polygon,
    relevant_obstacles,
    route_taken,
)


@pytest.mark.parametrize('kind', WORLD_KINDS)
def test_world_is_deterministic_per_seed(kind):
    a, b, c = make_world(kind, 3), make_world(kind, 3), make_world(kind, 4)
    np.testing.assert_array_equal(a.obstacle_array(), b.obstacle_array())
    assert a.start == b.start and a.goal == b.goal
    assert a.obstacle_array().shape[1] == 8
    assert a.start != c.start or not np.array_equal(a.obstacle_array(), c.obstacle_array())


@pytest.mark.parametrize('kind', WORLD_KINDS)
def test_goal_is_3_to_8_m_away_and_start_goal_are_free(kind):
    tall = Embodiment(0.3, 0.3, 2.0, 0.0)  # every box counts for this body
    for seed in range(5):
        w = make_world(kind, seed)
        d = math.dist(w.start[:2], w.goal)
        assert 3.0 <= d <= 8.0, (kind, seed, d)
        clearance = distance_to_boxes(relevant_obstacles(w, tall), np.array([w.start[:2], w.goal]))
        assert clearance.min() > 0.5, (kind, seed, clearance)
        xmin, xmax, ymin, ymax = w.bounds
        for x, y in (w.start[:2], w.goal):
            assert xmin < x < xmax and ymin < y < ymax


@pytest.mark.parametrize(
    'kind,route', [('gap', 'narrow'), ('overhang', 'under'), ('curb', 'over')]
)
def test_crossing_worlds_label_both_routes(kind, route):
    w = make_world(kind, 0)
    assert set(w.routes) == {route, 'detour'}
    # the straight line from start to goal crosses the wall at the middle route, not the detour
    line = np.linspace(w.start[:2], w.goal, 200)
    assert route_taken(w, line) == route


def test_height_class_by_hand():
    body = Embodiment(0.5, 0.4, 0.40, 0.15)
    curb = Box((0, 0, 0.05), (1, 1, 0.05))  # top 0.10 <= P_max
    kerb_at_limit = Box((0, 0, 0.075), (1, 1, 0.075))  # top exactly 0.15
    step = Box((0, 0, 0.1), (1, 1, 0.1))  # top 0.20 > P_max
    bar = Box((0, 0, 0.45), (1, 1, 0.05))  # bottom 0.40 >= H
    low_bar = Box((0, 0, 0.44), (1, 1, 0.05))  # bottom 0.39 < H
    assert height_class(curb, body) == 'traversable'
    assert height_class(kerb_at_limit, body) == 'traversable'
    assert height_class(step, body) == 'obstacle'
    assert height_class(bar, body) == 'overhead'
    assert height_class(low_bar, body) == 'obstacle'


def test_box_corners_and_row():
    b = Box((1.0, 2.0, 0.5), (0.5, 0.25, 0.5), math.pi / 2, pattern=2)
    corners = b.corners_xy()
    # yaw 90 deg: local x along world y
    np.testing.assert_allclose(sorted(corners[:, 0]), [0.75, 0.75, 1.25, 1.25], atol=1e-12)
    np.testing.assert_allclose(sorted(corners[:, 1]), [1.5, 1.5, 2.5, 2.5], atol=1e-12)
    np.testing.assert_allclose(b.as_row(), [1, 2, 0.5, 0.5, 0.25, 0.5, math.pi / 2, 2], rtol=1e-6)


def test_point_in_polygon_and_route_taken():
    square = np.array([[0, 0], [2, 0], [2, 2], [0, 2]], float)
    inside = point_in_polygon(np.array([[1, 1], [3, 1], [-0.1, 1], [1.9, 0.1]]), square)
    assert inside.tolist() == [True, False, False, True]
    from ea_nav_core.sim.worlds import World

    w = World(
        'custom', 0, (), (0, 0, 0), (5, 0), (-1, 6, -3, 3), {'a': square, 'b': square + [0, -2.5]}
    )
    assert route_taken(w, np.array([[0.5, -1.0], [0.5, -1.2], [1.0, 1.0]])) == 'b'
    assert route_taken(w, np.array([[5.0, 0.0]])) is None


def test_unknown_kind_is_rejected():
    with pytest.raises(ValueError, match='world kind'):
        make_world('forest', 0)
