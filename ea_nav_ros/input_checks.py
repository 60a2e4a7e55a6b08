"""Plausibility checks on decoded inputs, beyond what the message adapters can know.

A message can decode cleanly and still be useless or dangerous to plan on: a depth image with no
valid pixel, a frame stamped far in the future, RGB and depth of different views, an RGB/depth
pair that stopped being renewed, an odometry pose that jumped a kilometre. Each check returns
the reason (a sentence naming the value found and the limit) or ``None``; the node turns a
reason into a malformed input or a stale reason, so the robot stops with a WARN that names it.

Pure Python and numpy, no rclpy; tested without DDS. The limits are decisions, noted here:

* ``MAX_INPUT_PIXELS``: a 4K UHD frame (3840 x 2160). The policy resizes every frame to a few
  hundred pixels a side; a larger frame only costs decode time (an 8000 x 8000 PNG of 197 kB
  took seconds), so it is refused from its header, before decoding.
* ``MAX_DEPTH_M``: 100 m. No RGB-D camera the node supports reaches that far; larger values
  (1e30 m) are no return, like 0, NaN and inf.
* ``ASPECT_TOLERANCE``: RGB and depth may differ in resolution (a RealSense publishes colour at
  1280 x 720 and depth at 848 x 480) but not in aspect ratio, which means a different view.
* ``MAX_ODOM_SPEED_MPS`` + ``ODOM_JUMP_SLACK_M``: odometry may move at most 0.5 m + 5 m/s x the
  time between two messages (the fastest supported robot, a Go2, runs under 4 m/s). A pose that
  jumps further is refused; if the new poses stay consistent for ``ODOM_RESTART_S`` (a driver
  that restarted its odometry at the origin) they are accepted as a new odometry start.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    'ASPECT_TOLERANCE',
    'MAX_DEPTH_M',
    'MAX_GOAL_DISTANCE_M',
    'MAX_INPUT_PIXELS',
    'MAX_ODOM_SPEED_MPS',
    'ODOM_JUMP_SLACK_M',
    'ODOM_RESTART_S',
    'OdometryGuard',
    'clean_depth',
    'future_stamp_problem',
    'pair_problem',
]

MAX_INPUT_PIXELS = 3840 * 2160
MAX_DEPTH_M = 100.0
ASPECT_TOLERANCE = 0.02  # relative difference of width / height
MAX_ODOM_SPEED_MPS = 5.0
ODOM_JUMP_SLACK_M = 0.5
ODOM_RESTART_S = 1.0
MAX_GOAL_DISTANCE_M = 10_000.0  # a local planner; a goal beyond 10 km is a unit or frame error


def clean_depth(depth: np.ndarray) -> str | None:
    """Marks depth beyond ``MAX_DEPTH_M`` as no return (NaN, in place); the reason when no
    pixel is left in (0, MAX_DEPTH_M] m, else None."""
    with np.errstate(invalid='ignore'):
        far = depth > MAX_DEPTH_M
    if far.any():
        depth[far] = np.nan
    with np.errstate(invalid='ignore'):
        valid = int(np.count_nonzero(depth > 0))  # NaN compares False
    if valid == 0:
        return (
            f'depth image {depth.shape[1]} x {depth.shape[0]} has no valid pixel (every value '
            f'is NaN, inf, <= 0 or > {MAX_DEPTH_M:g} m)'
        )
    return None


def future_stamp_problem(stamp_ns: int, now_ns: int, tolerance_s: float) -> str | None:
    """A header stamp more than ``tolerance_s`` ahead of the node clock ``now_ns`` (0: the
    node has no time yet, nothing to compare with)."""
    if now_ns <= 0:
        return None
    ahead_s = (stamp_ns - now_ns) * 1e-9
    if ahead_s > tolerance_s:
        return (
            f'header.stamp is {ahead_s:.3f} s ahead of the node clock (more than sensor_timeout '
            f'{tolerance_s:.3f} s): clocks out of sync?'
        )
    return None


def _aspect(shape) -> float:
    return shape[1] / shape[0]


def pair_problem(pair, now_ns: int, sensor_timeout_s: float, slop_s: float, rgb, depth):
    """Why the newest RGB/depth ``pair`` (``ea_nav_ros.sync.FramePair``) cannot be planned on,
    or None. ``rgb``/``depth``: the newest frame of each stream (``Frame`` or None), for the
    reason. A pair older than ``sensor_timeout_s`` means fresh frames stopped pairing."""
    if pair is None:
        return None
    a, b = pair.rgb.data.shape, pair.depth.data.shape
    if abs(_aspect(a) / _aspect(b) - 1.0) > ASPECT_TOLERANCE:
        return (
            f'RGB {a[1]} x {a[0]} and depth {b[1]} x {b[0]} differ in aspect ratio '
            f'({_aspect(a):.3f} vs {_aspect(b):.3f}): not the same view'
        )
    age_s = (now_ns - pair.stamp_ns) * 1e-9
    if abs(age_s) <= sensor_timeout_s:
        return None
    why = ''
    if rgb is not None and depth is not None:
        skew_s = abs(rgb.stamp_ns - depth.stamp_ns) * 1e-9
        why = (
            f'; the newest RGB and depth stamps differ by {skew_s:.3f} s '
            f'(sync_slop {slop_s:.3f} s)'
        )
    return (
        f'no fresh RGB/depth pair: the newest pair is {age_s:.3f} s old > sensor_timeout '
        f'{sensor_timeout_s:.3f} s{why}'
    )


class OdometryGuard:
    """Refuses odometry poses that jump further than the robot can drive (module docstring)."""

    def __init__(self) -> None:
        self._last: tuple[float, float, int] | None = None  # x, y, stamp of the accepted pose
        self._candidate: tuple[float, float, int, int] | None = None  # x, y, stamp, since

    def reset(self) -> None:
        self._last = None
        self._candidate = None

    @staticmethod
    def _allowed_m(dt_ns: int) -> float:
        return ODOM_JUMP_SLACK_M + MAX_ODOM_SPEED_MPS * abs(dt_ns) * 1e-9

    def check(self, x: float, y: float, stamp_ns: int) -> tuple[str | None, bool]:
        """(reason to refuse, restarted): ``restarted`` is True when a jumped pose has stayed
        consistent for ``ODOM_RESTART_S`` and is now accepted as a new odometry start."""
        last = self._last
        if last is None:
            self._last = (x, y, stamp_ns)
            return None, False
        jump = math.hypot(x - last[0], y - last[1])
        if jump <= self._allowed_m(stamp_ns - last[2]):
            self._last = (x, y, stamp_ns)
            self._candidate = None
            return None, False
        cand = self._candidate
        if cand is not None and math.hypot(x - cand[0], y - cand[1]) <= self._allowed_m(
            stamp_ns - cand[2]
        ):
            if (stamp_ns - cand[3]) * 1e-9 >= ODOM_RESTART_S:
                self._last = (x, y, stamp_ns)
                self._candidate = None
                return None, True
            self._candidate = (x, y, stamp_ns, cand[3])
        else:
            self._candidate = (x, y, stamp_ns, stamp_ns)
        dt_s = (stamp_ns - last[2]) * 1e-9
        return (
            f'pose jumped {jump:.3g} m in {dt_s:.3f} s (more than {ODOM_JUMP_SLACK_M} m + '
            f'{MAX_ODOM_SPEED_MPS} m/s x dt); accepted as a new odometry start if it stays '
            f'consistent for {ODOM_RESTART_S} s',
            False,
        )
