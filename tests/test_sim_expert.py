"""The privileged expert: succeeds on a small gap set, and the route depends on the body."""

import numpy as np
import pytest

from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment
from ea_nav_core.sim.catalogue import body_sizes
from ea_nav_core.sim.episodes import rollout_expert
from ea_nav_core.sim.expert import plan_path
from ea_nav_core.sim.worlds import Box, World, make_world, route_taken

GAP_SEEDS = (0, 1, 2, 3, 4, 5)


@pytest.mark.parametrize('seed', GAP_SEEDS)
def test_gap_small_body_takes_the_gap_wide_body_the_detour(seed):
    world = make_world('gap', seed)
    small = ROBOT_PROFILES['go2']  # 0.31 m wide, 0.70 m long: fits lengthwise
    wide = body_sizes('turtlebot4')['Body++']  # 0.68 m x 0.68 m: wider than any gap
    a = rollout_expert(world, small, None, max_steps=600)
    b = rollout_expert(world, wide, None, max_steps=600)
    assert a['success'] and not a['collided']
    assert b['success'] and not b['collided']
    assert str(a['route']) == 'narrow'
    assert str(b['route']) == 'detour'
    # the detour is the longer way
    length = lambda p: np.linalg.norm(np.diff(p[:, :2], axis=0), axis=1).sum()  # noqa: E731
    assert length(b['true_pose']) > length(a['true_pose']) + 1.0


@pytest.mark.parametrize('seed', GAP_SEEDS[:3])
def test_gap_turtlebot3_succeeds_through_the_gap(seed):
    ep = rollout_expert(make_world('gap', seed), ROBOT_PROFILES['turtlebot3_burger'], None)
    assert ep['success'] and str(ep['route']) == 'narrow'


def test_route_depends_on_height_and_p_max():
    curb, overhang = make_world('curb', 0), make_world('overhang', 0)
    go2, tb4 = ROBOT_PROFILES['go2'], ROBOT_PROFILES['turtlebot4']
    tb3 = ROBOT_PROFILES['turtlebot3_burger']
    assert str(rollout_expert(curb, go2, None)['route']) == 'over'  # P_max 0.15 > curb
    under = rollout_expert(overhang, tb3, None)  # 0.19 m tall, bar underside >= 0.26 m
    assert under['success'] and str(under['route']) == 'under'
    assert str(rollout_expert(overhang, go2, None)['route']) == 'detour'  # 0.40 m tall
    # planner alone for the slow TurtleBot 4 on the curb: the path goes round
    path = plan_path(curb, tb4.embodiment, curb.start[:2], curb.goal)
    assert path is not None
    assert route_taken(curb, path) == 'detour'


def test_actions_respect_the_limits():
    body = ROBOT_PROFILES['turtlebot4']
    ep = rollout_expert(make_world('easy', 2), body, None)
    v, w = ep['action'][:, 0], ep['action'][:, 1]
    assert ep['success']
    assert v.min() >= 0.0 and v.max() <= body.max_linear_speed + 1e-6
    assert np.abs(w).max() <= body.max_angular_speed + 1e-6
    # rate limits hold up to the last record, which is the (0, 0) stop label on arrival
    dv = np.abs(np.diff(v[:-1])) / 0.1
    dw = np.abs(np.diff(w[:-1])) / 0.1
    assert dv.max() <= body.max_linear_accel + 1e-4
    assert dw.max() <= body.max_angular_accel + 1e-4
    assert np.allclose(ep['action'][-1], 0.0)


def test_no_path_when_the_goal_is_walled_in():
    cage = (
        Box((3.0, 1.0, 0.5), (1.2, 0.1, 0.5)),
        Box((3.0, -1.0, 0.5), (1.2, 0.1, 0.5)),
        Box((2.0, 0.0, 0.5), (0.1, 1.0, 0.5)),
        Box((4.0, 0.0, 0.5), (0.1, 1.0, 0.5)),
    )
    world = World('custom', 0, cage, (0.0, 0.0, 0.0), (3.0, 0.0), (-1, 5, -2, 2))
    assert plan_path(world, Embodiment(0.3, 0.3, 0.3, 0.01), (0.0, 0.0), (3.0, 0.0)) is None
    # the same cage 0.1 m high is stepped over by a legged body (P_max 0.15 m)
    low = tuple(Box(b.centre[:2] + (0.05,), b.half_size[:2] + (0.05,)) for b in cage)
    world = World('custom', 0, low, (0.0, 0.0, 0.0), (3.0, 0.0), (-1, 5, -2, 2))
    path = plan_path(world, Embodiment(0.5, 0.3, 0.4, 0.15), (0.0, 0.0), (3.0, 0.0))
    assert path is not None
    assert np.linalg.norm(np.diff(path, axis=0), axis=1).sum() < 3.3  # straight over it
