"""Embodiment geometry: hand-worked clearances, obstacles by height, continuous-path collisions."""

import math

import numpy as np
import pytest

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.geometry import (
    densify_path,
    obstacle_mask,
    obstacle_points,
    trajectory_clearance,
    trajectory_collides,
    waypoint_clearance,
)


def _wall_x(x_m, y_from=-3.0, y_to=3.0, step=0.01):
    ys = np.arange(y_from, y_to + step / 2, step)
    return np.stack([np.full_like(ys, x_m), ys], axis=1)


def test_wall_ahead_clearance_is_distance_minus_half_length():
    # Wall at x = 2 m, body 0.6 m long heading +x at the origin: 2 - 0.3 = 1.7 m.
    body = Embodiment(0.6, 0.4, 0.5, 0.05)
    d = trajectory_clearance(_wall_x(2.0), [[0.0, 0.0, 0.0]], body)
    np.testing.assert_allclose(d, [1.7], atol=1e-9)


def test_wall_beside_after_quarter_turn_uses_half_width():
    # Rotated 90 degrees the 0.4 m width faces the wall: 2 - 0.2 = 1.8 m.
    body = Embodiment(0.6, 0.4, 0.5, 0.05)
    d = trajectory_clearance(_wall_x(2.0), [[0.0, 0.0, math.pi / 2]], body)
    np.testing.assert_allclose(d, [1.8], atol=1e-9)


def test_clearance_inside_corner_and_several_poses():
    body = Embodiment(0.6, 0.4, 0.5, 0.05)  # half sizes 0.3 x 0.2
    # Inside: nearest edge 0.05 m away (x: 0.3 - 0.25), negative.
    assert trajectory_clearance([[0.25, 0.05]], [[0, 0, 0]], body)[0] == pytest.approx(-0.05)
    # Diagonal to the corner (0.3, 0.2): hypot(0.3, 0.3).
    assert trajectory_clearance([[0.6, 0.5]], [[0, 0, 0]], body)[0] == pytest.approx(
        math.hypot(0.3, 0.3)
    )
    # On the outline: exactly 0.
    assert trajectory_clearance([[0.3, 0.1]], [[0, 0, 0]], body)[0] == pytest.approx(0.0)
    # Pose (1, 1, 90 deg) and a point 1 m further along +y: 1 - 0.3.
    d = trajectory_clearance([[1.0, 2.0]], [[0, 0, 0], [1.0, 1.0, math.pi / 2]], body)
    np.testing.assert_allclose(d, [math.hypot(0.7, 1.8), 0.7], atol=1e-9)


def test_no_obstacles_is_infinite_clearance_and_no_collision():
    body = Embodiment(0.6, 0.4, 0.5, 0.05)
    assert np.isinf(trajectory_clearance(np.zeros((0, 2)), [[0, 0, 0]], body)).all()
    assert not trajectory_collides(np.zeros((0, 2)), [[1.0, 0.0]], body)


def test_post_between_clear_waypoints_collides_on_the_path():
    body = Embodiment(0.3, 0.3, 0.4, 0.05)
    post = np.array([[2.0, 0.0]])
    waypoints = np.array([[1.0, 0.0], [3.0, 0.0]])
    at_waypoints = trajectory_clearance(post, np.c_[waypoints, np.zeros(2)], body)
    np.testing.assert_allclose(at_waypoints, [0.85, 0.85], atol=1e-9)  # 1 - 0.15 each
    assert trajectory_collides(post, waypoints, body)
    # The same post 0.2 m off the line is clear: 0.2 - 0.15 = 0.05 m at the closest.
    assert not trajectory_collides(post + [0.0, 0.2], waypoints, body)
    labels = waypoint_clearance(post + [0.0, 0.2], waypoints, body)
    assert labels.min() == pytest.approx(0.05, abs=1e-9)


def test_cutting_a_corner_collides():
    # A box x in [1, 2], y in [0.3, 2] and a 0.2 m square body. Both plans pass w1 = (0.7, 1.6)
    # and end at (1.4, 2.3), each 0.2 m clear of the box. Going straight between them follows
    # y = x + 0.9, which passes 0.1 / sqrt(2) = 0.07 m from the corner (1, 2): less than the
    # half-width 0.1, so it cuts the corner. Going around via (0.7, 2.3) stays clear; its
    # closest approach is arriving at w1 heading atan2(1.6, 0.7), where the square reaches
    # 0.1 * (cos + sin) of that heading towards the box face x = 1.
    box = np.stack(
        np.meshgrid(np.arange(1.0, 2.001, 0.02), np.arange(0.3, 2.001, 0.02)), -1
    ).reshape(-1, 2)
    body = Embodiment(0.2, 0.2, 0.3, 0.02)
    cut = np.array([[0.7, 1.6], [1.4, 2.3]])
    around = np.array([[0.7, 1.6], [0.7, 2.3], [1.4, 2.3]])
    ends = trajectory_clearance(box, np.c_[cut, [math.pi / 2, math.pi / 4]], body)
    # At w2 the square faces 45 degrees: its corner is 0.1 * sqrt(2) below its centre.
    np.testing.assert_allclose(ends, [0.2, 0.3 - 0.1 * math.sqrt(2)], atol=1e-9)
    assert trajectory_collides(box, cut, body)
    assert not trajectory_collides(box, around, body)
    h = math.atan2(1.6, 0.7)
    closest = 0.3 - 0.1 * (math.cos(h) + math.sin(h))
    # (the box face is sampled every 2 cm, so the nearest point is within 1 mm of that)
    assert waypoint_clearance(box, around, body).min() == pytest.approx(closest, abs=1e-3)


def test_heading_follows_the_path_tangent():
    # A plan straight to the left: at w1 = (0, 1) the body faces +y, so a point at (0, 2) is
    # 1 - 0.3 = 0.7 m from its front; the piece w0 -> w1 (turning in place first) ends there.
    body = Embodiment(0.6, 0.4, 0.5, 0.05)
    labels = waypoint_clearance([[0.0, 2.0]], [[0.0, 1.0]], body)
    np.testing.assert_allclose(labels, [0.7], atol=1e-9)


def test_densify_samples_and_tags():
    dense, tags = densify_path(
        [[1.0, 0.0], [1.0, 1.0]], max_step_m=0.25, max_yaw_step_rad=math.radians(45)
    )
    # Start, w0 -> w1 in 4 steps (no turn: heading 0 already), turn 90 deg in 2, 4 steps up.
    assert dense.shape == (1 + 1 + 4 + 2 + 4, 3)
    np.testing.assert_allclose(dense[5], [1.0, 0.0, 0.0], atol=1e-12)
    np.testing.assert_allclose(dense[6], [1.0, 0.0, math.pi / 4], atol=1e-12)
    np.testing.assert_allclose(dense[-1], [1.0, 1.0, math.pi / 2], atol=1e-12)
    np.testing.assert_array_equal(tags, [0, 0, 0, 0, 0, 0, 1, 1, 1, 1, 1, 1])
    steps = np.hypot(*np.diff(dense[:, :2], axis=0).T)
    assert steps.max() <= 0.25 + 1e-12


def test_densify_batch_pads_and_matches_single_paths():
    short = np.array([[0.5, 0.0], [1.0, 0.0]])
    long = np.array([[1.5, 0.5], [3.0, 1.0]])
    batch, tags = densify_path(np.stack([short, long]), max_step_m=0.1)
    alone, alone_tags = densify_path(short, max_step_m=0.1)
    n = len(alone)
    np.testing.assert_array_equal(batch[0, :n], alone)
    np.testing.assert_array_equal(tags[0, :n], alone_tags)
    assert np.all(batch[0, n:] == alone[-1])  # padding repeats the last pose


def test_labels_agree_with_collision_verdict_on_random_scenes():
    rng = np.random.default_rng(3)
    body = Embodiment(0.5, 0.3, 0.4, 0.05)
    for _ in range(20):
        obstacles = rng.uniform(-1.0, 4.0, size=(15, 2))
        waypoints = np.cumsum(rng.uniform([0.1, -0.3], [0.5, 0.3], size=(8, 2)), axis=0)
        labels = waypoint_clearance(obstacles, waypoints, body)
        dense, _ = densify_path(waypoints, max_step_m=0.1)
        assert labels.min() == pytest.approx(trajectory_clearance(obstacles, dense, body).min())
        assert (labels.min() <= 0) == trajectory_collides(obstacles, waypoints, body)


def test_low_obstacle_blocks_only_a_body_that_cannot_step_over_it():
    # A 0.1 m high block at x in [1.9, 2.1]: blocks P_max 0.05, not P_max 0.15.
    xs, ys, zs = np.meshgrid(
        np.arange(1.9, 2.11, 0.02), np.arange(-0.5, 0.51, 0.02), np.arange(0.0, 0.101, 0.01)
    )
    block = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)
    plan = [[1.0, 0.0], [3.0, 0.0]]
    low_step = Embodiment(0.4, 0.3, 0.4, 0.05)
    high_step = Embodiment(0.4, 0.3, 0.4, 0.15)
    assert trajectory_collides(obstacle_points(block, low_step), plan, low_step)
    assert len(obstacle_points(block, high_step)) == 0
    assert not trajectory_collides(obstacle_points(block, high_step), plan, high_step)


def test_overhead_slab_blocks_only_a_tall_body():
    # A slab 0.5 m to 0.6 m above the floor: a 0.7 m tall body hits it, a 0.4 m one passes.
    xs, ys, zs = np.meshgrid(
        np.arange(1.5, 2.5, 0.02), np.arange(-1.0, 1.0, 0.02), [0.5, 0.55, 0.6]
    )
    slab = np.stack([xs.ravel(), ys.ravel(), zs.ravel()], axis=1)
    plan = [[1.0, 0.0], [3.0, 0.0]]
    tall = Embodiment(0.4, 0.3, 0.7, 0.05)
    short = Embodiment(0.4, 0.3, 0.4, 0.05)
    assert trajectory_collides(obstacle_points(slab, tall), plan, tall)
    assert not trajectory_collides(obstacle_points(slab, short), plan, short)


def test_obstacle_heights_follow_the_ground_argument():
    body = Embodiment(0.4, 0.3, 0.4, 0.05)
    pts = np.array(
        [
            [1.0, 0.0, 0.04],
            [1.0, 0.1, 0.06],
            [1.0, 0.2, 0.40],
            [1.0, 0.3, 0.41],
            [1.0, 0.4, np.nan],
        ]
    )
    np.testing.assert_array_equal(obstacle_mask(pts, body), [False, True, True, False, False])
    # Floor at z = -0.1 in the base frame: every height grows by 0.1.
    np.testing.assert_array_equal(
        obstacle_mask(pts, body, ground=-0.1), [True, True, False, False, False]
    )
    # The same floor as a plane (normal up, d = 0.1).
    np.testing.assert_array_equal(
        obstacle_mask(pts, body, ground=([0, 0, 1], 0.1)), [True, True, False, False, False]
    )
    np.testing.assert_allclose(obstacle_points(pts, body), [[1.0, 0.1], [1.0, 0.2]])


def test_bad_inputs_name_what_was_wrong():
    body = Embodiment(0.4, 0.3, 0.4, 0.05)
    with pytest.raises(ValueError, match='obstacles_xy'):
        trajectory_clearance(np.zeros((3, 3)), [[0, 0, 0]], body)
    with pytest.raises(ValueError, match='poses'):
        trajectory_clearance(np.zeros((3, 2)), [[0, 0]], body)
    with pytest.raises(ValueError, match='path'):
        trajectory_collides(np.zeros((3, 2)), [[0, np.nan]], body)
