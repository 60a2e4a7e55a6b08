"""Faults of time: ``use_sim_time`` with no /clock, a /clock that pauses, jumps back or forward,
``use_sim_time`` switched on at run time, and Ctrl-C while no /clock ticks (domains 53, 50).

The watchdog runs on wall time: whatever /clock does, cmd_vel carries a zero at the control
rate with a WARN naming the clock, and SIGINT ends the node within a second with a final zero.
"""

from __future__ import annotations

import time

import pytest
from harness import (
    RECOVERY_S,
    STALE_FAULT_S,
    WATCHDOG_FAULT_S,
    WATCHDOG_GAP_S,
    NodeProcess,
    Rig,
    Window,
    record,
    run_fault,
)
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from test_node_support import ros_session, wait_for

pytestmark = pytest.mark.ros
DOMAIN = 53
WALL_DOMAIN = 50  # the node on wall time that switches use_sim_time on


@pytest.fixture(scope='module')
def sim(untrained):
    node = NodeProcess(DOMAIN, {'checkpoint': untrained, 'use_sim_time': True})
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            rig = Rig(context, name='fault_clock_rig', sim_clock=True)
            rig.clock_paused = True  # no /clock at all until the first test has looked
            executor.add_node(rig.node)
            start()
            assert rig.driver.wait_matched(30.0), 'node process did not come up'
            rig.node_process = node
            rig.start()
            yield rig
            rig.close()
    finally:
        node.stop()


def test_use_sim_time_without_clock_publishes_zero_with_a_warning(sim):
    """At start, no /clock ever: the control timer never fires; the watchdog speaks."""
    t0 = time.monotonic()
    time.sleep(1.5)
    win = Window.of(sim, t0, time.monotonic())
    assert len(win.commands) >= 8, f'{len(win.commands)} commands in 1.5 s without /clock'
    assert all(c[1:] == (0.0, 0.0) for c in win.commands)
    assert win.max_gap_s <= WATCHDOG_GAP_S, f'{win.max_gap_s:.3f} s without a command'
    assert win.warnings('no /clock has arrived'), win.messages()
    record(
        'use_sim_time, no /clock at start',
        stop_s=None,
        max_gap_s=round(win.max_gap_s, 3),
        recovery_s=None,
    )


def test_clock_starts_then_driving(sim):
    sim.clock_paused = False
    sim.send_goal(3.0, 0.0)
    assert sim.wait_moving(RECOVERY_S + 4.0) is not None, 'no motion once /clock runs'


def test_clock_pause_of_2_s_while_driving_stops(sim):
    def apply():
        sim.clock_paused = True

    def undo():
        sim.clock_paused = False

    run_fault(
        sim,
        '/clock pauses 2 s while driving',
        apply,
        undo,
        2.0,
        WATCHDOG_FAULT_S,
        'node clock has not advanced',
        max_gap_s=WATCHDOG_GAP_S,
    )


def test_clock_jump_back_resets_and_recovers(sim):
    def apply():
        sim.clock_offset_ns -= 20_000_000_000  # a bag loop, a simulator reset

    run_fault(
        sim,
        '/clock jumps back 20 s',
        apply,
        lambda: None,
        0.5,
        STALE_FAULT_S,
        'clock jumped back',
        max_gap_s=WATCHDOG_GAP_S,
    )


def test_clock_jump_forward_keeps_commands_flowing(sim):
    assert sim.wait_moving(RECOVERY_S) is not None
    t0 = time.monotonic()
    sim.clock_offset_ns += 30_000_000_000
    time.sleep(1.0)
    win = Window.of(sim, t0, time.monotonic())
    assert win.max_gap_s <= WATCHDOG_GAP_S, f'{win.max_gap_s:.3f} s without a command'
    assert sim.wait_moving(RECOVERY_S) is not None
    record(
        '/clock jumps forward 30 s',
        stop_s=None,
        max_gap_s=round(win.max_gap_s, 3),
        recovery_s=None,
    )


def test_sigint_while_clock_is_paused_ends_with_a_final_zero_within_a_second(sim):
    sim.clock_paused = True
    time.sleep(0.5)
    t_sigint = sim.node_process.sigint()
    code = sim.node_process.wait(10.0)
    assert code == 0, sim.node_process.output()[-2000:]
    assert wait_for(lambda: sim.commands_since(t_sigint), 2.0)
    final = sim.driver.commands[-1]
    assert final[1:] == (0.0, 0.0)
    assert final[0] - t_sigint < 1.0, f'final zero {final[0] - t_sigint:.3f} s after SIGINT'
    record(
        'Ctrl-C while /clock is paused',
        stop_s=round(final[0] - t_sigint, 3),
        max_gap_s=None,
        recovery_s=None,
    )


@pytest.fixture
def wall_node(untrained):
    node = NodeProcess(WALL_DOMAIN, {'checkpoint': untrained})
    try:
        with ros_session(WALL_DOMAIN) as (context, executor, start):
            rig = Rig(context, name='fault_clock_wall_rig')
            executor.add_node(rig.node)
            start()
            assert rig.driver.wait_matched(30.0), 'node process did not come up'
            rig.start()
            rig.send_goal(3.0, 0.0)
            rig.params = AsyncParameterClient(rig.node, 'ea_nav')
            assert rig.params.wait_for_services(timeout_sec=20.0)
            yield rig
            rig.close()
    finally:
        node.stop()


def test_use_sim_time_switched_on_at_run_time_without_clock_stops(wall_node):
    rig = wall_node

    def switch(value: bool):
        future = rig.params.set_parameters([Parameter('use_sim_time', value=value)])
        assert wait_for(future.done, 10.0)
        assert future.result().results[0].successful

    run_fault(
        rig,
        'use_sim_time set at run time, no /clock',
        lambda: switch(True),
        lambda: switch(False),
        1.5,
        WATCHDOG_FAULT_S,
        'use_sim_time is true',
        max_gap_s=WATCHDOG_GAP_S,
    )
