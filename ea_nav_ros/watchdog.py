"""Deadline bookkeeping for the policy tick (pure Python, used by the node's watchdog timer).

A TurtleBot 3 driver repeats the last Twist until its firmware heartbeat lapses, so a policy
tick that stalls (a slow GPU call, a hung model) must not leave an old command in force. The
node records when each tick starts and ends here; a timer in its own callback group asks
:meth:`TickWatchdog.check` and publishes zero velocity when it returns a reason.

Every time is the node clock [ns]: wall time on a robot, /clock under ``use_sim_time``. In a
simulator the simulated robot keeps moving while a tick hangs, so sim time is the right measure
there; a deterministic bag replay holds /clock still during a tick, so a slow CI machine cannot
trip the watchdog and change the recorded commands.
"""

from __future__ import annotations

import threading

__all__ = ['TickWatchdog']


class TickWatchdog:
    """Thread-safe record of the control loop's progress against a deadline [s]."""

    def __init__(self, deadline_s: float) -> None:
        self.deadline_s = float(deadline_s)
        self._lock = threading.Lock()
        self._running_since_ns: int | None = None
        self._last_done_ns: int | None = None
        self._overran = False
        self.trips = 0  # how many times check() has reported a lapse

    def tick_started(self, now_ns: int) -> None:
        with self._lock:
            self._running_since_ns = int(now_ns)
            self._overran = False

    def tick_finished(self, now_ns: int) -> bool:
        """Mark the tick done; True when it overran (its command must not be published)."""
        with self._lock:
            self._running_since_ns = None
            self._last_done_ns = int(now_ns)
            overran, self._overran = self._overran, False
            return overran

    def reset(self) -> None:
        """Forget the clock readings (after a backwards clock jump)."""
        with self._lock:
            self._last_done_ns = None
            if self._running_since_ns is not None:
                self._running_since_ns = None

    def check(self, now_ns: int) -> str | None:
        """A reason to stop the robot now, or ``None``. Reports a lapse once until it clears."""
        with self._lock:
            if self._overran:
                return None
            reason = None
            if self._running_since_ns is not None:
                running_s = (int(now_ns) - self._running_since_ns) * 1e-9
                if running_s > self.deadline_s:
                    reason = (
                        f'policy tick overran its deadline: running for {running_s:.3f} s '
                        f'> {self.deadline_s:.3f} s'
                    )
            elif self._last_done_ns is not None:
                gap_s = (int(now_ns) - self._last_done_ns) * 1e-9
                if gap_s > self.deadline_s:
                    reason = (
                        f'no policy tick completed for {gap_s:.3f} s '
                        f'> deadline {self.deadline_s:.3f} s'
                    )
            if reason is not None:
                self._overran = True
                self.trips += 1
            return reason
