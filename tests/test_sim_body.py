"""Unicycle limits and integration, odometry with and without drift."""

import math

import numpy as np
import pytest

from ea_nav_core.embodiment import Embodiment, RobotProfile
from ea_nav_core.sim.body import Odometry, OdometryDrift, integrate_unicycle, limit_command

LIM = RobotProfile('t', Embodiment(0.3, 0.3, 0.3, 0.01), 0.5, 1.0, 1.0, 2.0, 0.2, 0.0)


def test_limits_clip_speed_and_acceleration():
    # from rest, 0.1 s at 1 m/s^2 reaches 0.1 m/s; angular 2 rad/s^2 reaches 0.2 rad/s
    assert limit_command(5.0, -5.0, 0.0, 0.0, LIM, 0.1) == pytest.approx((0.1, -0.2))
    # near the limit the speed cap wins
    assert limit_command(5.0, 0.0, 0.45, 0.0, LIM, 0.1) == pytest.approx((0.5, 0.0))
    assert limit_command(-1.0, 0.0, -0.5, 0.95, LIM, 0.1) == pytest.approx((-0.5, 0.75))
    with pytest.raises(ValueError, match='finite'):
        limit_command(float('nan'), 0.0, 0.0, 0.0, LIM, 0.1)


def test_integration_straight_and_arc():
    assert integrate_unicycle(1.0, 2.0, math.pi / 2, 0.5, 0.0, 2.0) == pytest.approx(
        (1.0, 3.0, math.pi / 2)
    )
    # v = 1, w = pi/2 for 1 s: a quarter circle of radius 2/pi
    x, y, yaw = integrate_unicycle(0.0, 0.0, 0.0, 1.0, math.pi / 2, 1.0)
    assert (x, y, yaw) == pytest.approx((2 / math.pi, 2 / math.pi, math.pi / 2))


def test_odometry_without_drift_is_exact_and_with_drift_is_seeded():
    exact = Odometry(None)
    exact.reset(1.0, 0.0, 0.0)
    for _ in range(10):
        exact.update(0.5, 0.2, 0.1)
    truth = (1.0, 0.0, 0.0)
    for _ in range(10):
        truth = integrate_unicycle(*truth, 0.5, 0.2, 0.1)
    assert exact.as_tuple()[:3] == pytest.approx(truth)
    tracks = []
    for seed in (1, 1, 2):
        o = Odometry(OdometryDrift(), seed)
        o.reset(1.0, 0.0, 0.0)
        for _ in range(50):
            o.update(0.5, 0.2, 0.1)
        tracks.append(np.array(o.as_tuple()[:3]))
    np.testing.assert_array_equal(tracks[0], tracks[1])
    assert not np.allclose(tracks[0], tracks[2])
    truth = (1.0, 0.0, 0.0)
    for _ in range(50):
        truth = integrate_unicycle(*truth, 0.5, 0.2, 0.1)
    err = np.linalg.norm(tracks[0][:2] - np.array(truth[:2]))
    assert 1e-4 < err < 0.5  # drifts, but a plausible few centimetres over 2.5 m
