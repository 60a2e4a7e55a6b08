"""Looking around before driving (ea_nav_core.heading_scan) and its place in control ticks."""

import math

import numpy as np
import pytest
from policy_doubles import ForwardPolicy

from ea_nav_core.control import ControlSettings, State, plan_and_decide
from ea_nav_core.heading_scan import HeadingScan, ScanSettings, plan_score


def run_scan(scan, score_of, yaw0=0.0, dt=0.1, ticks=400):
    """Integrate the scan's turn commands on a yaw; returns (commands, final yaw)."""
    yaw, cmds = yaw0, []
    for _ in range(ticks):
        cmd = scan.update(math.atan2(math.sin(yaw), math.cos(yaw)), score_of(yaw))
        if cmd is None:
            break
        cmds.append(cmd)
        yaw += cmd[1] * dt
    return cmds, yaw


def wrap_deg(a):
    return (math.degrees(a) + 180.0) % 360.0 - 180.0


def test_a_good_start_heading_needs_no_scan():
    scan = HeadingScan(ScanSettings(rate_rad_s=1.0))
    assert scan.update(0.3, 0.75) is None and not scan.active
    assert scan.update(0.3, 0.0) is None  # done stays done until reset
    scan.reset()
    assert scan.active and scan.update(0.3, 0.1) == (0.0, 1.0)


def test_for_limits_takes_the_accept_score_and_goal_margin():
    default = HeadingScan.for_limits(2.0)
    assert (
        default.settings.rate_rad_s == pytest.approx(1.5) and default.settings.accept_score == 0.7
    )
    strict = HeadingScan.for_limits(2.0, accept_score=0.8, goal_margin=0.1)
    assert (strict.settings.accept_score, strict.settings.goal_margin) == (0.8, 0.1)
    assert default.update(0.0, 0.75) is None  # 0.75 is good enough by default
    assert strict.update(0.0, 0.75) == (0.0, 1.5)  # not for 0.8: it turns


def test_scan_turns_a_full_circle_then_faces_the_best_heading():
    # the best heading is -100 deg (behind-right), a weaker one at +40
    def score(yaw):
        d = wrap_deg(yaw)
        return max(0.9 - abs(d + 100.0) / 100.0, 0.6 - abs(d - 40.0) / 100.0, 0.1)

    scan = HeadingScan(ScanSettings(rate_rad_s=1.0))
    cmds, yaw = run_scan(scan, score)
    assert not scan.active and all(v == 0.0 for v, _ in cmds)
    turning = [w for _, w in cmds if w == 1.0]
    assert len(turning) >= 2 * math.pi / 0.1  # at least a full circle at 1 rad/s, 0.1 s ticks
    assert wrap_deg(scan.best_yaw) == pytest.approx(-100.0, abs=6.0)
    assert abs(wrap_deg(yaw) + 100.0) <= 10.0 + 6.0  # faced within the tolerance
    assert all(abs(w) <= 1.0 for _, w in cmds)


def test_goal_margin_prefers_the_near_best_heading_closest_to_the_goal():
    def score(yaw):  # +66 deg scores 0.89, -53 deg 0.86 (the goal is at 0)
        d = wrap_deg(yaw)
        return max(0.89 - abs(d - 66.0) / 100.0, 0.86 - abs(d + 53.0) / 100.0)

    plain = HeadingScan(ScanSettings(rate_rad_s=1.0))
    run_scan(plain, score)
    assert wrap_deg(plain.best_yaw) == pytest.approx(66.0, abs=6.0)

    near = HeadingScan(ScanSettings(rate_rad_s=1.0, goal_margin=0.05))
    yaw, cmds = 0.0, []
    while cmd := near.update(math.atan2(math.sin(yaw), math.cos(yaw)), score(yaw), 0.0):
        cmds.append(cmd)
        yaw += cmd[1] * 0.1
    assert wrap_deg(near.best_yaw) == pytest.approx(-53.0, abs=6.0)
    assert abs(wrap_deg(yaw) + 53.0) <= 16.0


def test_scan_gives_up_after_its_tick_limit():
    scan = HeadingScan(ScanSettings(rate_rad_s=1.0, max_ticks=5))
    ticks = 0
    while scan.update(0.0, 0.1) is not None:  # the yaw never moves (a held-back turn)
        ticks += 1
        assert ticks < 20
    assert not scan.active and ticks <= 1 + 5 + 1 + 6


def test_plan_score_is_the_mean_speed_fraction_or_minus_one_when_risky():
    actions = np.array([[0.1, 0.0], [0.3, 0.0]] * 4)
    assert plan_score(actions, np.full(8, 1.0), 0.4, 0.5) == pytest.approx(0.5)
    assert plan_score(actions, np.r_[np.full(7, 1.0), 0.4], 0.4, 0.5) == -1.0


@pytest.mark.parametrize(
    'kwargs', [{'rate_rad_s': 0.0}, {'rate_rad_s': math.nan}, {'rate_rad_s': 1, 'dt_s': 0}]
)
def test_bad_scan_settings_are_named(kwargs):
    with pytest.raises(ValueError, match='scan'):
        ScanSettings(**kwargs)
    with pytest.raises(ValueError, match='yaw'):
        HeadingScan(ScanSettings(rate_rad_s=1.0)).update(math.nan, 0.0)


def test_control_tick_scans_with_fresh_history_then_decides_as_usual():
    settings = ControlSettings(max_linear_speed=0.3, max_angular_speed=2.0)
    scan = HeadingScan(ScanSettings(rate_rad_s=1.5, max_ticks=3))
    resets, steps = [], []

    creeping = ForwardPolicy(0.06)  # score 0.06 / 0.3 = 0.2: not good enough, scan

    def step(**kwargs):
        steps.append(kwargs)
        return creeping.step(None, None, (3.0, 0.0), None, 0.0)

    d, p = plan_and_decide(step, (3.0, 0.0), [], settings, scan, 0.0, lambda: resets.append(1))
    assert d.state == State.SCANNING and d.cmd == (0.0, 1.5) and p is not None
    assert len(resets) == len(steps) == 1  # the history was reset before the plan
    # bad inputs stop the robot and leave the scan where it is
    d, _ = plan_and_decide(step, (3.0, 0.0), ['odom stale'], settings, scan, 0.0, resets.clear)
    assert d.state == State.INPUTS_BAD and d.cmd == (0.0, 0.0) and scan.phase == 'turning'
    while scan.active:
        d, _ = plan_and_decide(step, (3.0, 0.0), [], settings, scan, 0.0, lambda: None)
    assert d.state != State.SCANNING  # the tick the scan ends is decided from the plan
    d, _ = plan_and_decide(step, (3.0, 0.0), [], settings, scan, 0.0, lambda: 1 / 0)
    assert d.state == State.DRIVING and d.cmd == (0.06, 0.0)  # done: no more resets


def stall_scan(**kwargs):
    from ea_nav_core.heading_scan import StallSettings

    stall = StallSettings(max_linear_speed=0.5, window_s=1.0, dt_s=0.1, **kwargs)
    scan = HeadingScan(ScanSettings(rate_rad_s=1.0), stall)
    assert scan.update(0.0, 0.9) is None  # a good start: no scan, the watch begins
    return scan


def test_a_stuck_body_looks_around_again_at_most_max_rescans_times():
    scan = stall_scan(max_rescans=1)  # stuck: < 0.15 x 0.5 m/s x 1 s = 0.075 m in 10 ticks
    moved = [scan.watch((0.01 * i, 0.0), 0.0, 5.0) for i in range(10)]
    assert not any(moved) and not scan.active  # the window is not full yet
    assert scan.watch((0.07, 0.0), 0.0, 5.0) and scan.active and scan.rescans == 1
    # a re-scan turns the whole circle: the heading it stalled at is not accepted
    assert scan.update(0.0, 0.95) == (0.0, 1.0)
    cmds, _ = run_scan(scan, lambda yaw: 0.9)
    assert sum(abs(c[1]) for c in cmds) * 0.1 >= 2 * math.pi - 0.2
    # done again; stuck again, but the one re-scan this goal had is spent
    assert not any(scan.watch((0.0, 0.0), 0.0, 5.0) for _ in range(30)) and not scan.active
    scan.reset()  # a new goal: the count starts again
    assert scan.rescans == 0


def test_progress_or_a_near_goal_is_not_a_stall():
    scan = stall_scan()
    # 0.08 m in 10 ticks is progress (>= 0.075 m)
    assert not any(scan.watch((0.008 * i, 0.0), 0.0, 5.0) for i in range(40))
    near = stall_scan(min_goal_distance_m=1.0)
    assert not any(near.watch((0.0, 0.0), 0.0, 0.9) for _ in range(40))  # goal capture's job
    assert not any(near.watch((float('nan'), 0.0), 0.0, 5.0) for _ in range(40))


def test_a_rescan_avoids_the_heading_it_stalled_at_unless_nothing_else_is_free():
    def stalled_at_zero(scores):
        scan = stall_scan(avoid_halfwidth_rad=math.radians(30.0))
        assert any(scan.watch((0.0, 0.0), 0.0, 5.0) for _ in range(11))
        _, yaw = run_scan(scan, scores)
        return wrap_deg(yaw)

    # the stalled heading scores best, +70..+110 deg next: it faces that band
    faced = stalled_at_zero(
        lambda y: 0.9 if abs(wrap_deg(y)) < 20 else 0.5 if abs(wrap_deg(y) - 90) < 20 else -1.0
    )
    assert 58 <= faced <= 112
    # nothing else is risk-free: back to the stalled heading
    assert abs(stalled_at_zero(lambda y: 0.9 if abs(wrap_deg(y)) < 20 else -1.0)) < 12


def test_control_tick_rescans_a_stuck_body_from_its_odometry():
    from ea_nav_core.heading_scan import StallSettings

    policy = ForwardPolicy(speed=0.3)
    settings = ControlSettings(max_linear_speed=0.5, max_angular_speed=1.0)
    stall = StallSettings(max_linear_speed=0.5, window_s=1.0, dt_s=0.1)
    scan = HeadingScan(ScanSettings(rate_rad_s=0.75, accept_score=0.5), stall)
    states = []
    for t in range(20):  # it does not move (held), the goal 4 m ahead
        decision, _ = plan_and_decide(
            lambda t=t, **kw: policy.step(None, None, (4.0, 0.0), None, 0.1 * t, **kw),
            (4.0, 0.0),
            [],
            settings,
            scan=scan,
            yaw=0.0,
            reset_history=policy.reset,
            xy=(1.0, 2.0),
        )
        states.append(decision.state)
    assert states[0] != State.SCANNING  # the start heading scored well
    assert states[-1] == State.SCANNING and scan.rescans == 1
