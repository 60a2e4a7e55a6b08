"""The node's pure parts, without DDS: RGB/depth pairing, the tick watchdog, parameter rules,
goal handling, input bookkeeping, the output messages, the config YAMLs and the launch file
(compiled only: launch_ros is not here)."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment
from ea_nav_ros.goal import GoalError, GoalTracker
from ea_nav_ros.inputs import ClockWatch, InputBook
from ea_nav_ros.outputs import Latencies, distance_colour, plan_markers, plan_path, tick_values
from ea_nav_ros.params import (
    _descriptors,
    _profile_descriptors,
    settings_from_values,
    validate_update,
)
from ea_nav_ros.spinning import TimerGate
from ea_nav_ros.startup import checkpoint_is_untrained
from ea_nav_ros.sync import Frame, RgbDepthPairer
from ea_nav_ros.watchdog import ClockStall, TickWatchdog
from msg_adapters import path_to_poses2d
from msg_adapters.topics import NODE_NAME

ROOT = Path(__file__).resolve().parents[1]
MS = 1_000_000


def _f(stamp_ms: float, tag: str = '') -> Frame:
    return Frame(int(stamp_ms * MS), 0, tag)


# ------------------------------------------------------------------ sync
def test_pairs_within_slop_and_not_beyond():
    pairer = RgbDepthPairer(slop_s=0.010)
    assert pairer.add_rgb(_f(100, 'rgb100')) is None  # nothing to pair with yet
    assert pairer.add_depth(_f(111, 'd111')) is None  # 11 ms > 10 ms slop
    pair = pairer.add_depth(_f(108, 'd108'))  # 8 ms: pairs
    assert (pair.rgb.data, pair.depth.data, pair.skew_ns) == ('rgb100', 'd108', 8 * MS)
    assert pairer.pair is pair


def test_closest_partner_wins_and_ties_go_to_the_newer_frame():
    pairer = RgbDepthPairer(slop_s=0.020)
    pairer.add_depth(_f(90, 'd90'))
    pairer.add_depth(_f(104, 'd104'))
    pairer.add_depth(_f(110, 'd110'))
    assert pairer.add_rgb(_f(103, 'r103')).depth.data == 'd104'  # |1| beats |13|, |7|
    pairer.add_depth(_f(116, 'd116'))
    # rgb 113: d110 and d116 are both 3 ms away -> the newer, d116
    assert pairer.add_rgb(_f(113, 'r113')).depth.data == 'd116'


def test_a_late_frame_never_rolls_the_pair_back_in_time():
    pairer = RgbDepthPairer(slop_s=0.015)
    pairer.add_rgb(_f(100, 'r100'))
    pairer.add_depth(_f(101, 'd101'))
    pairer.add_rgb(_f(133, 'r133'))
    assert pairer.add_depth(_f(134, 'd134')).rgb.data == 'r133'
    # a depth frame delayed in transport pairs with r100 -> older than the pair held: ignored
    assert pairer.add_depth(_f(99, 'd99')) is None
    assert pairer.pair.rgb.data == 'r133'
    # same RGB frame, a better-matching depth frame replaces a worse one
    pairer.add_rgb(_f(166, 'r166'))
    assert pairer.add_depth(_f(172, 'd172')).depth.data == 'd172'
    assert pairer.add_depth(_f(167, 'd167')).depth.data == 'd167'
    assert pairer.add_depth(_f(175, 'd175')) is None


def test_queue_bound_and_reset():
    pairer = RgbDepthPairer(slop_s=0.005, queue_size=2)
    for t in (0, 10, 20):
        pairer.add_depth(_f(t, f'd{t}'))
    assert pairer.add_rgb(_f(1, 'r1')) is None  # d0 fell out of the 2-frame queue
    assert pairer.add_rgb(_f(11, 'r11')).depth.data == 'd10'
    pairer.reset()
    assert pairer.pair is None and pairer.latest_rgb is None and pairer.latest_depth is None
    with pytest.raises(ValueError, match='slop'):
        RgbDepthPairer(slop_s=math.nan)


def test_newest_arrival_is_the_later_of_the_two_frames():
    pairer = RgbDepthPairer(slop_s=0.01)
    pairer.add_rgb(Frame(100 * MS, 5_000, None))
    pair = pairer.add_depth(Frame(101 * MS, 7_000, None))
    assert pair.newest_arrival_ns == 7_000 and pair.stamp_ns == 100 * MS


# ------------------------------------------------------------------ watchdog
def test_watchdog_trips_once_on_a_long_tick_and_drops_its_command():
    dog = TickWatchdog(deadline_s=0.05)
    dog.tick_started(1_000 * MS)
    assert dog.check(1_040 * MS) is None and not dog.lapsed  # 40 ms in: within the deadline
    reason = dog.check(1_070 * MS)
    assert reason == 'policy tick overran its deadline: running for 0.070 s > 0.050 s'
    assert dog.check(1_080 * MS) is None  # reported once ...
    assert dog.lapsed and 'running for 0.080 s' in dog.reason  # ... but lapsed until it ends
    assert dog.tick_finished(1_090 * MS) is True  # its command must be dropped
    assert not dog.lapsed
    dog.tick_started(1_100 * MS)
    assert dog.tick_finished(1_120 * MS) is False
    assert dog.trips == 1


def test_watchdog_never_trips_while_the_clock_passed_in_stands_still():
    dog = TickWatchdog(deadline_s=0.05)  # watchdog_clock='node': a replay holds /clock
    dog.tick_started(5_000 * MS)
    time.sleep(0.08)  # wall time passes, the clock passed in does not
    assert dog.check(5_000 * MS) is None
    assert dog.tick_finished(5_000 * MS) is False


def test_watchdog_gap_lapses_until_the_next_tick():
    dog = TickWatchdog(deadline_s=0.2)
    assert dog.check(10**12) is None  # no start time, nothing ticked yet: nothing to hold
    dog.tick_started(990 * MS)
    dog.tick_finished(1_000 * MS)
    assert dog.check(1_150 * MS) is None  # 0.15 s gap
    reason = dog.check(1_250 * MS)  # 0.25 s > 0.2 s
    assert reason is not None and 'no policy tick completed for 0.250 s' in reason
    assert dog.check(1_350 * MS) is None and 'for 0.350 s' in dog.reason
    dog.tick_started(1_360 * MS)
    assert dog.tick_finished(1_370 * MS) is False and not dog.lapsed
    dog.reset()
    assert dog.check(5_000 * MS) is None


def test_watchdog_with_a_start_time_lapses_when_no_tick_ever_comes():
    dog = TickWatchdog(deadline_s=0.3, start_ns=0)  # the node's timer never fires (no /clock)
    assert dog.check(200 * MS) is None
    assert 'no policy tick completed for 0.400 s' in dog.check(400 * MS)
    assert dog.trips == 1


def test_clock_stall_counts_wall_time_since_the_node_clock_moved():
    stall = ClockStall()
    assert stall.note(5, 1_000 * MS) == 0.0
    assert stall.note(5, 1_400 * MS) == pytest.approx(0.4)
    assert stall.note(6, 1_500 * MS) == 0.0


# ------------------------------------------------------------------ parameters
def _values(robot: str = 'turtlebot3_burger', **changes) -> dict:
    values = {name: default for name, (default, _) in _descriptors().items()}
    values.update({name: d for name, (d, _) in _profile_descriptors(robot).items()})
    values.update(robot=robot, goal=None, correction_threshold=0.5, **changes)
    return values


def test_robot_profile_supplies_defaults_and_explicit_values_override():
    go2 = settings_from_values(_values('go2'))
    assert go2.embodiment == ROBOT_PROFILES['go2'].embodiment
    assert (go2.max_linear_speed, go2.max_angular_speed) == (1.0, 1.5)
    custom = settings_from_values(_values('go2', **{'embodiment.length': 1.0}))
    assert custom.embodiment == Embodiment(1.0, 0.31, 0.40, 0.15)
    assert custom.tick_deadline_s == pytest.approx(0.3)  # factor 3 / 10 Hz


def test_validate_update_applies_valid_and_rejects_invalid_combinations():
    current = settings_from_values(_values())
    new = validate_update(
        current, {'embodiment.height': 0.5, 'embodiment.max_traversable_height': 0.3}
    )
    assert new.embodiment == Embodiment(0.138, 0.178, 0.5, 0.3)
    assert current.embodiment.height == 0.192  # snapshots are immutable
    with pytest.raises(ValueError, match='max_traversable_height must be below'):
        validate_update(current, {'embodiment.max_traversable_height': 0.3})
    with pytest.raises(ValueError, match='goal must be two finite numbers'):
        validate_update(current, {'goal': [1.0, math.nan]})
    with pytest.raises(ValueError, match='goal must be two finite numbers'):
        validate_update(current, {'goal': [1.0]})
    assert validate_update(current, {'goal': [2.0, -1.0]}).goal == (2.0, -1.0)
    assert validate_update(current, {'use_sim_time': True}) == current
    with pytest.raises(ValueError, match='device'):
        settings_from_values(_values(device='tpu'))


def test_descriptor_ranges_exclude_non_physical_values():
    descriptors = {**_descriptors(), **_profile_descriptors('turtlebot4')}
    for name in (
        'embodiment.length',
        'embodiment.width',
        'embodiment.height',
        'max_linear_speed',
        'max_angular_speed',
        'sensor_timeout',
        'goal_tolerance',
    ):
        low = descriptors[name][1].floating_point_range[0].from_value
        assert low > 0.0, name
    assert (
        descriptors['embodiment.max_traversable_height'][1].floating_point_range[0].from_value
        == 0.0
    )
    for name in ('control_rate_hz', 'checkpoint', 'device', 'cmd_vel_stamped'):
        assert descriptors[name][1].read_only, name
    assert not descriptors['embodiment.length'][1].read_only


# ------------------------------------------------------------------ goal handling
def test_goal_from_the_parameter_and_goal_pose_worked_by_hand():
    goals = GoalTracker(param_goal_pending=True)
    assert goals.goal_base is None
    # start pose (1, 2) facing +y: the parameter goal [2, 0] (2 m ahead) is (1, 4) in odom
    placed = goals.on_pose((1.0, 2.0, math.pi / 2), 'odom', 'base_link', (2.0, 0.0))
    assert placed == 'new goal from parameter goal: (1.000, 4.000) m in odom'
    np.testing.assert_allclose(goals.goal_odom, (1.0, 4.0), atol=1e-12)
    np.testing.assert_allclose(goals.goal_base, (2.0, 0.0), atol=1e-6)
    assert goals.goal_base.dtype == np.float32
    # the robot moves 1 m along +y: the goal is 1 m ahead now
    assert goals.on_pose((1.0, 3.0, math.pi / 2), '', '', (2.0, 0.0)) is None
    np.testing.assert_allclose(goals.goal_base, (1.0, 0.0), atol=1e-6)
    # 1 m to the robot's left, sent in the base frame: (0, 3) in odom
    goals.from_goal_pose('base_footprint', 0.0, 1.0)
    np.testing.assert_allclose(goals.goal_odom, (0.0, 3.0), atol=1e-12)
    goals.reached = True
    goals.from_goal_pose('odom', 4.0, 5.0)
    assert goals.goal_odom == (4.0, 5.0) and not goals.reached
    with pytest.raises(GoalError, match="unknown frame 'map'"):
        goals.from_goal_pose('map', 0.0, 0.0)
    with pytest.raises(GoalError, match='not finite'):
        goals.from_goal_pose('odom', math.nan, 0.0)
    assert goals.goal_odom == (4.0, 5.0)  # rejected goals change nothing
    # a new parameter goal is relative to the start pose, not to the robot now
    goals.request_param_goal((0.0, 1.0))
    np.testing.assert_allclose(goals.goal_odom, (0.0, 2.0), atol=1e-12)


def test_a_base_frame_goal_needs_odometry_first():
    goals = GoalTracker()
    with pytest.raises(GoalError, match='no odometry has arrived on odom'):
        goals.from_goal_pose('base_link', 1.0, 0.0)
    goals.from_goal_pose('odom', 1.0, 0.0)
    assert goals.goal_base is None  # placed in odom, waiting for a pose
    goals.on_pose((0.0, 0.0, 0.0), 'odom', 'base_link', None)
    np.testing.assert_allclose(goals.goal_base, (1.0, 0.0))


def test_checking_a_goal_raises_what_setting_it_would_and_changes_nothing():
    goals = GoalTracker()
    with pytest.raises(GoalError, match='no odometry has arrived on odom'):
        goals.placement('base_link', 1.0, 0.0)
    goals.on_pose((1.0, 0.0, math.pi / 2), 'odom', 'base_link', None)
    goals.from_goal_pose('odom', 4.0, 5.0)
    for frame, x, match in (('map', 0.0, "unknown frame 'map'"), ('odom', math.inf, 'finite')):
        with pytest.raises(GoalError, match=match):
            goals.placement(frame, x, 0.0)
    goals.placement('base_link', 1.0, 0.0)  # usable: no error
    goals.placement('odom', 1.0, 2.0)
    assert goals.goal_odom == (4.0, 5.0)  # a check never sets the goal
    goals.from_goal_pose('base_link', 1.0, 0.0)  # what the check accepted is set as before
    np.testing.assert_allclose(goals.goal_odom, (1.0, 1.0), atol=1e-12)


# ------------------------------------------------------------------ inputs
def test_input_book_ages_order_and_malformed_throttling():
    book = InputBook('camera/color/image_raw')
    assert book.ages(0)['age_s.odom'] == 'missing' and 'age_s.goal_pose' not in book.ages(0)
    book.good('odom', 1_000 * MS)
    assert book.ages(1_250 * MS)['age_s.odom'] == '0.250'
    assert book.in_order('odom', 999 * MS, sensor_timeout_s=0.5) is False  # 1 ms older
    assert book.in_order('odom', 100 * MS, sensor_timeout_s=0.5) is True  # a new timeline
    first = book.malformed('odom', ValueError('bad\n  quaternion'), now_s=10.0)
    assert first.startswith('malformed message on odom (1 so far): bad quaternion;')
    assert book.malformed('odom', ValueError('bad'), now_s=11.0) is None  # within 2 s
    assert book.malformed('odom', ValueError('bad'), now_s=12.5) is not None
    assert book['odom'].received == 4 and book['odom'].malformed == 3
    book.forget_stamps()
    assert book['odom'].stamp_ns is None


def test_clock_watch_reports_real_jumps_back_only():
    watch = ClockWatch()
    assert watch.note(10_000 * MS) is None
    assert watch.note(9_999_500_000) is None  # 0.5 ms back: callback order, not a jump
    assert watch.note(7_000 * MS) == pytest.approx(3.0)
    assert watch.note(7_100 * MS) is None and watch.jumps == 1


def test_timer_gate_waits_for_running_callbacks_then_stays_closed():
    gate = TimerGate()
    assert gate.enter()
    assert gate.stop(timeout_s=0.02) is False  # one callback is still inside
    assert not gate.enter()  # closed: new callbacks return at once
    gate.leave()
    assert gate.stop(timeout_s=0.02) is True


def test_untrained_checkpoints_are_told_apart():
    assert checkpoint_is_untrained({'trained': 'false'})
    assert checkpoint_is_untrained({'trained': 'No'})
    assert not checkpoint_is_untrained({'trained': 'true'})
    assert not checkpoint_is_untrained({})  # older checkpoints carry no flag


# ------------------------------------------------------------------ outputs
class _Plan:
    waypoints = np.array([[0.5, 0.0], [1.0, 0.5]])
    raw_waypoints = np.array([[0.5, 0.1], [1.0, 0.6]])
    distances = np.array([0.0, 1.0])
    risky = True
    correction_deg = -10.0
    tick_s = 0.004


def test_marker_colours_go_from_red_to_green():
    red, yellow, green = (distance_colour(d, 0.5) for d in (0.0, 0.5, 1.0))
    assert red == (1.0, 0.0, 0.0, 1.0)
    assert yellow == (1.0, 1.0, 0.0, 1.0)
    assert green == (0.0, 1.0, 0.0, 1.0)
    assert distance_colour(math.nan, 0.5)[1] == 0.0


def test_plan_messages():
    path = plan_path(_Plan(), 7, 'base_link')
    poses = path_to_poses2d(path)
    # reached from the robot at the origin: heading 0, then atan2(0.5, 0.5) = 45 deg
    np.testing.assert_allclose(poses[:, 2], [0.0, math.pi / 4], atol=1e-12)
    markers = plan_markers(_Plan(), 7, 'base_link', risk_threshold_m=0.5).markers
    assert [m.ns for m in markers] == ['ea_nav_plan', 'ea_nav_raw_plan']
    assert [(c.r, c.g) for c in markers[0].colors] == [(1.0, 0.0), (0.0, 1.0)]
    assert [(p.x, p.y) for p in markers[1].points][0] == (0.0, 0.0)  # the line starts at us
    assert len(markers[1].points) == 3


def test_tick_values():
    latencies = Latencies(window=2)
    for tick_s in (0.3, 0.1, 0.2):
        latencies.add(tick_s, None)
    values = tick_values(
        (0.25, -0.5),
        'correcting',
        _Plan(),
        tick_s=0.02,
        frame_latency_s=None,
        latencies=latencies,
        intrinsics=np.array([[48.0, 0.0, 32.0], [0.0, 49.0, 31.5], [0.0, 0.0, 1.0]]),
        goal_base=np.array([3.0, 4.0], np.float32),
        time_jumps=0,
        watchdog_trips=1,
        embodiment=Embodiment(0.3, 0.2, 0.4, 0.05),
    )
    assert values['cmd.linear_x_mps'] == '0.250000' and values['state'] == 'correcting'
    assert values['tick_latency_p50_s'] == '0.200000'  # of the last two: 0.1 and 0.2
    assert values['frame_to_cmd_latency_s'] == values['frame_to_cmd_latency_p50_s'] == 'n/a'
    assert values['camera_fx_fy_cx_cy_px'] == '48.0 49.0 32.0 31.5'
    assert values['goal_distance_m'] == '5.000' and values['watchdog_trips'] == '1'
    assert values['embodiment_m'] == '0.300 0.200 0.400 0.050'
    assert (values['risky'], values['correction_deg']) == ('true', '-10.0')
    assert values['min_predicted_distance_m'] == '0.0000'


# ------------------------------------------------------------------ config and launch
@pytest.mark.parametrize('robot', sorted(ROBOT_PROFILES))
def test_config_yaml_is_complete_commented_and_consistent(robot):
    path = ROOT / 'config' / f'{robot}.yaml'
    text = path.read_text()
    params = yaml.safe_load(text)[NODE_NAME]['ros__parameters']
    known = set(_descriptors()) | set(_profile_descriptors(robot))
    known |= {'robot', 'goal', 'correction_threshold'}
    assert set(params) <= known, set(params) - known
    assert params['robot'] == robot
    settings = settings_from_values({**_values(robot), **params})
    assert settings.embodiment == ROBOT_PROFILES[robot].embodiment
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if re.match(r'^    [a-z_.]+:', line):
            assert lines[i - 1].strip().startswith('#'), f'{path.name}: no comment for {line}'


def test_launch_file_compiles_and_declares_its_arguments():
    source = (ROOT / 'launch' / 'ea_nav.launch.py').read_text()
    compile(source, 'ea_nav.launch.py', 'exec')
    for arg in ('params_file', 'checkpoint', 'use_sim_time'):
        assert f"'{arg}'" in source
    assert "executable='ea_nav_node'" in source and 'name=NODE_NAME' in source
    assert 'from msg_adapters.topics import NODE_NAME' in source
