"""ea_nav_core.frames on cases worked out by hand."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ea_nav_core import frames

SQRT2 = math.sqrt(2.0)


def test_odom_to_base_worked_by_hand():
    pose = (1.0, 2.0, math.pi / 2)  # robot at (1, 2) in odom, facing +y
    # (1, 5) in odom is 3 m straight ahead; (0, 2) is 1 m to the robot's left; (2, 2) 1 m right
    got = frames.odom_to_base([[1.0, 5.0], [0.0, 2.0], [2.0, 2.0]], pose)
    np.testing.assert_allclose(got, [[3.0, 0.0], [0.0, 1.0], [0.0, -1.0]], atol=1e-12)
    assert got.dtype == np.float64 and got.shape == (3, 2)
    # one point in, one point out
    np.testing.assert_allclose(frames.odom_to_base((1.0, 2.0), pose), [0.0, 0.0], atol=1e-12)


def test_base_to_odom_worked_by_hand():
    # yaw 45 deg at (1, 2): (1, 1) in base is straight up-left, sqrt 2 m along +y of odom
    got = frames.base_to_odom((1.0, 1.0), (1.0, 2.0, math.pi / 4))
    np.testing.assert_allclose(got, [1.0, 2.0 + SQRT2], atol=1e-12)
    # facing -x (yaw 180 deg) at the origin: 2 m ahead is (-2, 0), 1 m left is (0, -1)
    got = frames.base_to_odom([[2.0, 0.0], [0.0, 1.0]], (0.0, 0.0, math.pi))
    np.testing.assert_allclose(got, [[-2.0, 0.0], [0.0, -1.0]], atol=1e-12)


def test_the_two_transforms_invert_each_other():
    rng = np.random.default_rng(0)
    points = rng.uniform(-5.0, 5.0, (4, 7, 2))
    pose = (0.3, -1.2, 2.5)
    back = frames.odom_to_base(frames.base_to_odom(points, pose), pose)
    np.testing.assert_allclose(back, points, atol=1e-12)


@pytest.mark.parametrize(
    ('angle', 'wrapped'),
    [
        (0.0, 0.0),
        (math.pi / 2, math.pi / 2),
        (3 * math.pi / 2, -math.pi / 2),  # 270 deg left is 90 deg right
        (-3 * math.pi / 2, math.pi / 2),
        (math.pi, -math.pi),  # the interval is [-pi, pi)
        (5 * math.pi, -math.pi),
        (2 * math.pi + 0.25, 0.25),
    ],
)
def test_wrap_angle_worked_by_hand(angle, wrapped):
    assert frames.wrap_angle(angle) == pytest.approx(wrapped, abs=1e-12)


def test_wrap_angle_on_arrays():
    got = frames.wrap_angle(np.array([[0.0, 7.0], [-7.0, math.pi]]))
    np.testing.assert_allclose(got, [[0.0, 7.0 - 2 * math.pi], [2 * math.pi - 7.0, -math.pi]])


def test_yaw_quaternion_worked_by_hand():
    # 90 deg about z: q = (0, 0, sin 45 deg, cos 45 deg)
    x, y, z, w = frames.yaw_to_quaternion(math.pi / 2)
    assert (x, y) == (0.0, 0.0)
    assert z == pytest.approx(SQRT2 / 2, abs=1e-15) and w == pytest.approx(SQRT2 / 2, abs=1e-15)
    assert frames.quaternion_to_yaw(0.0, 0.0, SQRT2 / 2, SQRT2 / 2) == pytest.approx(math.pi / 2)
    # q and -q are the same rotation; (0, 0, 1, 0) is 180 deg
    assert frames.quaternion_to_yaw(0.0, 0.0, -SQRT2 / 2, -SQRT2 / 2) == pytest.approx(math.pi / 2)
    assert abs(frames.quaternion_to_yaw(0.0, 0.0, 1.0, 0.0)) == pytest.approx(math.pi)
    for yaw in (-3.0, -0.5, 0.0, 1.0, 3.1):
        assert frames.quaternion_to_yaw(*frames.yaw_to_quaternion(yaw)) == pytest.approx(yaw)
    with pytest.raises(ValueError, match='not a unit quaternion'):
        frames.quaternion_to_yaw(0.0, 0.0, 0.0, 0.0)


def test_points_in_poses_matches_odom_to_base_per_pose():
    from ea_nav_core.frames import odom_to_base, points_in_poses

    rng = np.random.default_rng(3)
    poses = np.column_stack([rng.normal(size=(5, 2)) * 3, rng.uniform(-4, 4, 5)])
    own = rng.normal(size=(5, 7, 2)) * 2  # each pose its own points
    shared = rng.normal(size=(7, 2))  # one set for all
    got_own, got_shared = points_in_poses(own, poses), points_in_poses(shared, poses)
    assert got_own.shape == got_shared.shape == (5, 7, 2)
    for i, pose in enumerate(poses):
        np.testing.assert_allclose(got_own[i], odom_to_base(own[i], pose), atol=1e-12)
        np.testing.assert_allclose(got_shared[i], odom_to_base(shared, pose), atol=1e-12)
