"""Sim time (``use_sim_time``) without rclpy's busy /clock subscription.

Every rclpy node owns a ``rclpy.time_source.TimeSource``. When the ``use_sim_time`` parameter
is true (at start, or set later with ``ros2 param set``) it subscribes /clock through
``TimeSource._subscribe_to_clock_topic``, which calls ``create_subscription`` without
``event_callbacks``: the subscription gets rclpy's default QoS event handlers (incompatible QoS,
incompatible type). With rclpy 7.1.6 and rmw_fastrtps_cpp 8.4.3 every /clock message then wakes
the executor's wait over and over with nothing ready, until a worker thread has taken the
message: while its take is queued the subscription leaves the wait set, its two event handlers
stay in it, and the reader's status condition (raised by the unread message) wakes them without
an event being ready. No /clock traffic, no spinning; but a MultiThreadedExecutor whose workers
are busy (a control tick, the simulator) spins for as long as they are: measured ~4,000-8,000
empty waits/s and ~0.7 s CPU per s (tests/test_sim_time.py), the spin thread holding the GIL
and starving the rest of the process. ``ea_nav_ros.qos`` turns the handlers off for the
project's own publishers and subscriptions for the same reason.

:class:`QuietTimeSource` is the same TimeSource whose /clock subscription has no event
handlers; :func:`use_quiet_time_source` swaps it in for a node's own, right after
``Node.__init__``. ``use_sim_time`` stays an ordinary parameter: overrides, ``--ros-args -p``,
parameter files and run-time changes all work as before (the swapped-in source re-reads the
parameter and handles later changes the same way rclpy's does). What is lost is rclpy's
warning about an incompatible /clock publisher, which cannot happen with this best-effort,
volatile subscription (compatible with every reliability and durability).
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time_source import CLOCK_TOPIC, TimeSource
from rosgraph_msgs.msg import Clock as ClockMsg

from ea_nav_ros.qos import QUIET_SUB

__all__ = ['QuietTimeSource', 'use_quiet_time_source']

# rclpy's own /clock QoS (rclpy/time_source.py)
CLOCK_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)


class QuietTimeSource(TimeSource):
    """rclpy's TimeSource, subscribing /clock without the QoS event handlers."""

    def _subscribe_to_clock_topic(self) -> None:
        if self._clock_sub is None:
            node = self._get_node()
            if node is not None:
                self._clock_sub = node.create_subscription(
                    ClockMsg, CLOCK_TOPIC, self.clock_callback, CLOCK_QOS, **QUIET_SUB
                )

    @property
    def clock_subscription(self):
        """The /clock subscription while sim time is on, else ``None``."""
        return self._clock_sub


def use_quiet_time_source(node: Node) -> QuietTimeSource:
    """Give ``node`` a :class:`QuietTimeSource` in place of rclpy's; call after ``__init__``.

    The old source's /clock subscription (if ``use_sim_time`` was set at start) and its
    parameter callback are removed; the new one reads ``use_sim_time`` now and on every change.
    Idempotent; returns the node's time source.
    """
    old = node._time_source  # rclpy sets it in Node.__init__; there is no public setter
    if isinstance(old, QuietTimeSource):
        return old
    node.remove_on_set_parameters_callback(old._on_parameter_event)
    old.detach_node()  # destroys its /clock subscription, if any
    new = QuietTimeSource()
    new._last_time_set = old._last_time_set  # a /clock already heard stays the time
    new.attach_node(node)  # reads use_sim_time, subscribes /clock if true, watches changes
    new.attach_clock(node.get_clock())
    node._time_source = new
    return new
