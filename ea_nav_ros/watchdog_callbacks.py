"""The ea_nav node's watchdog timer (a mixin of ``ea_nav_ros.node.EANavNode``).

It runs every half control period on wall time (a steady-clock timer, unless the replay asks for
the node clock): while the control loop has lapsed it publishes zero every control period with
a WARN saying why (a tick that overran, a ``/clock`` that stalled or never came), and twice a
second it checks that no other node publishes on the node's cmd_vel. The rules themselves are
``ea_nav_ros.watchdog`` (``TickWatchdog``, ``ClockStall``).
"""

from __future__ import annotations

import time

__all__ = ['WatchdogCallbacks']


class WatchdogCallbacks:
    """The watchdog timer callback and the cmd_vel publisher check."""

    def _watchdog_now(self, node_ns: int | None = None) -> int:
        """The watchdog's clock [ns]: wall (monotonic), or the node clock (``watchdog_clock``)."""
        if self._wall_watchdog:
            return time.monotonic_ns()
        return self.get_clock().now().nanoseconds if node_ns is None else node_ns

    def _on_watchdog(self) -> None:
        """Every half control period, on wall time (steady clock): while the control loop has
        lapsed (a tick overran, or no tick came: /clock stalled or never came), a zero command
        and a WARN every control period; also the cmd_vel publisher check."""
        if not self._timer_gate.enter():
            return
        try:
            wall_ns = time.monotonic_ns()
            node_ns = self.get_clock().now().nanoseconds
            stall_s = self._clock_stall.note(node_ns, wall_ns)
            self._check_cmd_vel_peers(wall_ns)
            new = self._watchdog.check(self._watchdog_now(node_ns))
            reason = self._watchdog.reason
            if reason is None:
                return
            if self._wall_watchdog and self.get_clock().ros_time_is_active:
                if node_ns == 0:
                    reason += '; use_sim_time is true and no /clock has arrived'
                elif stall_s >= self._settings.control_period_s:
                    reason += (
                        f'; use_sim_time is true and the node clock has not advanced for '
                        f'{stall_s:.3f} s: /clock stalled?'
                    )
            self._watchdog_reason = reason
            if new is not None:
                self.get_logger().error(f'watchdog: {reason}; publishing zero velocity')
            if new is not None or wall_ns - self._watchdog_zero_ns >= 0.9 * self.control_period_ns:
                self._watchdog_zero_ns = wall_ns
                self.publish_zero(f'watchdog: {reason}; zero velocity published', 'watchdog_stop')
        finally:
            self._timer_gate.leave()

    def _check_cmd_vel_peers(self, wall_ns: int) -> None:
        """Twice a second: does another node publish on our cmd_vel? Then the ticks stop the
        robot with a WARN naming the publishers, until it is gone (two commanders interleave
        their commands; neither may drive)."""
        if wall_ns - self._peers_checked_ns < 500_000_000:
            return
        self._peers_checked_ns = wall_ns
        topic = self._outputs.cmd_vel.topic_name
        infos = self.get_publishers_info_by_topic(topic)
        reason = None
        if len(infos) > 1:
            names = sorted(f'{i.node_namespace.rstrip("/")}/{i.node_name}' for i in infos)
            reason = (
                f'{topic} has {len(infos)} publishers ({", ".join(names)}): another node '
                'commands the robot; zero velocity until ea_nav is the only one'
            )
        with self._lock:
            changed, self._cmd_vel_peers = reason != self._cmd_vel_peers, reason
        if changed and reason is not None:
            self.get_logger().warn(reason)
        elif changed:
            self.get_logger().info(f'{topic}: ea_nav is its only publisher again')
