"""The node's pure parts, without DDS: RGB/depth pairing, the tick watchdog, parameter rules,
goal frames, the config YAMLs and the launch file (compiled only: launch_ros is not here)."""

from __future__ import annotations

import math
import re
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment
from ea_nav_ros.node import _base_to_odom, _distance_colour, _odom_to_base
from ea_nav_ros.params import (
    _descriptors,
    _profile_descriptors,
    settings_from_values,
    validate_update,
)
from ea_nav_ros.sync import Frame, RgbDepthPairer
from ea_nav_ros.watchdog import TickWatchdog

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
    assert dog.check(1_040 * MS) is None  # 40 ms in: within the deadline
    reason = dog.check(1_070 * MS)
    assert reason == 'policy tick overran its deadline: running for 0.070 s > 0.050 s'
    assert dog.check(1_080 * MS) is None  # reported once
    assert dog.tick_finished(1_090 * MS) is True  # its command must be dropped
    dog.tick_started(1_100 * MS)
    assert dog.tick_finished(1_120 * MS) is False
    assert dog.trips == 1


def test_watchdog_never_trips_while_the_clock_stands_still():
    dog = TickWatchdog(deadline_s=0.05)  # a replay holds /clock during the tick
    dog.tick_started(5_000 * MS)
    time.sleep(0.08)  # wall time passes, the node clock does not
    assert dog.check(5_000 * MS) is None
    assert dog.tick_finished(5_000 * MS) is False


def test_watchdog_gap_on_the_node_clock():
    dog = TickWatchdog(deadline_s=0.2)
    assert dog.check(10**12) is None  # nothing ticked yet: nothing to hold
    dog.tick_started(990 * MS)
    dog.tick_finished(1_000 * MS)
    assert dog.check(1_150 * MS) is None  # 0.15 s gap
    reason = dog.check(1_250 * MS)  # 0.25 s > 0.2 s
    assert reason is not None and 'no policy tick completed for 0.250 s' in reason
    dog.reset()
    assert dog.check(5_000 * MS) is None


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


# ------------------------------------------------------------------ goal frames
def test_goal_transforms_worked_by_hand():
    pose = (1.0, 2.0, math.pi / 2)  # robot at (1, 2) facing +y
    # a goal at (1, 5) in odom is 3 m straight ahead
    np.testing.assert_allclose(_odom_to_base((1.0, 5.0), pose), [3.0, 0.0], atol=1e-6)
    # a goal at (0, 2) in odom is 1 m to the robot's left
    np.testing.assert_allclose(_odom_to_base((0.0, 2.0), pose), [0.0, 1.0], atol=1e-6)
    # yaw 45 deg: (1, 1) in base is (1, 2 + sqrt 2) in odom
    odom = _base_to_odom((1.0, 1.0), (1.0, 2.0, math.pi / 4))
    np.testing.assert_allclose(odom, [1.0, 2.0 + math.sqrt(2.0)], atol=1e-12)
    np.testing.assert_allclose(_odom_to_base(odom, (1.0, 2.0, math.pi / 4)), [1.0, 1.0], atol=1e-6)


def test_marker_colours_go_from_red_to_green():
    red, yellow, green = (_distance_colour(d, 0.5) for d in (0.0, 0.5, 1.0))
    assert (red.r, red.g) == (1.0, 0.0)
    assert (yellow.r, yellow.g) == (1.0, 1.0)
    assert (green.r, green.g) == (0.0, 1.0)
    assert _distance_colour(math.nan, 0.5).g == 0.0


# ------------------------------------------------------------------ config and launch
@pytest.mark.parametrize('robot', sorted(ROBOT_PROFILES))
def test_config_yaml_is_complete_commented_and_consistent(robot):
    path = ROOT / 'config' / f'{robot}.yaml'
    text = path.read_text()
    params = yaml.safe_load(text)['ea_nav']['ros__parameters']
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
    assert "executable='ea_nav_node'" in source and "name='ea_nav'" in source
