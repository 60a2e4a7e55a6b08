"""PoseHistory: the odometry pose at a depth frame's stamp (ea_nav_core.pose_history)."""

import math

import pytest

from ea_nav_core.pose_history import PoseHistory
from ea_nav_ros.goal import GoalTracker

MS = 1_000_000


def test_pose_between_two_stamps_is_interpolated_yaw_the_short_way_round():
    h = PoseHistory()
    h.add(0, (0.0, 0.0, math.pi - 0.1))
    h.add(100 * MS, (1.0, -2.0, -math.pi + 0.1))  # 0.2 rad on, across +-pi
    x, y, yaw = h.at(25 * MS, tolerance_ns=0)
    assert (x, y) == pytest.approx((0.25, -0.5))
    assert yaw == pytest.approx(math.pi - 0.05)
    assert h.at(100 * MS, 0) == pytest.approx((1.0, -2.0, -math.pi + 0.1))


def test_outside_the_history_the_nearest_end_within_the_tolerance_else_none():
    h = PoseHistory()
    assert h.at(0, 10 * MS) is None  # nothing yet
    h.add(100 * MS, (1.0, 0.0, 0.0))
    h.add(200 * MS, (2.0, 0.0, 0.0))
    assert h.at(250 * MS, 50 * MS) == (2.0, 0.0, 0.0)
    assert h.at(251 * MS, 50 * MS) is None
    assert h.at(40 * MS, 50 * MS) is None  # 60 ms before the first
    assert h.at(60 * MS, 50 * MS) == (1.0, 0.0, 0.0)


def test_old_poses_leave_and_time_going_back_starts_afresh():
    h = PoseHistory(horizon_s=1.0)
    for i in range(30):
        h.add(i * 100 * MS, (float(i), 0.0, 0.0))
    assert len(h) == 11  # the last second: 1.9 .. 2.9 s
    assert h.at(1000 * MS, 0) is None
    h.add(500 * MS, (-1.0, 0.0, 0.0))  # a bag loop
    assert len(h) == 1 and h.at(500 * MS, 0) == (-1.0, 0.0, 0.0)
    with pytest.raises(ValueError, match='horizon_s'):
        PoseHistory(horizon_s=0.0)


def test_goal_tracker_keeps_the_stamped_poses_and_forgets_them_with_the_pose():
    goals = GoalTracker()
    goals.on_pose((0.0, 0.0, 0.0), 'odom', 'base_link', None, 0)
    goals.on_pose((0.1, 0.0, 0.2), 'odom', 'base_link', None, 33 * MS)
    x, _, yaw = goals.pose_at(20 * MS)
    assert x == pytest.approx(0.1 * 20 / 33) and yaw == pytest.approx(0.2 * 20 / 33)
    goals.forget_pose()
    assert goals.pose_at(20 * MS) is None
