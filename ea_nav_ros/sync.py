"""Approximate-time pairing of RGB and depth frames by their header stamps (pure Python).

A camera driver publishes colour and depth on separate topics whose stamps rarely agree to the
nanosecond; the node needs the newest RGB frame that has a depth frame taken within ``slop_s`` of
it. This module holds that logic without ROS so that it can be tested on hand-made stamps.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass
from typing import Any

__all__ = ['Frame', 'FramePair', 'RgbDepthPairer']


@dataclass(frozen=True)
class Frame:
    """One decoded image with its header stamp and the node-clock time it arrived."""

    stamp_ns: int  # header.stamp, nanoseconds
    arrival_ns: int  # node clock when the callback ran, nanoseconds
    data: Any  # decoded image (numpy array)


@dataclass(frozen=True)
class FramePair:
    rgb: Frame
    depth: Frame

    @property
    def stamp_ns(self) -> int:
        """The pair's stamp: the RGB frame's (the policy's observation time)."""
        return self.rgb.stamp_ns

    @property
    def newest_arrival_ns(self) -> int:
        """Arrival time of the later of the two frames (start of frame-to-command latency)."""
        return max(self.rgb.arrival_ns, self.depth.arrival_ns)

    @property
    def skew_ns(self) -> int:
        return abs(self.rgb.stamp_ns - self.depth.stamp_ns)


class RgbDepthPairer:
    """Keeps the last ``queue_size`` frames of each stream and the newest matched pair.

    Matching rule: when a frame arrives, it is paired with the frame of the other stream whose
    stamp is closest to its own, if that difference is at most ``slop_s``; ties go to the newer
    frame. A pair replaces the current one only if its RGB stamp is not older, so a late depth
    frame cannot roll the observation back in time. Frames arriving with a stamp older than the
    newest one of their stream are kept (drivers reorder little) but cannot produce an older pair.
    """

    def __init__(self, slop_s: float = 0.05, queue_size: int = 8) -> None:
        if not slop_s >= 0.0:
            raise ValueError(f'sync slop must be >= 0 s, got {slop_s!r}')
        if queue_size < 1:
            raise ValueError(f'sync queue_size must be >= 1, got {queue_size!r}')
        self.slop_ns = int(round(slop_s * 1e9))
        self._rgb: deque[Frame] = deque(maxlen=queue_size)
        self._depth: deque[Frame] = deque(maxlen=queue_size)
        self._pair: FramePair | None = None

    @property
    def slop_s(self) -> float:
        return self.slop_ns * 1e-9

    @slop_s.setter
    def slop_s(self, value: float) -> None:
        if not value >= 0.0:
            raise ValueError(f'sync slop must be >= 0 s, got {value!r}')
        self.slop_ns = int(round(value * 1e9))

    @property
    def pair(self) -> FramePair | None:
        """The newest matched pair, or ``None`` before the first match (or after ``reset``)."""
        return self._pair

    @property
    def latest_rgb(self) -> Frame | None:
        return self._rgb[-1] if self._rgb else None

    @property
    def latest_depth(self) -> Frame | None:
        return self._depth[-1] if self._depth else None

    def add_rgb(self, frame: Frame) -> FramePair | None:
        """Store an RGB frame; returns the new pair if this frame produced one."""
        self._rgb.append(frame)
        match = self._closest(self._depth, frame.stamp_ns)
        return self._offer(FramePair(frame, match)) if match is not None else None

    def add_depth(self, frame: Frame) -> FramePair | None:
        """Store a depth frame; returns the new pair if this frame produced one."""
        self._depth.append(frame)
        match = self._closest(self._rgb, frame.stamp_ns)
        return self._offer(FramePair(match, frame)) if match is not None else None

    def reset(self) -> None:
        """Forget every frame and the pair (after a backwards time jump)."""
        self._rgb.clear()
        self._depth.clear()
        self._pair = None

    def _closest(self, frames: deque[Frame], stamp_ns: int) -> Frame | None:
        best: Frame | None = None
        best_dt = self.slop_ns + 1
        for candidate in frames:  # oldest first, so '<=' lets the newer one win a tie
            dt = abs(candidate.stamp_ns - stamp_ns)
            if dt <= best_dt:
                best, best_dt = candidate, dt
        return best if best_dt <= self.slop_ns else None

    def _offer(self, pair: FramePair) -> FramePair | None:
        if self._pair is not None and pair.rgb.stamp_ns < self._pair.rgb.stamp_ns:
            return None
        if (
            self._pair is not None
            and pair.rgb.stamp_ns == self._pair.rgb.stamp_ns
            and pair.skew_ns > self._pair.skew_ns
        ):
            return None
        self._pair = pair
        return pair
