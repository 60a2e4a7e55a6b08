"""/diagnostics the ROS way (issue 11, item 8): one aggregated status, ~1 Hz, at once on a change.

The throttle and the rates are checked as pure Python; the node runs in-process over Fast DDS
(domain 61) with the seeded untrained checkpoint. Nothing here times how fast anything runs:
the steady-state test counts messages over seconds with wide bounds, and "at once" is checked
by order (the WARN status comes with the first stopping commands, before the third of them),
with a 30 s period so that only the change itself can have sent it.
"""

from __future__ import annotations

import contextlib
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.parameter import Parameter
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for

from ea_nav_ros.diagnostics import InputRates, StatusThrottle, cause_of
from msg_adapters import topics

DOMAIN = 61
S = 1_000_000_000  # ns


def test_throttle_publishes_each_period_and_on_a_change_of_level_state_or_cause():
    throttle = StatusThrottle(1.0, slack_s=0.05)
    due = [
        throttle.due(0, 'driving', 'ok', t * S // 10) for t in range(25)
    ]  # 2.5 s at 10 Hz, nothing changes
    assert [i for i, d in enumerate(due) if d] == [0, 10, 20]
    t = 25 * S // 10
    assert throttle.due(1, 'driving', 'ok', t)  # level
    assert throttle.due(1, 'inputs_bad', 'ok', t + 1)  # state
    assert throttle.due(1, 'inputs_bad', 'depth stale (0.61 s old)', t + 2)  # cause
    assert not throttle.due(1, 'inputs_bad', 'depth stale (0.72 s old)', t + 3)  # numbers only
    assert throttle.due(1, 'inputs_bad', 'odom stale (0.72 s old)', t + 4)
    throttle.force()
    assert throttle.due(1, 'inputs_bad', 'odom stale (0.80 s old)', t + 5)
    assert not throttle.due(1, 'inputs_bad', 'odom stale (0.90 s old)', t + 6)
    assert throttle.due(1, 'inputs_bad', 'odom stale (0.90 s old)', t + 7, force=True)
    assert throttle.due(1, 'inputs_bad', 'odom stale (0.90 s old)', t - S)  # clock went back
    every = StatusThrottle(0.0)
    assert all(every.due(0, 's', 'm', i) for i in range(5))
    assert cause_of('differ by 0.250 s, 1e-3') == 'differ by # s, #'


def test_input_rates_over_the_window():
    rates = InputRates(window_s=2.0)
    assert rates.values() == {}
    for i in range(31):  # 3 s of ticks at 10 Hz; rgb at 15 Hz, odom at 30 Hz, depth silent
        rates.note(i * S // 10, {'rgb': i * 3 // 2, 'odom': 3 * i, 'depth': 4})
    values = rates.values()
    assert float(values['rate_hz.rgb']) == pytest.approx(15.0, abs=0.5)
    assert float(values['rate_hz.odom']) == pytest.approx(30.0, abs=0.1)
    assert values['rate_hz.depth'] == '0.00'
    assert 2.0 <= float(values['rate_window_s']) <= 2.2
    rates.note(S, {'rgb': 0})  # the clock went back: a new timeline
    assert rates.values()['rate_hz.rgb'] == 'n/a'


@pytest.fixture(scope='module')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))


@contextlib.contextmanager
def running_node(untrained: str, params: dict):
    from ea_nav_ros.node import EANavNode

    overrides = [Parameter(k, value=v) for k, v in {'checkpoint': untrained, **params}.items()]
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(context=context, parameter_overrides=overrides)
        driver = RobotDriver(context)
        arrays: list[tuple[float, DiagnosticArray]] = []
        driver.node.create_subscription(
            DiagnosticArray, '/diagnostics', lambda m: arrays.append((time.monotonic(), m)), 50
        )
        executor.add_node(node)
        executor.add_node(driver.node)
        start()
        assert driver.wait_matched(), 'DDS discovery did not match the driver and the node'
        yield node, driver, arrays


def test_steady_state_is_one_aggregated_status_a_second_with_input_rates(untrained):
    with running_node(untrained, {}) as (_, driver, arrays):
        driver.stream(1.5)  # inputs at 15 Hz, no goal: the state settles on waiting_for_goal
        t0 = time.monotonic()
        driver.stream(4.0)
        window = [(t, m) for t, m in arrays if t >= t0]
        # 1 Hz for 4 s: 4 (+1 at an edge); the old per-tick array would have given ~40. A
        # level change is published at once, so a stall of this machine (seen 2026-12-25 on
        # the 2-core VM: a 0.5-0.7 s pause trips the watchdog or makes an input stale) adds
        # one status per change, and the bound allows exactly those
        levels = [m.status[0].level for _, m in window]
        changes = sum(a != b for a, b in zip(levels[:-1], levels[1:], strict=True))
        assert 2 <= len(window) <= 6 + changes, [m.status[0].message for _, m in window]
        assert changes <= 4, [m.status[0].message for _, m in window]
        for _, msg in window:
            assert len(msg.status) == 1 and msg.header.frame_id == ''
            status = msg.status[0]
            assert status.name == topics.DIAGNOSTIC_NAME == 'ea_nav: navigation'
            assert status.hardware_id == 'turtlebot3_burger'
        status = [m.status[0] for _, m in window if m.status[0].level == b'\x00'][-1]
        values = {kv.key: kv.value for kv in status.values}
        assert values['state'] == 'waiting_for_goal', (status.message, values['state'])
        assert status.level == b'\x00'
        for name in ('camera/color/image_raw', 'camera/depth/image_rect_raw', 'odom'):
            assert 5.0 <= float(values[f'rate_hz.{name}']) <= 25.0, values  # sent at 15 Hz
        assert 3.0 <= float(values['rate_hz.control_tick']) <= 12.0, values  # 10 Hz ticks
        assert float(values['rate_window_s']) >= 3.0
        assert values['age_s.odom'] != 'missing'


def test_a_level_change_is_published_with_the_first_stopping_commands(untrained):
    # diagnostic_period 30 s: no periodic status during the test, only forced ones
    params = {'diagnostic_period': 30.0, 'sensor_timeout': 0.3}
    with running_node(untrained, params) as (_, driver, arrays):
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(5.0), 'no motion with inputs and a goal'
        driver.stream(0.5)
        t_fault = time.monotonic()
        driver.stream(1.5, depth=False)  # depth goes stale after 0.3 s: WARN, zero
        zeros = [c for c in driver.commands_since(t_fault) if c[1:] == (0.0, 0.0)]
        assert len(zeros) >= 3, 'the node did not stop on stale depth'
        warns = [
            (t, m.status[0])
            for t, m in arrays
            if t >= t_fault and m.status[0].level == b'\x01' and 'depth' in m.status[0].message
        ]
        assert warns, [m.status[0].message for t, m in arrays if t >= t_fault]
        values = {kv.key: kv.value for kv in warns[0][1].values}
        assert values['state'] == 'inputs_bad' and values['cmd.linear_x_mps'] == '0.000000'
        # the status of the first stopping tick, not a later periodic one (none in 30 s)
        assert warns[0][0] < zeros[2][0], (warns[0][0] - zeros[0][0], zeros[:3])
        # and no status per tick while the fault lasts: the cause does not change
        assert len(warns) <= 5, [s.message for _, s in warns]  # 15 ticks
        t_back = time.monotonic()
        assert driver.stream_until_moving(5.0), 'no recovery on fresh depth'
        assert wait_for(
            lambda: any(t >= t_back and m.status[0].level == b'\x00' for t, m in arrays), 2.0
        ), 'the return to OK was not published'
