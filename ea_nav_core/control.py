"""Control decisions: the inputs' state, the policy's plan and the settings -> the command.

One module for the ROS node (through ``ea_nav_ros.decision``) and the closed-loop evaluation
(``ea_nav_core.evaluate.controllers.PolicyController``), so that what the evaluation measures is
what the robot runs. No ROS, no torch, no clock, no I/O: values in, values out.

Units: metres, seconds, m/s, rad/s; the base frame has x forward, y left.

One control tick:

1. ``stale_reasons(inputs, sensor_timeout_s, ...)``: why the inputs cannot be used (a required
   topic missing, older than ``sensor_timeout_s`` or stamped in the future, a topic whose last
   message was malformed, no RGB/depth pair); an empty list when they can.
2. ``plan_and_decide(step, goal_base_xy, reasons, settings)``: ``precheck`` first (bad inputs,
   no goal, goal reached need no plan); only when it lets the tick go on is
   ``step(**settings.policy_kwargs())`` called (``Policy.step`` with the frames bound), and
   ``decide`` turns its plan into the command. The node and the evaluation both call it.

The states, in the order they are checked (the first that applies wins):

=================  =====  ============  ======================================================
state              level  command       when
=================  =====  ============  ======================================================
inputs_bad         WARN   (0, 0)        ``stale_reasons`` is not empty (the reason names them)
inputs_bad         ERROR  (0, 0)        the goal is not finite
waiting_for_goal   OK     (0, 0)        no goal
goal_reached       OK     (0, 0)        distance to the goal <= ``goal_tolerance_m``
policy_error       ERROR  (0, 0)        the policy raised, gave no plan, or a non-finite cmd
scanning           OK     (0, w)        an active ``scan`` (``ea_nav_core.heading_scan``):
                                        looking around before driving to a new goal
history_filling    OK     (0, 0)        ``plan.history_full`` is False (first ticks, resets)
blocked            WARN   (0, w)        ``plan.stopped``: risky, no feasible correction; w is
                                        the plan's turn in place
correcting         OK     plan.cmd      risky plan, rotated by ``plan.correction_deg``
risky              OK     plan.cmd      risky plan, not corrected (``use_correction`` off)
approaching_goal   OK     arc to goal   not risky and the goal within
                                        ``goal_capture_radius_m`` (``approach_command``)
driving            OK     plan.cmd      otherwise
guarded            WARN   guard's cmd   after all the above, the depth guard
                                        (``ea_nav_core.safety``, ``guarded``) replaced the
                                        command: it would have come too close to an obstacle
                                        seen in depth
=================  =====  ============  ======================================================

Two options, both off by default (None), tried and measured (README, "Obstacle safety"):

- Risk speed cap (``risk_speed_floor``, a fraction): the forward speed of a plan is capped at
  ``max_linear_speed`` x max(floor, min(1, d / delta_s)), with d the smallest distance Spatial
  Perception predicts along the final (possibly corrected) plan and delta_s ``risk_threshold_m``.
  Why it was tried: the Go2 (1 m/s) reached walls within a second of the first risky prediction.
- Verified correction (``correction_min_clearance_m``, metres), passed to ``Policy.step``: a
  correction bin needs Spatial Perception's predicted clearance along its rotated plan as well as
  p > tau (``ea_nav_core.policy``, "Verified correction").

With 0.1 m and 0.2 they cut collisions (validation worlds, pooled: CR 22.7 -> 13.3 %) but they
also slow and stop the small body at the edges of a narrow gap, which it then avoids (gap worlds
0-2: the TurtleBot 4 takes the detour instead of the passage); the depth guard
(``ea_nav_core.safety``), which judges geometry instead of predictions, cuts collisions further
without that cost, so it is what runs by default.

Speed lookahead (``speed_lookahead_steps``, default 0: the first action; the node's parameter
of the same name): the forward speed sent is the final plan's v that many actions ahead, for a
plan that is not risky (``command_lookahead``; w stays the first action's).
Why: the policy cannot see its own speed, so from any frame its plan starts near standstill and
ramps up (``ea-nav trace``: the Go2 driving 0.36 m/s gets a first action of 0.05 m/s); sending
the first action, a body that gains little speed per tick (the Go2: 0.15 of 1.0 m/s) can settle
at a crawl, 0.04-0.13 m/s for 150 ticks with the plan's mean at 0.55. Measured with 1 on the
shipped checkpoint (simulation; ``reports/tried_speed_lookahead/``): Table 5 SR +1.4 pp [+0.0,
+2.8] (the native Go2 at the overhang +15.0, its small body in gap worlds taking the passage
less often), route match +0.7 [-0.8, +2.2], Table 4 hard / indoor SR -1.0 [-2.3, +0.2]; not
the default. Applied to risky plans too it gave route match +0.1 [-1.3, +1.6]; w ahead as well
made the native Go2 at the overhang worse (5 of 20 against 13 on a quick screen): a corrected
plan's later turn rates alternate in sign.

Goal capture (``approaching_goal``): the learned plan under-turns toward a goal that is close and
off to the side (a goal 1.2 m away at 45 deg gives a plan heading of 11-14 deg where the expert
turns 17-35 deg), so a body can circle the goal just outside the tolerance until it times out
(measured: the TurtleBot 4 x2 in the demo's gap world orbits at 0.29-0.63 m for 150 s). Inside
the capture radius, when Spatial Perception sees no risk, the command is the circular arc through
the goal point (curvature 2 y / d^2, the pure-pursuit arc with the goal as its look-ahead point)
at the plan's speed (at least a quarter of ``max_linear_speed``), slowed so that |w| stays within
``max_angular_speed``; a goal more than 60 deg off the heading is turned to in place. Risky plans
are never overridden: the correction gate keeps them. ``goal_capture_radius_m = 0`` turns
capture off (the plan alone, as before 2026-12-20).

Every command is finite and clamped once, here, to +-``max_linear_speed`` and
+-``max_angular_speed``. The node adds one state of its own, ``watchdog_stop`` (a tick that
overran its deadline), which is about time, not about the plan.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from enum import IntEnum, StrEnum
from typing import Any

from ea_nav_core.heading_scan import plan_score

__all__ = [
    'DEFAULT_CORRECTION_MIN_CLEARANCE_M',
    'DEFAULT_GOAL_CAPTURE_RADIUS_M',
    'DEFAULT_RISK_SPEED_FLOOR',
    'DEFAULT_SPEED_LOOKAHEAD_STEPS',
    'DEFAULT_GOAL_TOLERANCE_M',
    'DEFAULT_RISK_THRESHOLD_M',
    'ControlDecision',
    'ControlSettings',
    'approach_command',
    'command_lookahead',
    'InputState',
    'Level',
    'State',
    'decide',
    'from_plan',
    'guarded',
    'plan_and_decide',
    'precheck',
    'risk_speed_cap',
    'stale_reasons',
]

DEFAULT_GOAL_TOLERANCE_M = 0.25  # the node's goal_tolerance and the simulator's arrival radius
DEFAULT_RISK_THRESHOLD_M = 0.5  # the paper's delta_s
# goal capture radius (module docstring): the demo's large body orbits at 0.29-0.63 m
DEFAULT_GOAL_CAPTURE_RADIUS_M = 0.6
# verified correction and the risk speed cap (module docstring): tried, off by default (None)
DEFAULT_CORRECTION_MIN_CLEARANCE_M = None
DEFAULT_RISK_SPEED_FLOOR = None
TRIED_CORRECTION_MIN_CLEARANCE_M = 0.1  # the values the evaluation's ``ours_verified`` uses
TRIED_RISK_SPEED_FLOOR = 0.2
CAPTURE_TURN_IN_PLACE_RAD = math.radians(60.0)  # goal further off the heading: turn in place
CAPTURE_MIN_SPEED_FRACTION = 0.25  # of max_linear_speed: a plan that slows to 0 still arrives
DEFAULT_SPEED_LOOKAHEAD_STEPS = 0


class Level(IntEnum):
    """Diagnostic level; the values are diagnostic_msgs/DiagnosticStatus's level bytes."""

    OK = 0
    WARN = 1
    ERROR = 2


class State(StrEnum):
    """What the tick decided (the module docstring's table); compares equal to its string."""

    INPUTS_BAD = 'inputs_bad'
    WAITING_FOR_GOAL = 'waiting_for_goal'
    GOAL_REACHED = 'goal_reached'
    POLICY_ERROR = 'policy_error'
    HISTORY_FILLING = 'history_filling'
    BLOCKED = 'blocked'
    CORRECTING = 'correcting'
    RISKY = 'risky'
    APPROACHING = 'approaching_goal'
    DRIVING = 'driving'
    GUARDED = 'guarded'  # the depth guard (``ea_nav_core.safety``) replaced the command
    SCANNING = 'scanning'  # looking around before driving (``ea_nav_core.heading_scan``)


@dataclass(frozen=True)
class ControlSettings:
    """The settings a decision depends on (a snapshot; the node makes one per tick)."""

    max_linear_speed: float  # m/s, > 0: the largest |v| sent
    max_angular_speed: float  # rad/s, > 0: the largest |w| sent
    use_correction: bool = True  # apply Risk-Aware Correction to risky plans
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M  # m, >= 0: closer than this is reached
    risk_threshold_m: float = DEFAULT_RISK_THRESHOLD_M  # m, clearance under which a plan is risky
    correction_threshold: float | None = None  # tau; None: the policy's (checkpoint's) own
    # 'full': risky plans are rotated by the correction; 'stop_only' (an evaluation ablation):
    # never rotated, every risky plan is a stop turn (``Policy.step``'s ``correction_mode``)
    correction_mode: str = 'full'
    # m, >= 0: inside it a plan without risk is replaced by the arc to the goal (0: never)
    goal_capture_radius_m: float = DEFAULT_GOAL_CAPTURE_RADIUS_M
    # m or None: a correction bin is taken only when Spatial Perception predicts at least this
    # clearance along its rotated plan (``Policy.step``'s ``correction_min_clearance_m``)
    correction_min_clearance_m: float | None = DEFAULT_CORRECTION_MIN_CLEARANCE_M
    # fraction in [0, 1] or None: the forward speed is capped at max_linear_speed x
    # max(risk_speed_floor, min(1, predicted clearance / risk_threshold_m)) (``risk_speed_cap``)
    risk_speed_floor: float | None = DEFAULT_RISK_SPEED_FLOOR
    # steps, >= 0: the forward speed sent is the plan's v this many actions ahead instead of
    # its first (``command_lookahead``; 0: the first action, the paper's rule)
    speed_lookahead_steps: int = DEFAULT_SPEED_LOOKAHEAD_STEPS

    def __post_init__(self) -> None:
        for name in ('max_linear_speed', 'max_angular_speed'):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f'{name} must be a finite speed > 0, got {value!r}')
        if not (math.isfinite(self.goal_tolerance_m) and self.goal_tolerance_m >= 0):
            raise ValueError(
                f'goal_tolerance_m must be finite and >= 0, got {self.goal_tolerance_m!r}'
            )
        if not (math.isfinite(self.goal_capture_radius_m) and self.goal_capture_radius_m >= 0):
            raise ValueError(
                'goal_capture_radius_m must be finite and >= 0, got '
                f'{self.goal_capture_radius_m!r}'
            )
        if not math.isfinite(self.risk_threshold_m):
            raise ValueError(f'risk_threshold_m must be finite, got {self.risk_threshold_m!r}')
        tau = self.correction_threshold
        if tau is not None and not math.isfinite(tau):
            raise ValueError(f'correction_threshold must be finite or None, got {tau!r}')
        clearance = self.correction_min_clearance_m
        if clearance is not None and not (math.isfinite(clearance) and clearance >= 0):
            raise ValueError(
                f'correction_min_clearance_m must be a finite distance >= 0 m or None (off), '
                f'got {clearance!r}'
            )
        floor = self.risk_speed_floor
        if floor is not None and not (math.isfinite(floor) and 0.0 <= floor <= 1.0):
            raise ValueError(f'risk_speed_floor must be in [0, 1] or None, got {floor!r}')
        if self.correction_mode not in ('full', 'stop_only'):
            raise ValueError(
                f"correction_mode must be 'full' or 'stop_only', got {self.correction_mode!r}"
            )
        steps = self.speed_lookahead_steps
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 0:
            raise ValueError(
                f'speed_lookahead_steps must be an integer number of steps >= 0, got {steps!r}'
            )

    def policy_kwargs(self) -> dict[str, Any]:
        """The keyword arguments of ``Policy.step`` that these settings fix
        (``correction_mode`` only when it is not the default ``'full'``)."""
        kwargs: dict[str, Any] = {
            'use_correction': bool(self.use_correction),
            'risk_threshold': float(self.risk_threshold_m),
            'correction_threshold': self.correction_threshold,
            'max_linear_speed': float(self.max_linear_speed),
            'max_angular_speed': float(self.max_angular_speed),
        }
        if self.correction_mode != 'full':
            kwargs['correction_mode'] = self.correction_mode
        if self.correction_min_clearance_m is not None:
            kwargs['correction_min_clearance_m'] = float(self.correction_min_clearance_m)
        return kwargs


@dataclass(frozen=True)
class ControlDecision:
    """One tick's outcome: send ``cmd``; report ``state``, ``level`` and ``reason``."""

    cmd: tuple[float, float]  # (v m/s, w rad/s), finite, within the limits
    state: State
    level: Level
    reason: str  # for people: what happened and why (which topic, which distance, ...)


@dataclass(frozen=True)
class InputState:
    """What is known about one input topic at the tick."""

    name: str  # topic name, used in the reasons
    age_s: float | None  # now - header stamp of the last good message, s; None: none received
    malformed: str | None = None  # why the last message was malformed; None: it was good
    required: bool = True  # False: only a malformed message counts (optional camera info)


def stale_reasons(
    inputs: Sequence[InputState],
    sensor_timeout_s: float,
    *,
    rgb_depth_paired: bool = True,
    sync_slop_s: float | None = None,
) -> list[str]:
    """Why the inputs cannot be used this tick, one reason per topic, in ``inputs`` order.

    A topic counts when its last message was malformed, or (``required`` only) when nothing has
    arrived or its age is beyond +-``sensor_timeout_s`` (a negative age: stamped in the future).
    When every topic is fine but there is no RGB/depth pair within ``sync_slop_s`` s, that is
    the reason. An empty list: the inputs are usable.
    """
    reasons = []
    for topic in inputs:
        if topic.malformed is not None:
            reasons.append(f'{topic.name} malformed: {topic.malformed}')
        elif not topic.required:
            continue
        elif topic.age_s is None:
            reasons.append(f'{topic.name} missing (nothing received)')
        elif not abs(topic.age_s) <= sensor_timeout_s:  # a NaN age is stale too
            word = 'stamped in the future' if topic.age_s < 0 else 'stale'
            reasons.append(
                f'{topic.name} {word}: age {topic.age_s:.3f} s > sensor_timeout '
                f'{sensor_timeout_s:.3f} s'
            )
    if not reasons and not rgb_depth_paired:
        slop = '' if sync_slop_s is None else f' within sync_slop {sync_slop_s:.3f} s'
        reasons.append(f'no RGB/depth pair{slop}')
    return reasons


_ZERO = (0.0, 0.0)


def _zero(state: State, level: Level, reason: str) -> ControlDecision:
    return ControlDecision(_ZERO, state, level, reason)


def precheck(
    goal_base_xy, stale: Sequence[str], settings: ControlSettings
) -> ControlDecision | None:
    """The decisions that need no plan: bad inputs (``stale``, from ``stale_reasons``), no goal
    (``goal_base_xy`` None) or the goal (x, y) m in the base frame within the tolerance.
    None: the tick needs a plan."""
    if stale:
        return _zero(State.INPUTS_BAD, Level.WARN, '; '.join(stale))
    if goal_base_xy is None:
        return _zero(State.WAITING_FOR_GOAL, Level.OK, 'no goal: publish goal_pose or set goal')
    x, y = (float(c) for c in goal_base_xy)
    distance = math.hypot(x, y)
    if not math.isfinite(distance):
        return _zero(State.INPUTS_BAD, Level.ERROR, f'goal is not finite ({x}, {y}) m')
    if distance <= settings.goal_tolerance_m:
        return _zero(
            State.GOAL_REACHED,
            Level.OK,
            f'goal reached: {distance:.3f} m <= goal_tolerance {settings.goal_tolerance_m:.3f} m; '
            'waiting for a new goal',
        )
    return None


def _clamp(value: float, limit: float) -> float:
    return min(max(value, -limit), limit)


def from_plan(plan, settings: ControlSettings) -> ControlDecision:
    """The command from a ``ea_nav_core.policy.Plan``: reads ``cmd``, ``history_full``,
    ``stopped``, ``risky`` and ``correction_deg`` (rows policy_error .. driving of the table)."""
    try:
        v, w = command_lookahead(plan, settings)
    except (TypeError, ValueError, IndexError) as exc:
        return _zero(State.POLICY_ERROR, Level.ERROR, f'policy returned no (v, w) command: {exc}')
    if not (math.isfinite(v) and math.isfinite(w)):
        return _zero(
            State.POLICY_ERROR,
            Level.ERROR,
            f'policy returned a non-finite command ({v}, {w}); zero velocity',
        )
    if not plan.history_full:
        return _zero(
            State.HISTORY_FILLING, Level.OK, 'holding still until the k-frame history is full'
        )
    w = _clamp(w, settings.max_angular_speed)
    if plan.stopped:
        return ControlDecision(
            (0.0, w),
            State.BLOCKED,
            Level.WARN,
            'risky plan and no feasible correction bin: no forward motion, turning in place at '
            f'{w:+.2f} rad/s',
        )
    v = _clamp(v, risk_speed_cap(plan, settings))
    if plan.risky and plan.correction_deg is not None:
        state, reason = (
            State.CORRECTING,
            f'risky plan corrected by {float(plan.correction_deg):+.0f} deg',
        )
    elif plan.risky:
        state = State.RISKY
        reason = (
            'risky plan, correction disabled (use_correction false)'
            if not settings.use_correction
            else 'risky plan, not corrected'
        )
    else:
        state, reason = State.DRIVING, 'driving to the goal'
    return ControlDecision((v, w), state, Level.OK, reason)


def command_lookahead(plan, settings: ControlSettings) -> tuple[float, float]:
    """(v, w) to send from ``plan``: ``plan.cmd``, with v replaced by the final plan's forward
    speed ``speed_lookahead_steps`` actions ahead (the last action when the plan is shorter).
    Only for a plan Spatial Perception sees no risk along: a risky one (corrected, stop turn or
    not) keeps ``plan.cmd``. Not clamped (``from_plan`` does that)."""
    v, w = (float(c) for c in plan.cmd)
    steps = settings.speed_lookahead_steps
    if steps and not plan.risky and not plan.stopped:
        v = float(plan.actions[min(steps, len(plan.actions) - 1)][0])
    return v, w


def risk_speed_cap(plan, settings: ControlSettings) -> float:
    """The largest forward speed for ``plan``: ``max_linear_speed``, lowered in proportion to
    the final plan's smallest predicted clearance below ``risk_threshold_m`` when
    ``risk_speed_floor`` is set (never under ``risk_speed_floor`` x ``max_linear_speed``)."""
    v_max = settings.max_linear_speed
    floor = settings.risk_speed_floor
    if floor is None or settings.risk_threshold_m <= 0:
        return v_max
    try:
        d_min = float(min(plan.distances))
    except (TypeError, ValueError):
        return v_max
    if not math.isfinite(d_min):
        return v_max
    return v_max * max(floor, min(1.0, d_min / settings.risk_threshold_m))


def approach_command(
    goal_base_xy, v_plan: float, settings: ControlSettings
) -> tuple[float, float]:
    """The goal-capture command (module docstring) for the goal (x, y) m in the base frame and the
    plan's forward speed ``v_plan`` m/s: (0, +-w) to turn in place toward a goal more than 60 deg
    off the heading, else (v, v * 2 y / d^2) with v = max(v_plan, a quarter of the top speed),
    capped at the top speed and lowered until |w| <= ``max_angular_speed``."""
    x, y = (float(c) for c in goal_base_xy)
    d2 = x * x + y * y
    v_max, w_max = settings.max_linear_speed, settings.max_angular_speed
    if abs(math.atan2(y, x)) > CAPTURE_TURN_IN_PLACE_RAD:
        return 0.0, math.copysign(w_max, y)
    v = min(max(float(v_plan), CAPTURE_MIN_SPEED_FRACTION * v_max), v_max)
    kappa = 2.0 * y / d2
    if abs(kappa) * v > w_max:
        v = w_max / abs(kappa)
    return v, _clamp(kappa * v, w_max)


def _captured(decision: ControlDecision, goal_base_xy, settings: ControlSettings):
    """``decision``, or the approach to the goal when it is a plain drive inside the radius."""
    if decision.state != State.DRIVING:
        return decision
    x, y = (float(c) for c in goal_base_xy)
    distance = math.hypot(x, y)
    if distance >= settings.goal_capture_radius_m:
        return decision
    cmd = approach_command((x, y), decision.cmd[0], settings)
    return ControlDecision(
        cmd,
        State.APPROACHING,
        Level.OK,
        f'goal {distance:.2f} m away, within goal_capture_radius '
        f'{settings.goal_capture_radius_m:.2f} m and no risk: arc to the goal',
    )


def decide(
    plan,
    goal_base_xy,
    stale: Sequence[str],
    settings: ControlSettings,
    *,
    policy_error: str | None = None,
) -> ControlDecision:
    """The whole decision of a tick: ``precheck``; then ``policy_error`` (why the policy gave no
    plan) or a missing ``plan`` -> zero, ERROR; else ``from_plan``, a plain drive within
    ``goal_capture_radius_m`` of the goal replaced by ``approach_command``."""
    early = precheck(goal_base_xy, stale, settings)
    if early is not None:
        return early
    if policy_error is not None:
        return _zero(State.POLICY_ERROR, Level.ERROR, policy_error)
    if plan is None:
        return _zero(State.POLICY_ERROR, Level.ERROR, 'no plan for this tick; zero velocity')
    return _captured(from_plan(plan, settings), goal_base_xy, settings)


def guarded(decision: ControlDecision, guard_result) -> ControlDecision:
    """``decision`` after the depth guard (``ea_nav_core.safety.DepthGuard.check`` on its
    command): unchanged when the guard kept the command, else state ``guarded`` (WARN) with the
    guard's command and the reason of both."""
    if not guard_result.changed:
        return decision
    return ControlDecision(
        tuple(float(c) for c in guard_result.cmd),
        State.GUARDED,
        Level.WARN,
        f'{guard_result.reason} (was {decision.state}: {decision.reason})',
    )


def plan_and_decide(
    step: Callable[..., Any],
    goal_base_xy,
    stale: Sequence[str],
    settings: ControlSettings,
    scan=None,
    yaw: float | None = None,
    reset_history: Callable[[], Any] | None = None,
    xy=None,
):
    """One tick: ``precheck``, and only when the tick needs a plan
    ``plan = step(**settings.policy_kwargs())`` (``Policy.step`` with the frames, goal,
    embodiment and stamp bound), then ``decide``. Returns (decision, plan or None).

    ``step`` is the only thing called; an exception from it propagates (the node turns it into
    ``decide(None, ..., policy_error=...)``; the evaluation lets it fail loudly).

    With an active ``scan`` (``heading_scan.HeadingScan``; ``yaw`` the odometry yaw in rad,
    ``reset_history`` the policy's ``reset``): the tick's plan is made from the current frame
    alone (history reset before it), scored (``heading_scan.plan_score``) and handed to the
    scan; while the scan returns a turn, that is the command (state ``scanning``). The tick it
    ends, the plan is decided as usual (its history is not full yet: the robot holds still).
    With ``xy`` (the odometry position, m) a finished scan that has ``StallSettings`` watches
    the body's progress and starts again when it is stuck (``HeadingScan.watch``)."""
    early = precheck(goal_base_xy, stale, settings)
    if early is not None:
        return early, None
    if scan is not None and xy is not None and not scan.active:
        gx, gy = (float(c) for c in goal_base_xy)
        scan.watch(xy, yaw, math.hypot(gx, gy))
    scanning = scan is not None and scan.active
    if scanning:
        reset_history()
    plan = step(**settings.policy_kwargs())
    if scanning:
        score = plan_score(
            plan.raw_actions,
            plan.raw_distances,
            settings.max_linear_speed,
            settings.risk_threshold_m,
        )
        x, y = (float(c) for c in goal_base_xy)
        cmd = scan.update(yaw, score, float(yaw) + math.atan2(y, x))
        if cmd is not None:
            w = _clamp(float(cmd[1]), settings.max_angular_speed)
            return (
                ControlDecision(
                    (0.0, w),
                    State.SCANNING,
                    Level.OK,
                    f'looking around before driving ({scan.phase}): heading score {score:.2f}, '
                    f'best {scan.best_score:.2f}',
                ),
                plan,
            )
    return decide(plan, goal_base_xy, stale, settings), plan
