"""Look around before driving: turn in place once, then face the heading the policy likes best.

Why: the policy has no map and no memory beyond its k = 4 frames, so it can head for a route it
sees but has to find one it does not. In Table 5's worlds the detour a large body needs was out
of the camera's view at the start in 306 of 720 episodes; the policy took it in 37 % of those
and in 80 % of the episodes that started with it in view (r10; ``evaluate.route_view``). Facing
a wall with a gap too narrow for the body, the plan creeps (mean speed about half the limit)
and settles on the gap; facing the detour, it drives at 0.8-0.9 of the limit. Scored by that
speed from the start position of 72 such episodes (12 headings each, the policy fed each
heading's frame alone), the best heading pointed within the camera's half field of view of the
detour in 66.

The scan (values in, command out; no ROS, no torch, no clock): ``HeadingScan.update(yaw,
score)`` is called once per control tick with the odometry yaw (rad) and the tick's score of
the current heading (``plan_score``: the plan's mean forward speed as a fraction of the limit,
-1 where Spatial Perception predicts less than the risk threshold along it). It returns the
command (v = 0, w) while it scans or turns, None once it is done (the caller then drives the
policy's plan as usual).

1. The first tick scores the start heading: at least ``accept_score`` and no scan is needed.
2. Otherwise it turns in place at ``rate_rad_s`` (counter-clockwise) until the odometry yaw has
   turned a full circle, scoring every tick's heading;
3. then turns to the best-scoring heading (proportional on the yaw error, at most
   ``rate_rad_s``) until within ``face_tolerance_rad``, and is done. With ``goal_margin`` > 0
   every heading scoring within that margin of the best competes, and the one closest to the
   goal's direction wins (two open ways round often score alike; the one towards the goal is
   the shorter).

Each phase has a tick limit (``max_ticks``; a turn the depth guard holds back must not hang the
robot): when it runs out the scan ends and the policy drives from wherever the body faces.
The score is computed from the policy's plan for the current frame alone (the caller resets the
policy's history each scanning tick), the input the policy sees at the start of any episode.

Looking around again when stuck (``StallSettings``, off unless given; tried 2026-12-24 on
fresh hard and indoor worlds and not adopted: reports/tried_stall_rescan/). After the scan is done,
``HeadingScan.watch(xy, yaw, goal_distance_m)`` is called once per tick with the odometry
position: when the body's net displacement over the last ``window_s`` is under
``min_progress_fraction`` of what the speed limit would cover in that time (held by the depth
guard in front of clutter, a plan standing still, turning back and forth on the spot) and the
goal is farther than ``min_goal_distance_m``, the scan starts again, at most ``max_rescans``
times per goal. A re-scan always turns the full circle (the heading it stalled at is not
accepted however it scores), and the headings within ``avoid_halfwidth_rad`` of the one it
stalled at are chosen only when no other heading scores above -1 (risk-free).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ea_nav_core.frames import wrap_angle

__all__ = [
    'DEFAULT_SCAN_ACCEPT_SCORE',
    'DEFAULT_SCAN_RATE_FRACTION',
    'TRIED_SCAN_GOAL_MARGIN',
    'HeadingScan',
    'ScanSettings',
    'StallSettings',
    'plan_score',
]

DEFAULT_SCAN_RATE_FRACTION = 0.75  # of max_angular_speed: a full circle in 4.4 s (TurtleBot 4)
DEFAULT_SCAN_ACCEPT_SCORE = 0.7  # a start heading scoring at least this needs no scan


# the goal_margin that the evaluation's ``ours_scan_goal`` tries (scores are fractions of the
# speed limit: two headings 0.15 apart differ by 15 % of it)
TRIED_SCAN_GOAL_MARGIN = 0.15


@dataclass(frozen=True)
class ScanSettings:
    rate_rad_s: float  # turn rate of the scan, rad/s (> 0)
    accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE  # a start heading scoring this needs no scan
    face_tolerance_rad: float = math.radians(10.0)  # close enough to the best heading
    face_gain: float = 2.0  # rad/s per rad of yaw error while turning to the best heading
    dt_s: float = 0.1  # the control period, for the tick limits
    max_ticks: int = 0  # per phase; 0: twice a full circle at rate_rad_s
    # headings scoring within this of the best compete on their angle to the goal (the one
    # closest to it wins); 0: the best score alone
    goal_margin: float = 0.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.rate_rad_s) and self.rate_rad_s > 0):
            raise ValueError(f'scan rate_rad_s must be a finite rate > 0, got {self.rate_rad_s!r}')
        if not math.isfinite(self.accept_score):
            raise ValueError(f'scan accept_score must be finite, got {self.accept_score!r}')
        if not (math.isfinite(self.face_tolerance_rad) and self.face_tolerance_rad > 0):
            raise ValueError('scan face_tolerance_rad must be > 0')
        if not (math.isfinite(self.dt_s) and self.dt_s > 0):
            raise ValueError(f'scan dt_s must be > 0, got {self.dt_s!r}')

    @property
    def tick_limit(self) -> int:
        if self.max_ticks > 0:
            return self.max_ticks
        return int(math.ceil(2.0 * 2.0 * math.pi / self.rate_rad_s / self.dt_s))


@dataclass(frozen=True)
class StallSettings:
    """When a body counts as stuck and looks around again (module docstring)."""

    max_linear_speed: float  # m/s, the body's limit: the scale of 'progress'
    window_s: float = 8.0  # progress is the net displacement over this long
    min_progress_fraction: float = 0.15  # of max_linear_speed x window_s; less is a stall
    max_rescans: int = 2  # per goal
    min_goal_distance_m: float = 1.2  # closer to the goal: no re-scan (goal capture's business)
    avoid_halfwidth_rad: float = math.radians(30.0)  # about the stalled heading; 0: off
    dt_s: float = 0.1  # the control period

    def __post_init__(self) -> None:
        for name in ('max_linear_speed', 'window_s', 'dt_s'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'stall {name} must be finite and > 0, got {value!r}')
        if not (0.0 <= self.min_progress_fraction <= 1.0):
            raise ValueError('stall min_progress_fraction must be in [0, 1]')
        if self.max_rescans < 0:
            raise ValueError('stall max_rescans must be >= 0')

    @property
    def window_ticks(self) -> int:
        return max(1, int(round(self.window_s / self.dt_s)))

    @property
    def min_progress_m(self) -> float:
        return self.min_progress_fraction * self.max_linear_speed * self.window_s


def plan_score(actions, distances, max_linear_speed: float, risk_threshold_m: float) -> float:
    """The plan's mean forward speed over its horizon / ``max_linear_speed``; -1 when Spatial
    Perception predicts less than ``risk_threshold_m`` anywhere along it."""
    d = np.asarray(distances, np.float64)
    if d.size and float(d.min()) < risk_threshold_m:
        return -1.0
    return float(np.asarray(actions, np.float64)[:, 0].mean()) / max_linear_speed


class HeadingScan:
    """One goal's look-around (module docstring); ``reset`` for the next goal."""

    def __init__(self, settings: ScanSettings, stall: StallSettings | None = None):
        self.settings = settings
        self.stall = stall
        self.reset()

    @classmethod
    def for_limits(
        cls,
        max_angular_speed: float,
        dt_s: float = 0.1,
        goal_margin: float = 0.0,
        accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE,
        stall: StallSettings | None = None,
    ) -> HeadingScan:
        """The scan the node and the evaluation run: ``DEFAULT_SCAN_RATE_FRACTION`` of the
        body's angular limit, ``dt_s`` its control period, ``goal_margin`` and
        ``accept_score`` as in ``ScanSettings``; ``stall``: look around again when stuck
        (``StallSettings``; None: once per goal)."""
        rate = DEFAULT_SCAN_RATE_FRACTION * float(max_angular_speed)
        settings = ScanSettings(
            rate_rad_s=rate, dt_s=dt_s, goal_margin=goal_margin, accept_score=accept_score
        )
        return cls(settings, stall)

    def reset(self) -> None:
        """A new goal: the look-around from its start, the re-scan count back to 0."""
        self._begin('start', None)
        self.rescans = 0

    def _begin(self, phase: str, avoid_yaw: float | None) -> None:
        self.phase = phase  # start -> turning -> facing -> done
        self.best_yaw: float | None = None
        self.best_score = -math.inf
        self.scores: list[tuple[float, float, float]] = []  # (yaw, score, |yaw - goal yaw|)
        self._turned = 0.0
        self._last_yaw: float | None = None
        self._ticks = 0
        self._avoid_yaw = avoid_yaw  # a re-scan: the heading the body stalled at
        self._track: list[tuple[float, float]] = []  # positions since the scan was done

    def watch(self, xy, yaw: float, goal_distance_m: float) -> bool:
        """After the scan is done: note this tick's odometry position (x, y) m; True when the
        body is stuck (``StallSettings``) and the scan has started again (``active``)."""
        st = self.stall
        if st is None or self.active or self.rescans >= st.max_rescans:
            return False
        x, y = (float(c) for c in xy)
        if not (math.isfinite(x) and math.isfinite(y)):
            return False
        self._track.append((x, y))
        n = st.window_ticks
        if len(self._track) > n + 1:
            del self._track[0]
        if len(self._track) < n + 1 or not goal_distance_m > st.min_goal_distance_m:
            return False
        (x0, y0) = self._track[0]
        if math.hypot(x - x0, y - y0) >= st.min_progress_m:
            return False
        self.rescans += 1
        self._begin('turning', float(yaw) if st.avoid_halfwidth_rad > 0 else None)
        return True

    @property
    def active(self) -> bool:
        """True while the scan still decides the command (before ``update`` returns None)."""
        return self.phase != 'done'

    def _record(self, yaw: float, score: float, goal_yaw: float | None) -> None:
        off = 0.0 if goal_yaw is None else abs(wrap_angle(yaw - goal_yaw))
        self.scores.append((yaw, score, off))
        if score > self.best_score:
            self.best_score = score
        candidates = self.scores
        if self._avoid_yaw is not None:
            half = self.stall.avoid_halfwidth_rad
            away = [r for r in self.scores if abs(wrap_angle(r[0] - self._avoid_yaw)) > half]
            if any(r[1] > -1.0 for r in away):
                candidates = away
        best = max(r[1] for r in candidates)
        floor = best - self.settings.goal_margin
        self.best_yaw = min((o, y) for y, s, o in candidates if s >= floor)[1]

    def update(
        self, yaw: float, score: float, goal_yaw: float | None = None
    ) -> tuple[float, float] | None:
        """The command (0, w) for this tick, or None when the scan is done. ``goal_yaw``: the
        direction of the goal in the odometry frame (rad), for ``goal_margin``."""
        s = self.settings
        yaw, score = float(yaw), float(score)
        if not math.isfinite(yaw):
            raise ValueError(f'scan needs a finite odometry yaw, got {yaw!r}')
        if not math.isfinite(score):
            score = -1.0
        if self.phase == 'done':
            return None
        self._ticks += 1
        if self.phase == 'start':
            self._record(yaw, score, goal_yaw)
            if score >= s.accept_score:
                self.phase = 'done'
                return None
            self.phase, self._last_yaw, self._ticks = 'turning', yaw, 0
            return 0.0, s.rate_rad_s
        if self.phase == 'turning':
            if self._last_yaw is None:  # a re-scan starts here (``watch``)
                self._last_yaw = yaw
            self._turned += abs(wrap_angle(yaw - self._last_yaw))
            self._last_yaw = yaw
            self._record(yaw, score, goal_yaw)
            if self._turned < 2.0 * math.pi and self._ticks < s.tick_limit:
                return 0.0, s.rate_rad_s
            self.phase, self._ticks = 'facing', 0
        # facing the best heading
        err = wrap_angle(self.best_yaw - yaw)
        if abs(err) <= s.face_tolerance_rad or self._ticks > s.tick_limit:
            self.phase = 'done'
            return None
        w = max(-s.rate_rad_s, min(s.rate_rad_s, s.face_gain * err))
        if abs(w) < 0.3 * s.rate_rad_s:  # do not crawl the last degrees
            w = math.copysign(0.3 * s.rate_rad_s, err)
        return 0.0, w
