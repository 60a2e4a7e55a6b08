"""When the node's aggregated diagnostic status goes out, and the input rates it reports.

diagnostic_msgs conventions (as diagnostic_updater keeps them): one ``DiagnosticStatus`` per
task, named ``<node>: <task>`` (``msg_adapters.topics.DIAGNOSTIC_NAME``, ``ea_nav: navigation``),
with a ``hardware_id``, a level, a one-line message and key/value pairs, published about once a
second. :class:`StatusThrottle` publishes it every ``period_s`` (on the watchdog's clock: wall
time on a robot, so a stalled /clock cannot silence it; the node clock in the deterministic
replay) and at once when the level, the state or the cause changes (diagnostic_updater's
``force_update``), so a stop is visible on /diagnostics in the control period it starts.
:class:`InputRates` gives each input's arrival rate [Hz] over a window, the way
diagnostic_updater's frequency status does. Pure Python, no rclpy; the node calls both.
"""

from __future__ import annotations

import re
import threading
from collections import deque

from msg_adapters.topics import TOPIC_GOAL

__all__ = [
    'DEFAULT_DIAGNOSTIC_PERIOD_S',
    'DiagnosticsReport',
    'RATE_WINDOW_S',
    'InputRates',
    'StatusThrottle',
    'cause_of',
]

DEFAULT_DIAGNOSTIC_PERIOD_S = 1.0  # the ``diagnostic_period`` parameter's default
RATE_WINDOW_S = 5.0  # input rates are averaged over this much node time
_NUMBER = re.compile(r'[-+]?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?')


def cause_of(message: str) -> str:
    """The message with its numbers masked: 'depth stale (0.61 s old)' and '(0.72 s old)' are
    the same cause, 'depth stale' and 'odom stale' are not."""
    return _NUMBER.sub('#', message)


class StatusThrottle:
    """Decides which calls publish: the first, one every ``period_s`` [s] of the caller's
    clock, every one whose (level, state, cause) differs from the last published, and the
    next one after :meth:`force`. ``period_s`` 0: every call. Thread-safe (the tick and the
    watchdog call it).

    ``slack_s``: a call this much early still counts as due (ticks come on a grid, so a 1 s
    period at 10 Hz publishes every 10th tick, not every 11th)."""

    def __init__(self, period_s: float, slack_s: float = 0.0) -> None:
        self.period_ns = int(max(0.0, period_s) * 1e9)
        self.slack_ns = int(max(0.0, slack_s) * 1e9)
        self._lock = threading.Lock()
        self._last_ns: int | None = None
        self._last_key: tuple | None = None
        self._forced = False
        self.published = 0
        self.forced = 0  # publications before their period was due (changes, force())

    def force(self) -> None:
        """The next call publishes (a parameter changed: show the new values at once)."""
        with self._lock:
            self._forced = True

    def due(self, level, state, message: str, now_ns: int, force: bool = False) -> bool:
        """True when this status is to be published now (then it counts as published)."""
        key = (int(level), str(state), cause_of(message))
        with self._lock:
            last = self._last_ns
            periodic = (
                last is None
                or now_ns < last  # the clock went back (a bag loop): start again
                or now_ns - last >= self.period_ns - self.slack_ns
            )
            changed = key != self._last_key
            if not (periodic or changed or force or self._forced):
                return False
            self.forced += not periodic
            self.published += 1
            self._last_ns, self._last_key, self._forced = now_ns, key, False
            return True


class InputRates:
    """Arrival rates [Hz] from message counts sampled every control tick, over the last
    ``window_s`` [s] of node time (less just after start)."""

    def __init__(self, window_s: float = RATE_WINDOW_S) -> None:
        self.window_ns = int(window_s * 1e9)
        self._samples: deque[tuple[int, dict[str, int]]] = deque()

    def note_inputs(self, now_ns: int, book, ticks: int) -> None:
        """One sample of an ``ea_nav_ros.inputs.InputBook``'s received counts (the goal
        topic left out) and of the completed control ticks (``rate_hz.control_tick``)."""
        counts = {name: t.received for name, t in book.topics.items() if name != TOPIC_GOAL}
        self.note(now_ns, {**counts, 'control_tick': ticks})

    def note(self, now_ns: int, counts: dict[str, int]) -> None:
        """One sample of the running counts (messages received per topic so far)."""
        samples = self._samples
        if samples and now_ns <= samples[-1][0]:
            if now_ns < samples[-1][0]:
                samples.clear()  # the clock went back: the old samples are another timeline
            else:
                samples.pop()
        samples.append((now_ns, dict(counts)))
        while len(samples) > 2 and now_ns - samples[1][0] >= self.window_ns:
            samples.popleft()

    def values(self) -> dict[str, str]:
        """``rate_hz.<topic>`` for each counted topic (``n/a`` before two samples) and
        ``rate_window_s``, the span they are averaged over."""
        if not self._samples:
            return {}
        (t0, first), (t1, last) = self._samples[0], self._samples[-1]
        span_s = (t1 - t0) * 1e-9
        out = {}
        for name, count in last.items():
            rate = (count - first.get(name, 0)) / span_s if span_s > 0 else None
            out[f'rate_hz.{name}'] = 'n/a' if rate is None else f'{rate:.2f}'
        out['rate_window_s'] = f'{span_s:.2f}'
        return out


class DiagnosticsReport:
    """The node's status publication (a mixin of ``ea_nav_ros.node.EANavNode``): the tick's
    key/value pairs, through the node's :class:`StatusThrottle` (``self._status``)."""

    def _publish_status(self, level, state, message, now_ns, ages, tick) -> None:
        """Publish the aggregated status when :meth:`StatusThrottle.due`; ``tick``: (plan,
        cmd, tick_s, frame_latency_s) of the control tick."""
        # the period runs on the watchdog's clock (wall time on a robot: a stalled /clock
        # must not silence the status), the stamp is the node clock's
        if not self._status.due(level, state, message, self._watchdog_now(now_ns)):
            return
        from ea_nav_ros.outputs import tick_values

        plan, cmd, tick_s, frame_latency_s = tick
        with self._lock:
            values = tick_values(
                cmd,
                state,
                plan,
                tick_s=tick_s,
                frame_latency_s=frame_latency_s,
                latencies=self._latencies,
                intrinsics=self._intrinsics,
                goal_base=self._goal.goal_base,
                time_jumps=self._clock_watch.jumps,
                watchdog_trips=self._watchdog.trips,
                embodiment=self._settings.embodiment,
            )
            values = {**ages, **self._rates.values(), **values}
        self._outputs.publish_diagnostics(level, message, values, now_ns)
