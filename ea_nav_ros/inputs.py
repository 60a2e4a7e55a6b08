"""The node's view of its inputs: what arrived when, what was malformed, and clock jumps.

Pure Python bookkeeping, tested without DDS; the node calls it under its state lock (nothing
here locks). What makes a tick's inputs unusable is decided by
``ea_nav_core.control.stale_reasons``; this module only supplies the ages and reasons it reads.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ea_nav_core.control import InputState, stale_reasons
from msg_adapters.topics import TOPIC_CAMERA_INFO, TOPIC_DEPTH, TOPIC_GOAL, TOPIC_ODOM

__all__ = ['MALFORMED_LOG_PERIOD_S', 'TIME_JUMP_MIN_S', 'ClockWatch', 'InputBook', 'InputTopic']

MALFORMED_LOG_PERIOD_S = 2.0  # per topic, so a burst of bad messages cannot flood the log
# Callbacks read the clock under the state lock, so the readings they compare are ordered; a
# step back larger than this is a real jump (a bag loop, a simulator reset), not clock jitter.
TIME_JUMP_MIN_S = 0.001


@dataclass
class InputTopic:
    """What the node knows about one input topic."""

    name: str
    stamp_ns: int | None = None  # header stamp of the last good message
    received: int = 0  # messages seen (good or malformed)
    malformed: int = 0
    malformed_reason: str | None = None  # set while the last message was malformed
    last_log_s: float = -math.inf  # monotonic time of the last malformed-message warning


class InputBook:
    """The node's input topics (relative names; RGB raw or compressed) and their state."""

    def __init__(self, rgb_topic: str) -> None:
        self.rgb_topic = rgb_topic
        names = (rgb_topic, TOPIC_DEPTH, TOPIC_CAMERA_INFO, TOPIC_ODOM, TOPIC_GOAL)
        self.topics = {name: InputTopic(name) for name in names}

    def __getitem__(self, name: str) -> InputTopic:
        return self.topics[name]

    def good(self, name: str, stamp_ns: int | None) -> None:
        """A message decoded: count it, clear the malformed flag, keep ``stamp_ns`` if given."""
        topic = self.topics[name]
        if stamp_ns is not None:
            topic.stamp_ns = stamp_ns
        topic.malformed_reason = None
        topic.received += 1

    def malformed(self, name: str, exc: Exception, now_s: float) -> str | None:
        """A message that did not decode; returns the warning to log, at most one per topic
        every MALFORMED_LOG_PERIOD_S of ``now_s`` (monotonic seconds), else None."""
        topic = self.topics[name]
        reason = ' '.join(str(exc).split()) or type(exc).__name__
        topic.received += 1
        topic.malformed += 1
        topic.malformed_reason = reason
        if now_s - topic.last_log_s < MALFORMED_LOG_PERIOD_S:
            return None
        topic.last_log_s = now_s
        return (
            f'malformed message on {name} ({topic.malformed} so far): {reason}; '
            'publishing zero velocity until a good one arrives'
        )

    def in_order(self, name: str, stamp_ns: int, sensor_timeout_s: float) -> bool:
        """False for a message a little older than the newest one seen (reentrant callbacks
        can finish out of order); a jump back beyond ``sensor_timeout_s`` is a new timeline."""
        newest = self.topics[name].stamp_ns
        if newest is None or stamp_ns >= newest:
            return True
        return newest - stamp_ns > sensor_timeout_s * 1e9

    def forget_stamps(self) -> None:
        """After a backwards clock jump: every input counts as not received yet."""
        for topic in self.topics.values():
            topic.stamp_ns = None

    def stale_reasons(self, now_ns: int, settings, rgb_depth_paired: bool) -> list[str]:
        """Why this tick's inputs cannot be used (``ea_nav_core.control.stale_reasons``);
        ``settings``: the node's ``NodeSettings``. Camera info is optional: only a malformed
        one stops the robot."""
        inputs = []
        for name in (self.rgb_topic, TOPIC_DEPTH, TOPIC_ODOM, TOPIC_CAMERA_INFO):
            topic = self.topics[name]
            age_s = None if topic.stamp_ns is None else (now_ns - topic.stamp_ns) * 1e-9
            inputs.append(
                InputState(name, age_s, topic.malformed_reason, name != TOPIC_CAMERA_INFO)
            )
        return stale_reasons(
            inputs,
            settings.sensor_timeout,
            rgb_depth_paired=rgb_depth_paired,
            sync_slop_s=settings.sync_slop,
        )

    def ages(self, now_ns: int) -> dict[str, str]:
        """Diagnostic values ``age_s.<topic>`` [s] (``missing`` before the first message)."""
        return {
            f'age_s.{name}': (
                'missing' if topic.stamp_ns is None else f'{(now_ns - topic.stamp_ns) * 1e-9:.3f}'
            )
            for name, topic in self.topics.items()
            if name != TOPIC_GOAL
        }


class ClockWatch:
    """Notices the node clock going backwards (a bag played again, a simulator reset)."""

    def __init__(self) -> None:
        self._last_ns: int | None = None
        self.jumps = 0

    def note(self, now_ns: int) -> float | None:
        """Record a clock reading [ns]; returns the size [s] of a backwards jump, else None."""
        last = self._last_ns
        self._last_ns = now_ns if last is None else max(now_ns, last)
        if last is None or last - now_ns <= TIME_JUMP_MIN_S * 1e9:
            return None
        self._last_ns = now_ns
        self.jumps += 1
        return (last - now_ns) * 1e-9
