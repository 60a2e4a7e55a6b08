"""ea_nav_core.control: hand-worked decisions per state, and the node and the closed-loop
evaluation taking the same decisions from the same plans (no DDS: the node's ``tick_decision``
is what its control tick calls)."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import numpy as np
import pytest

from ea_nav_core.control import (
    ControlSettings,
    InputState,
    Level,
    State,
    approach_command,
    command_lookahead,
    decide,
    from_plan,
    plan_and_decide,
    precheck,
    risk_speed_cap,
    stale_reasons,
)
from ea_nav_core.policy import Plan

LIMITS = ControlSettings(max_linear_speed=0.3, max_angular_speed=1.5)
NO_CAPTURE = ControlSettings(max_linear_speed=0.3, max_angular_speed=1.5, goal_capture_radius_m=0)
FAR = np.array([3.0, 0.0], np.float32)  # a goal 3 m ahead, base frame
ROOT = Path(__file__).resolve().parents[1]


def make_plan(cmd, *, history_full=True, risky=False, stopped=False, correction_deg=None):
    zeros = np.zeros((8, 2))
    return Plan(
        waypoints=zeros,
        actions=zeros,
        distances=np.ones(8),
        raw_waypoints=zeros,
        raw_actions=zeros,
        raw_distances=np.ones(8),
        risky=risky,
        correction_deg=correction_deg,
        feasibility=None,
        stopped=stopped,
        cmd=cmd,
        history_full=history_full,
        tick_s=0.0,
        stamp_s=0.0,
    )


# ------------------------------------------------------------------------------ stale inputs
def test_stale_reasons_worked_by_hand():
    inputs = [
        InputState('rgb', 0.1),  # fresh
        InputState('depth', 0.8),  # 0.8 s > 0.5 s: stale
        InputState('odom', None),  # nothing yet
        InputState('info', None, required=False),  # optional and absent: fine
    ]
    assert stale_reasons(inputs, 0.5) == [
        'depth stale: age 0.800 s > sensor_timeout 0.500 s',
        'odom missing (nothing received)',
    ]
    future = [InputState('rgb', -0.7), InputState('info', 0.0, 'bad K', required=False)]
    assert stale_reasons(future, 0.5) == [
        'rgb stamped in the future: age -0.700 s > sensor_timeout 0.500 s',
        'info malformed: bad K',
    ]
    assert stale_reasons([InputState('rgb', 0.5)], 0.5) == []  # at the limit is still fresh
    assert stale_reasons([InputState('rgb', math.nan)], 0.5)[0].startswith('rgb stale')
    # a pair is only asked for when every topic is fine
    assert stale_reasons(
        [InputState('rgb', 0.0)], 0.5, rgb_depth_paired=False, sync_slop_s=0.05
    ) == ['no RGB/depth pair within sync_slop 0.050 s']
    assert stale_reasons([InputState('rgb', None)], 0.5, rgb_depth_paired=False) == [
        'rgb missing (nothing received)'
    ]


# ------------------------------------------------------------------------------ before a plan
def test_stale_inputs_stop_with_a_warn_naming_the_topic():
    d = decide(make_plan((0.2, 0.1)), FAR, ['depth stale: age 0.8 s'], LIMITS)
    assert d.cmd == (0.0, 0.0) and d.state == State.INPUTS_BAD and d.level == Level.WARN
    assert d.reason == 'depth stale: age 0.8 s'


def test_no_goal_holds_still():
    d = decide(make_plan((0.2, 0.1)), None, [], LIMITS)
    assert (d.cmd, d.state, d.level) == ((0.0, 0.0), State.WAITING_FOR_GOAL, Level.OK)
    assert 'no goal' in d.reason


def test_goal_within_tolerance_is_reached():
    # |(0.2, 0.1)| = 0.2236 m <= 0.25 m; |(0.2, 0.2)| = 0.2828 m is not
    d = decide(make_plan((0.2, 0.1)), (0.2, 0.1), [], LIMITS)
    assert (d.cmd, d.state, d.level) == ((0.0, 0.0), State.GOAL_REACHED, Level.OK)
    assert d.reason.startswith('goal reached: 0.224 m <= goal_tolerance 0.250 m')
    assert precheck((0.2, 0.2), [], LIMITS) is None
    assert decide(make_plan((0.2, 0.1)), (0.2, 0.2), [], NO_CAPTURE).state == State.DRIVING


def test_non_finite_goal_is_an_error():
    d = precheck((math.nan, 1.0), [], LIMITS)
    assert d.cmd == (0.0, 0.0) and d.level == Level.ERROR


# ------------------------------------------------------------------------------ from the plan
def test_history_not_full_holds_still():
    d = from_plan(make_plan((0.2, 0.4), history_full=False), LIMITS)
    assert (d.cmd, d.state, d.level) == ((0.0, 0.0), State.HISTORY_FILLING, Level.OK)


def test_stopped_plan_turns_in_place_without_forward_motion():
    # the policy's stop turn: v = 0, w = -0.75 rad/s; a v in the cmd is ignored anyway
    d = from_plan(make_plan((0.0, -0.75), risky=True, stopped=True), LIMITS)
    assert d.cmd == (0.0, -0.75) and d.state == State.BLOCKED and d.level == Level.WARN
    assert 'no feasible correction' in d.reason and '-0.75 rad/s' in d.reason
    d = from_plan(make_plan((0.25, 4.0), risky=True, stopped=True), LIMITS)
    assert d.cmd == (0.0, 1.5)  # v dropped, w clamped to 1.5 rad/s


def test_stopped_is_read_from_the_plan_not_re_derived():
    # risky, uncorrected but not stopped (correction off): it drives, state risky
    off = ControlSettings(max_linear_speed=0.3, max_angular_speed=1.5, use_correction=False)
    d = from_plan(make_plan((0.2, 0.1), risky=True), off)
    assert d.cmd == (0.2, 0.1) and d.state == State.RISKY and d.level == Level.OK
    assert 'use_correction false' in d.reason


@pytest.mark.parametrize('cmd', [(math.nan, 0.1), (0.1, math.inf), (-math.inf, math.nan)])
def test_non_finite_command_is_zero_with_an_error(cmd):
    d = from_plan(make_plan(cmd), LIMITS)
    assert (d.cmd, d.state, d.level) == ((0.0, 0.0), State.POLICY_ERROR, Level.ERROR)
    assert 'non-finite' in d.reason


def test_command_is_clamped_to_the_limits():
    assert from_plan(make_plan((0.5, -2.0)), LIMITS).cmd == (0.3, -1.5)
    assert from_plan(make_plan((-0.4, 2.0)), LIMITS).cmd == (-0.3, 1.5)
    d = from_plan(make_plan((0.12, 0.34)), LIMITS)  # within the limits: unchanged
    assert (d.cmd, d.state, d.level) == ((0.12, 0.34), State.DRIVING, Level.OK)


def test_corrected_plan_drives_and_says_by_how_much():
    d = from_plan(make_plan((0.2, 0.6), risky=True, correction_deg=-10.0), LIMITS)
    assert (d.cmd, d.state, d.level) == ((0.2, 0.6), State.CORRECTING, Level.OK)
    assert d.reason == 'risky plan corrected by -10 deg'


def test_policy_error_and_a_missing_plan_stop_with_an_error():
    d = decide(None, FAR, [], LIMITS, policy_error='Policy.step failed: boom')
    assert (d.cmd, d.state, d.level) == ((0.0, 0.0), State.POLICY_ERROR, Level.ERROR)
    assert d.reason == 'Policy.step failed: boom'
    assert decide(None, FAR, [], LIMITS).level == Level.ERROR
    # but a stop that needs no plan still wins (and says what it is)
    assert decide(None, None, [], LIMITS, policy_error='x').state == State.WAITING_FOR_GOAL


def test_plan_and_decide_steps_only_when_a_plan_is_needed():
    calls = []

    def step(**kwargs):
        calls.append(kwargs)
        return make_plan((0.1, 0.2))

    decision, plan = plan_and_decide(step, (0.1, 0.0), [], LIMITS)
    assert decision.state == State.GOAL_REACHED and plan is None and not calls
    decision, plan = plan_and_decide(step, FAR, ['odom missing'], LIMITS)
    assert decision.state == State.INPUTS_BAD and plan is None and not calls
    decision, plan = plan_and_decide(step, FAR, [], LIMITS)
    assert decision.cmd == (0.1, 0.2) and plan is not None
    assert calls == [
        {
            'use_correction': True,
            'risk_threshold': 0.5,
            'correction_threshold': None,
            'max_linear_speed': 0.3,
            'max_angular_speed': 1.5,
        }
    ]


def test_settings_are_checked():
    with pytest.raises(ValueError, match='max_linear_speed'):
        ControlSettings(max_linear_speed=0.0, max_angular_speed=1.0)
    with pytest.raises(ValueError, match='max_angular_speed'):
        ControlSettings(max_linear_speed=1.0, max_angular_speed=math.nan)
    with pytest.raises(ValueError, match='goal_tolerance_m'):
        ControlSettings(max_linear_speed=1.0, max_angular_speed=1.0, goal_tolerance_m=-1.0)
    with pytest.raises(ValueError, match='goal_capture_radius_m'):
        ControlSettings(max_linear_speed=1.0, max_angular_speed=1.0, goal_capture_radius_m=-0.1)


# ------------------------------------------------------------------------------ goal capture
def test_goal_capture_drives_the_arc_through_the_goal_worked_by_hand():
    # goal (0.4, 0.2): d^2 = 0.2, curvature 2 * 0.2 / 0.2 = 2 /m; the plan's 0.2 m/s -> w 0.4
    d = decide(make_plan((0.2, -0.3)), (0.4, 0.2), [], LIMITS)
    assert d.state == State.APPROACHING and d.level == Level.OK
    assert d.cmd == pytest.approx((0.2, 0.4))
    assert 'goal_capture_radius 0.60 m' in d.reason
    # the same plan outside the radius, or with capture off, is driven as planned
    assert decide(make_plan((0.2, -0.3)), (0.6, 0.2), [], LIMITS).cmd == (0.2, -0.3)
    assert decide(make_plan((0.2, -0.3)), (0.4, 0.2), [], NO_CAPTURE).cmd == (0.2, -0.3)


def test_goal_capture_respects_the_limits_and_turns_in_place_to_a_goal_aside():
    slow_turn = ControlSettings(max_linear_speed=0.3, max_angular_speed=1.0)
    # goal (0.2, 0.25), 51 deg: curvature 0.5 / 0.1025 = 4.878 /m; at 0.3 m/s w would be 1.46
    v, w = approach_command((0.2, 0.25), 0.3, slow_turn)
    assert w == pytest.approx(1.0) and v == pytest.approx(1.0 / 4.878, rel=1e-3)
    # more than 60 deg off the heading: turn toward it in place, at the top rate
    assert approach_command((0.0, -0.4), 0.3, LIMITS) == (0.0, -1.5)
    assert approach_command((-0.3, 0.1), 0.3, LIMITS) == (0.0, 1.5)
    # a plan that stops (or backs up) still arrives: at least a quarter of the top speed
    assert approach_command((0.5, 0.0), 0.0, LIMITS) == (0.075, 0.0)
    assert approach_command((0.5, 0.0), -0.2, LIMITS) == (0.075, 0.0)
    assert approach_command((0.5, 0.0), 0.9, LIMITS) == (0.3, 0.0)


@pytest.mark.parametrize(
    'plan',
    [
        make_plan((0.2, 0.6), risky=True, correction_deg=-10.0),
        make_plan((0.2, 0.6), risky=True),
        make_plan((0.0, 0.6), risky=True, stopped=True),
    ],
)
def test_goal_capture_never_overrides_a_risky_plan(plan):
    d = decide(plan, (0.4, 0.2), [], LIMITS)
    assert d.state in (State.CORRECTING, State.RISKY, State.BLOCKED)
    assert d.cmd == from_plan(plan, LIMITS).cmd


def _unicycle_min_distance(settings, goal=(1.5, 0.45), ticks=80, dt=0.1):
    """A plan that always says straight ahead at 0.3 m/s, integrated as a unicycle."""
    x = y = yaw = 0.0
    closest = math.inf
    for _ in range(ticks):
        dx, dy = goal[0] - x, goal[1] - y
        gb = (math.cos(yaw) * dx + math.sin(yaw) * dy, -math.sin(yaw) * dx + math.cos(yaw) * dy)
        closest = min(closest, math.hypot(*gb))
        d = decide(make_plan((0.3, 0.0)), gb, [], settings)
        if d.state == State.GOAL_REACHED:
            break
        v, w = d.cmd
        x, y, yaw = x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + w * dt
    return closest, d.state


def test_goal_capture_turns_a_plan_that_passes_the_goal_into_an_arrival():
    # straight ahead passes 0.45 m beside the goal, outside the 0.25 m tolerance, for ever
    closest, state = _unicycle_min_distance(NO_CAPTURE)
    assert closest == pytest.approx(0.45, abs=0.02) and state == State.DRIVING
    closest, state = _unicycle_min_distance(LIMITS)
    assert state == State.GOAL_REACHED and closest <= 0.25


# ------------------------------------------------------------------------------ node == evaluation
def _node_settings(robot: str, **changes):
    from ea_nav_ros.params import default_settings

    return default_settings(robot, **changes)


class ScriptedPolicy:
    """Returns the next plan of a script and records every call."""

    correction_threshold = 0.5

    def __init__(self, plans) -> None:
        self.plans = list(plans)
        self.calls: list[tuple] = []

    def reset(self) -> None:
        pass

    def step(self, rgb, depth_m, goal_xy, embodiment, stamp_s, **kwargs):
        self.calls.append((rgb.shape, depth_m.shape, tuple(goal_xy), embodiment, stamp_s, kwargs))
        return self.plans.pop(0)


def _frames(rng):
    rgb = rng.integers(0, 256, (64, 64, 3), dtype=np.uint8)
    depth = rng.uniform(0.3, 5.0, (64, 64)).astype(np.float32)
    return rgb, depth


def _run_both(make_policy, ticks, robot='turtlebot4'):
    """Feed the node's tick_decision and PolicyController.act the same ticks
    [(goal_base, seconds)]; returns (node decisions, eval commands, node policy, eval policy)."""
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.evaluate.closed_loop import Observation
    from ea_nav_core.evaluate.controllers import PolicyController
    from ea_nav_ros.decision import tick_decision
    from ea_nav_ros.sync import Frame, FramePair

    node_policy, eval_policy = make_policy(), make_policy()
    # the node's correction_threshold parameter defaults to the policy's (checkpoint's) tau
    settings = _node_settings(robot, correction_threshold=node_policy.correction_threshold)
    profile = robot_profile(robot)
    controller = PolicyController(eval_policy, profile, True, 'ours')
    controller.reset()
    rng = np.random.default_rng(0)
    node_out, eval_out = [], []
    for goal, t_s in ticks:
        stamp_ns = round(t_s * 1e9)
        rgb, depth = _frames(rng)
        pair = FramePair(Frame(stamp_ns, 0, rgb), Frame(stamp_ns, 0, depth))
        goal = np.asarray(goal, np.float32)
        decision, _ = tick_decision(node_policy, pair, goal, [], settings)
        node_out.append(decision)
        obs = Observation(rgb, depth, goal, stamp_ns * 1e-9, (0.0, 0.0, 0.0), None)
        eval_out.append((controller.act(obs), controller.last_decision))
    return node_out, eval_out, node_policy, eval_policy


def test_node_and_evaluation_send_the_same_commands_for_the_same_plans():
    script = [
        make_plan((0.2, 0.1), history_full=False),  # history filling -> hold
        make_plan((0.5, 0.3)),  # v clamped to 0.31 m/s (turtlebot4)
        make_plan((0.0, -0.95), risky=True, stopped=True),  # turn in place
        make_plan((0.1, 3.0), risky=True, correction_deg=15.0),  # w clamped to 1.9 rad/s
        make_plan((math.nan, 0.2)),  # non-finite -> zero, ERROR
        make_plan((0.25, -0.2)),
        make_plan((0.2, -0.3)),  # goal 0.5 m ahead: captured, the arc is straight at 0.2 m/s
    ]
    ticks = [(FAR, 0.1 * i) for i in range(5)]
    ticks += [((0.1, 0.05), 0.5)]  # goal reached: no step on either side
    ticks += [((2.0, 1.0), 0.6), ((0.5, 0.0), 0.7)]
    node_out, eval_out, node_policy, eval_policy = _run_both(lambda: ScriptedPolicy(script), ticks)
    expected = [
        ((0.0, 0.0), 'history_filling'),
        ((0.31, 0.3), 'driving'),
        ((0.0, -0.95), 'blocked'),
        ((0.1, 1.9), 'correcting'),
        ((0.0, 0.0), 'policy_error'),
        ((0.0, 0.0), 'goal_reached'),
        ((0.25, -0.2), 'driving'),
        ((0.2, 0.0), 'approaching_goal'),
    ]
    assert [(d.cmd, d.state) for d in node_out] == expected
    assert [cmd for cmd, _ in eval_out] == [d.cmd for d in node_out]
    assert [d for _, d in eval_out] == node_out  # same state, level and reason too
    # both asked the policy the same questions; tau: the node passes its parameter (default:
    # the policy's own), the evaluation None (the policy's own)
    assert len(node_policy.calls) == len(eval_policy.calls) == 7
    for node_call, eval_call in zip(node_policy.calls, eval_policy.calls, strict=True):
        node_kw, eval_kw = dict(node_call[-1]), dict(eval_call[-1])
        assert node_kw.pop('correction_threshold') == ScriptedPolicy.correction_threshold
        assert eval_kw.pop('correction_threshold') is None
        assert node_kw == eval_kw
        assert node_call[:-1] == eval_call[:-1]


def test_node_and_evaluation_agree_on_the_shipped_policy():
    from ea_nav_core.policy import Policy

    checkpoint = ROOT / 'ea_nav_core' / 'checkpoints' / 'ea_nav_tiny.safetensors'
    ticks = [(FAR, 100.0 + 0.1 * i) for i in range(10)]
    node_out, eval_out, _, _ = _run_both(lambda: Policy.load(checkpoint), ticks)
    # k = 4 frames 0.2 s apart: the first 6 ticks (0.0 .. 0.5 s) hold still
    assert [d.state for d in node_out[:6]] == ['history_filling'] * 6
    assert all(d.state != 'history_filling' for d in node_out[6:])
    for node_d, (cmd, eval_d) in zip(node_out, eval_out, strict=True):
        assert cmd == pytest.approx(node_d.cmd, abs=1e-6)
        assert eval_d.state == node_d.state and eval_d.level == node_d.level
        assert all(math.isfinite(c) for c in cmd)
        assert abs(cmd[0]) <= 0.31 and abs(cmd[1]) <= 1.9


# ------------------------------------------------------------------------ correction_mode
def test_correction_mode_is_passed_to_the_policy_only_when_not_the_default():
    assert 'correction_mode' not in LIMITS.policy_kwargs()
    stop_only = ControlSettings(
        max_linear_speed=0.3, max_angular_speed=1.5, correction_mode='stop_only'
    )
    assert stop_only.policy_kwargs()['correction_mode'] == 'stop_only'
    with pytest.raises(ValueError, match='correction_mode'):
        ControlSettings(max_linear_speed=0.3, max_angular_speed=1.5, correction_mode='x')


def test_policy_controller_threads_stop_only_through_to_the_step():
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.evaluate.closed_loop import Observation
    from ea_nav_core.evaluate.controllers import PolicyController

    policy = ScriptedPolicy([make_plan((0.0, 0.5), risky=True, stopped=True)])
    ctrl = PolicyController(
        policy, robot_profile('turtlebot4'), True, 'stop', correction_mode='stop_only'
    )
    rgb, depth = _frames(np.random.default_rng(0))
    obs = Observation(rgb, depth, FAR, 0.0, (0.0, 0.0, 0.0), None)
    assert ctrl.act(obs) == (0.0, 0.5)
    assert ctrl.last_decision.state == State.BLOCKED
    assert policy.calls[0][-1]['correction_mode'] == 'stop_only'


# ------------------------------------------------------------------------ risk speed cap
def _plan_with_distances(cmd, distances, **kw):
    return dataclasses.replace(make_plan(cmd, **kw), distances=np.asarray(distances, float))


def test_risk_speed_cap_scales_with_the_predicted_clearance_worked_by_hand():
    settings = ControlSettings(max_linear_speed=1.0, max_angular_speed=1.5, risk_speed_floor=0.2)
    clear = _plan_with_distances((0.9, 0.1), np.full(8, 0.8))
    assert risk_speed_cap(clear, settings) == 1.0
    half = _plan_with_distances((0.9, 0.1), [0.6, 0.25, 0.9, 1, 1, 1, 1, 1], risky=True)
    assert risk_speed_cap(half, settings) == pytest.approx(0.5)  # 0.25 / 0.5 of the top speed
    d = from_plan(half, settings)
    assert d.cmd == (pytest.approx(0.5), 0.1) and d.state == State.RISKY  # w is kept
    touching = _plan_with_distances((0.9, 0.1), np.full(8, -0.05), risky=True)
    assert risk_speed_cap(touching, settings) == pytest.approx(0.2)  # never under the floor
    off = ControlSettings(max_linear_speed=1.0, max_angular_speed=1.5, risk_speed_floor=None)
    assert from_plan(touching, off).cmd == (0.9, 0.1)
    with pytest.raises(ValueError, match='risk_speed_floor'):
        ControlSettings(max_linear_speed=1.0, max_angular_speed=1.0, risk_speed_floor=1.5)


def test_verified_correction_settings_reach_the_policy_and_are_checked():
    assert 'correction_min_clearance_m' not in LIMITS.policy_kwargs()  # off by default
    on = ControlSettings(
        max_linear_speed=0.3, max_angular_speed=1.5, correction_min_clearance_m=0.1
    )
    assert on.policy_kwargs()['correction_min_clearance_m'] == pytest.approx(0.1)
    with pytest.raises(ValueError, match='correction_min_clearance_m'):
        ControlSettings(max_linear_speed=0.3, max_angular_speed=1.5, correction_min_clearance_m=-1)


# ------------------------------------------------------------------------ command lookahead
def _ramp_plan(**kw):
    """A plan that starts slow and speeds up (what the policy predicts from a standstill)."""
    actions = np.stack([np.linspace(0.05, 0.4, 8), np.linspace(0.0, 0.7, 8)], axis=1)
    return dataclasses.replace(make_plan((0.05, 0.0), **kw), actions=actions)


def test_command_lookahead_takes_v_from_the_action_named_worked_by_hand():
    plan = _ramp_plan()
    first = ControlSettings(max_linear_speed=1.0, max_angular_speed=1.5)
    assert command_lookahead(plan, first) == (0.05, 0.0)  # the default: plan.cmd as it is
    ahead = ControlSettings(max_linear_speed=1.0, max_angular_speed=1.5, speed_lookahead_steps=2)
    assert command_lookahead(plan, ahead) == (pytest.approx(0.15), 0.0)  # v of action 2, w of 0
    past = dataclasses.replace(ahead, speed_lookahead_steps=20)
    assert command_lookahead(plan, past)[0] == pytest.approx(0.4)  # beyond H: the last action
    d = from_plan(plan, dataclasses.replace(ahead, speed_lookahead_steps=7, max_linear_speed=0.3))
    assert d.cmd == (0.3, 0.0) and d.state == State.DRIVING  # still clamped to the limit


def test_command_lookahead_leaves_risky_plans_and_stop_turns_alone():
    ahead = ControlSettings(max_linear_speed=1.0, max_angular_speed=1.5, speed_lookahead_steps=3)
    stop = dataclasses.replace(_ramp_plan(risky=True, stopped=True), cmd=(0.0, 0.5))
    assert command_lookahead(stop, ahead) == (0.0, 0.5)
    assert from_plan(stop, ahead).cmd == (0.0, 0.5)
    corrected = _ramp_plan(risky=True, correction_deg=10.0)
    assert command_lookahead(corrected, ahead) == (0.05, 0.0)  # near an obstacle: the first action
    d = from_plan(corrected, ahead)
    assert d.cmd == (0.05, 0.0) and d.state == State.CORRECTING


@pytest.mark.parametrize('bad', [-1, 1.5, True, None])
def test_command_lookahead_rejects_what_is_not_a_step_count(bad):
    with pytest.raises(ValueError, match='speed_lookahead_steps'):
        ControlSettings(max_linear_speed=1.0, max_angular_speed=1.0, speed_lookahead_steps=bad)


def test_the_node_passes_its_speed_lookahead_parameter_to_the_decision():
    from ea_nav_ros.decision import control_settings

    assert control_settings(_node_settings('go2')).speed_lookahead_steps == 0
    settings = control_settings(_node_settings('go2', speed_lookahead_steps=2))
    assert settings.speed_lookahead_steps == 2
    assert from_plan(_ramp_plan(), settings).cmd == (pytest.approx(0.15), 0.0)
