"""Deadline bookkeeping for the policy tick (pure Python, used by the node's watchdog timer).

A TurtleBot 3 driver repeats the last Twist until its firmware heartbeat lapses, so a policy
tick that stalls (a slow GPU call, a hung model) or a control timer that stops firing (no
/clock under ``use_sim_time``, a paused /clock) must not leave an old command in force. The
node records when each tick starts and ends here; a timer of its own (on the steady clock, so
it fires whatever /clock does) asks :meth:`TickWatchdog.check` and publishes zero velocity, at
the control rate, for as long as :attr:`TickWatchdog.lapsed` holds.

Times are whatever clock the caller passes [ns]: the node passes wall (monotonic) time. Only a
driver that steps the node's clock itself tick by tick (the deterministic bag replay) passes
the node clock, so that a slow machine cannot trip the watchdog and change what it records.

:class:`ClockStall` tells the watchdog's reason *why* no tick came: the node clock stopped.
"""

from __future__ import annotations

import threading

__all__ = ['ClockStall', 'TickWatchdog']


class TickWatchdog:
    """Thread-safe record of the control loop's progress against a deadline [s].

    ``start_ns``: when the node started; it counts as a completed tick, so a node whose timer
    never fires lapses too. ``None``: nothing is watched until the first tick finishes.
    """

    def __init__(self, deadline_s: float, start_ns: int | None = None) -> None:
        self.deadline_s = float(deadline_s)
        self._lock = threading.Lock()
        self._running_since_ns: int | None = None
        self._last_done_ns: int | None = None if start_ns is None else int(start_ns)
        self._overran = False  # the running tick passed its deadline: drop its command
        self._reason: str | None = None  # set while lapsed
        self.trips = 0  # lapses reported

    @property
    def lapsed(self) -> bool:
        """True from a reported lapse until the next tick finishes (or :meth:`reset`)."""
        with self._lock:
            return self._reason is not None

    @property
    def reason(self) -> str | None:
        """The lapse's reason as :meth:`check` last worded it, while lapsed."""
        with self._lock:
            return self._reason

    def tick_started(self, now_ns: int) -> None:
        with self._lock:
            self._running_since_ns = int(now_ns)
            self._overran = False

    def tick_finished(self, now_ns: int) -> bool:
        """Mark the tick done (clears a lapse); True when it overran (its command must not be
        published)."""
        with self._lock:
            self._running_since_ns = None
            self._last_done_ns = int(now_ns)
            self._reason = None
            overran, self._overran = self._overran, False
            return overran

    def reset(self, now_ns: int | None = None) -> None:
        """Forget the readings (after a backwards jump of the clock passed in); ``now_ns``
        counts as a completed tick."""
        with self._lock:
            self._last_done_ns = None if now_ns is None else int(now_ns)
            self._running_since_ns = None
            self._reason = None
            self._overran = False

    def check(self, now_ns: int) -> str | None:
        """The reason when a lapse starts now (reported once), else ``None``; while it lasts,
        :attr:`lapsed` is True and :attr:`reason` has the current wording."""
        with self._lock:
            reason = None
            if self._running_since_ns is not None:
                running_s = (int(now_ns) - self._running_since_ns) * 1e-9
                if running_s > self.deadline_s:
                    reason = (
                        f'policy tick overran its deadline: running for {running_s:.3f} s '
                        f'> {self.deadline_s:.3f} s'
                    )
                    self._overran = True
            elif self._last_done_ns is not None:
                gap_s = (int(now_ns) - self._last_done_ns) * 1e-9
                if gap_s > self.deadline_s:
                    reason = (
                        f'no policy tick completed for {gap_s:.3f} s '
                        f'> deadline {self.deadline_s:.3f} s'
                    )
            if reason is None:
                return None
            new = self._reason is None
            self._reason = reason
            if not new:
                return None
            self.trips += 1
            return reason


class ClockStall:
    """How long [s] the node clock has not advanced, measured on wall time."""

    def __init__(self) -> None:
        self._node_ns: int | None = None
        self._since_wall_ns = 0

    def note(self, node_ns: int, wall_ns: int) -> float:
        """Record a reading of both clocks; returns the wall seconds since the node clock last
        moved (0.0 when it moved now)."""
        if self._node_ns is None or node_ns != self._node_ns:
            self._node_ns = node_ns
            self._since_wall_ns = wall_ns
            return 0.0
        return (wall_ns - self._since_wall_ns) * 1e-9
