"""Sim time without a busy executor (ea_nav_ros.sim_time), over real Fast DDS (domain 57).

rclpy's own TimeSource subscribes /clock with the default QoS event handlers; with rmw_fastrtps
each /clock message then wakes the executor's wait over and over, with nothing ready, until a
worker thread takes it. These tests hold the executor's only worker in a callback most of the
time (as the node's control tick does), publish /clock at 50 Hz and count the executor's wait
loops. Measured on this code: ~100-120 loops/s; with rclpy's TimeSource: ~4,000-8,000 loops/s
and ~0.7 s of CPU per second.
"""

from __future__ import annotations

import contextlib
import time
import warnings

import pytest
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rosgraph_msgs.msg import Clock as ClockMsg

from ea_nav_ros.qos import QUIET_PUB
from ea_nav_ros.sim_time import QuietTimeSource, use_quiet_time_source
from ea_nav_ros.spinning import SpinThread, wait_until

pytestmark = pytest.mark.ros
DOMAIN = 57
CLOCK_HZ = 50
CLOCK_STEP_NS = 20_000_000  # sim time runs at wall speed
MEASURE_S = 1.5
MAX_LOOPS_PER_S = 1000  # quiet: ~100-120; busy: ~4,000-8,000


class _CountingExecutor(MultiThreadedExecutor):
    """Counts wait loops: ``can_execute`` runs once per loop for each entity, ``marker`` too."""

    def __init__(self, **kwargs) -> None:
        with warnings.catch_warnings():  # one worker on purpose (see the module docstring)
            warnings.simplefilter('ignore', UserWarning)
            super().__init__(num_threads=1, **kwargs)
        self.marker = None
        self.loops = 0

    def can_execute(self, entity) -> bool:
        if entity is self.marker:
            self.loops += 1
        return super().can_execute(entity)


@contextlib.contextmanager
def _context():
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


def _clock_subscriptions(node: Node) -> list:
    return [s for s in node.subscriptions if s.topic_name == '/clock']


def _wait_for(predicate, timeout_s: float) -> bool:
    return wait_until(predicate, timeout_s, poll_s=0.01)


def _spin_with_clock(context: Context, node: Node) -> tuple[float, float, int]:
    """Spin ``node`` while /clock ticks; return (wait loops/s, CPU s per s, last clock ns)."""
    executor = _CountingExecutor(context=context)
    helper = Node('sim_time_test_helper', context=context)
    steady = Clock(clock_type=ClockType.STEADY_TIME)
    # holds the only worker 40 ms out of every 50 ms, as a control tick would
    executor.marker = helper.create_timer(
        0.05, lambda: time.sleep(0.04), callback_group=ReentrantCallbackGroup(), clock=steady
    )
    clock_pub = helper.create_publisher(ClockMsg, '/clock', 10, **QUIET_PUB)
    executor.add_node(node)
    executor.add_node(helper)
    spinner = SpinThread(executor).start()  # the loop the node's own spin runs
    try:
        assert _wait_for(lambda: clock_pub.get_subscription_count() > 0, 10.0), 'no /clock match'
        loops0, cpu0, t0 = executor.loops, time.process_time(), time.monotonic()
        stamp_ns = 1_000_000_000
        while time.monotonic() - t0 < MEASURE_S:
            stamp_ns += CLOCK_STEP_NS
            msg = ClockMsg()
            msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
            clock_pub.publish(msg)
            time.sleep(1.0 / CLOCK_HZ)
        elapsed = time.monotonic() - t0
        loops_per_s = (executor.loops - loops0) / elapsed
        cpu_per_s = (time.process_time() - cpu0) / elapsed
        _wait_for(lambda: node.get_clock().now().nanoseconds == stamp_ns, 2.0)
        return loops_per_s, cpu_per_s, stamp_ns
    finally:
        if hasattr(node, 'stop'):
            node.stop()
        spinner.close()
        helper.destroy_node()


def _assert_quiet(loops_per_s: float, cpu_per_s: float) -> None:
    assert loops_per_s < MAX_LOOPS_PER_S, (
        f'executor busy-spins: {loops_per_s:.0f} wait loops/s (limit {MAX_LOOPS_PER_S}), '
        f'{cpu_per_s:.2f} s CPU per s'
    )


class _IdlePolicy:
    """Never stepped: without camera input the node only publishes zero commands."""

    correction_threshold = 0.5

    def reset(self) -> None:
        pass

    def step(self, *args, **kwargs):  # pragma: no cover - no inputs arrive in these tests
        raise AssertionError('no inputs, no step')


def test_clock_subscription_has_no_event_handlers_at_start_and_at_run_time():
    with _context() as context:
        node = Node(
            'sim_time_probe',
            context=context,
            parameter_overrides=[Parameter('use_sim_time', value=True)],
        )
        try:
            source = use_quiet_time_source(node)
            assert use_quiet_time_source(node) is source  # idempotent
            subs = _clock_subscriptions(node)
            assert len(subs) == 1 and subs[0] is source.clock_subscription  # rclpy's is gone
            assert subs[0].event_handlers == []
            assert node.get_clock().ros_time_is_active
            assert node.set_parameters([Parameter('use_sim_time', value=False)])[0].successful
            assert _clock_subscriptions(node) == [] and not node.get_clock().ros_time_is_active
            assert node.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
            subs = _clock_subscriptions(node)
            assert len(subs) == 1 and subs[0].event_handlers == []
            assert node.get_clock().ros_time_is_active
        finally:
            node.destroy_node()


def test_sim_time_set_at_run_time_ticks_without_busy_spin():
    with _context() as context:
        node = Node('sim_time_late', context=context)
        try:
            use_quiet_time_source(node)
            assert _clock_subscriptions(node) == []  # wall time: no /clock subscription
            assert node.set_parameters([Parameter('use_sim_time', value=True)])[0].successful
            loops, cpu, stamp_ns = _spin_with_clock(context, node)
            _assert_quiet(loops, cpu)
            assert node.get_clock().now().nanoseconds == stamp_ns  # sim time follows /clock
        finally:
            node.destroy_node()


def test_ea_nav_node_with_use_sim_time_does_not_busy_spin():
    from ea_nav_ros.node import EANavNode

    with _context() as context:
        node = EANavNode(
            context=context,
            parameter_overrides=[Parameter('use_sim_time', value=True)],
            policy=_IdlePolicy(),
        )
        try:
            loops, cpu, stamp_ns = _spin_with_clock(context, node)
            _assert_quiet(loops, cpu)
            assert node.get_clock().now().nanoseconds == stamp_ns
            assert node.tick_count > 0  # its control timer ran on sim time
            assert isinstance(node._time_source, QuietTimeSource)
            assert [s.event_handlers for s in _clock_subscriptions(node)] == [[]]
        finally:
            node.destroy_node()


def test_sim_bridge_with_use_sim_time_has_a_quiet_clock_subscription():
    from ea_nav_ros.sim_bridge import SimBridge

    with _context() as context:
        bridge = SimBridge(
            context=context, parameter_overrides=[Parameter('use_sim_time', value=True)]
        )
        try:
            assert [s.event_handlers for s in _clock_subscriptions(bridge)] == [[]]
        finally:
            bridge.destroy_node()
