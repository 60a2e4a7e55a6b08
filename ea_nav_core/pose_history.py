"""Recent odometry poses by stamp: the pose the body had when a sensor frame was taken.

The depth guard (``ea_nav_core.safety``) places a depth frame's points in the odometry frame
with the pose at the frame's stamp. On a robot the newest odometry is newer than the newest
depth frame (the simulator bridge: 30 Hz odometry, 15 Hz depth, plus transport), and a body
turning at 1 rad/s turns 4 degrees in 67 ms, which puts a point 1 m away 7 cm off: more than the
guard's margin. Poses are (x [m], y [m], yaw [rad]) in odom; stamps are integer nanoseconds.
"""

from __future__ import annotations

from collections import deque

from ea_nav_core.frames import wrap_angle

__all__ = ['PoseHistory']

Pose = tuple[float, float, float]


class PoseHistory:
    """The poses of the last ``horizon_s`` seconds; :meth:`at` interpolates between them."""

    def __init__(self, horizon_s: float = 2.0) -> None:
        if not horizon_s > 0:
            raise ValueError(f'horizon_s must be > 0, got {horizon_s!r}')
        self.horizon_ns = int(horizon_s * 1e9)
        self._poses: deque[tuple[int, Pose]] = deque()

    def __len__(self) -> int:
        return len(self._poses)

    def clear(self) -> None:
        self._poses.clear()

    def add(self, stamp_ns: int, pose: Pose) -> None:
        """A new pose; one older than the newest held starts the history afresh (time went
        back: a bag loop, a simulator reset)."""
        stamp_ns = int(stamp_ns)
        if self._poses and stamp_ns < self._poses[-1][0]:
            self._poses.clear()
        self._poses.append((stamp_ns, tuple(float(v) for v in pose)))
        while self._poses[0][0] < stamp_ns - self.horizon_ns:
            self._poses.popleft()

    def at(self, stamp_ns: int, tolerance_ns: int) -> Pose | None:
        """The pose at ``stamp_ns``: linear between the two poses around it (yaw the short way
        round); the nearest end pose when the stamp lies outside the history by at most
        ``tolerance_ns``; else None (the caller decides what to use instead)."""
        if not self._poses:
            return None
        stamp_ns = int(stamp_ns)
        first, last = self._poses[0], self._poses[-1]
        if stamp_ns <= first[0]:
            return first[1] if first[0] - stamp_ns <= tolerance_ns else None
        if stamp_ns >= last[0]:
            return last[1] if stamp_ns - last[0] <= tolerance_ns else None
        newer = next(i for i, (t, _) in enumerate(self._poses) if t >= stamp_ns)
        (t0, p0), (t1, p1) = self._poses[newer - 1], self._poses[newer]
        f = (stamp_ns - t0) / (t1 - t0)
        return (
            p0[0] + f * (p1[0] - p0[0]),
            p0[1] + f * (p1[1] - p0[1]),
            float(wrap_angle(p0[2] + f * float(wrap_angle(p1[2] - p0[2])))),
        )
