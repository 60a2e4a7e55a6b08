"""Policy runtime: the correction gate on hand-made heads, frame cache, history, loading."""

import math

import numpy as np
import pytest
import torch

from ea_nav_core.correction import BINS_DEG, rotate_trajectory
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.model.checkpoint import save_checkpoint
from ea_nav_core.model.kinematics import actions_to_waypoints
from ea_nav_core.policy import CheckpointError, Plan, Policy, stop_turn_side

TB4 = Embodiment.preset('turtlebot4')
GO2 = Embodiment.preset('go2')


def frames(n, seed=0, h=48, w=64):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        rgb = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
        depth = rng.uniform(0.3, 5.0, (h, w)).astype(np.float32)
        depth[:3] = np.nan
        yield rgb, depth


def make_model(seed=0):
    torch.manual_seed(seed)
    return EANav(EANavConfig.preset('tiny')).eval()


def force_heads(model, dist_m, feasible_deg, dx_m=0.05):
    """Constant heads: every step drives dx_m straight, every distance is dist_m, and the bins
    in feasible_deg get p = sigmoid(8), the others sigmoid(-8)."""
    with torch.no_grad():
        last = model.action_prediction.mlp[-1]
        last.weight.zero_()
        last.bias.copy_(torch.tensor([dx_m, 0.0, 0.0]) / model.normaliser.delta_scale)
        dist = model.spatial_perception.head[-1]
        dist.weight.zero_()
        dist.bias.fill_(dist_m)
        corr = model.risk_aware_correction.head[-1]
        corr.weight.zero_()
        corr.bias.copy_(torch.tensor([8.0 if b in feasible_deg else -8.0 for b in BINS_DEG]))
    return model


def one_step(policy, **kw):
    rgb, depth = next(frames(1))
    return policy.step(rgb, depth, [2.0, 0.0], TB4, 0.0, **kw)


# --- the gate -----------------------------------------------------------------------------------


def test_risky_plan_is_rotated_by_the_smallest_feasible_bin():
    policy = Policy(force_heads(make_model(), dist_m=0.2, feasible_deg={10.0, -15.0, 30.0}))
    plan = one_step(policy, max_angular_speed=1.0)
    straight = np.stack([0.05 * np.arange(1, 9), np.zeros(8)], axis=1)
    assert np.allclose(plan.raw_waypoints, straight, atol=1e-6)
    assert plan.risky and not plan.stopped and plan.correction_deg == 10.0
    assert plan.feasibility.shape == (19,)
    a = math.radians(10.0)
    expected = np.stack(
        [0.05 * np.arange(1, 9) * math.cos(a), 0.05 * np.arange(1, 9) * math.sin(a)], axis=1
    )
    assert np.allclose(plan.waypoints, expected, atol=1e-6)
    assert np.allclose(plan.waypoints, rotate_trajectory(plan.raw_waypoints, 10.0, (0, 0)))
    # first arc through w1 at 10 deg off the heading: turns 20 deg in 0.2 s, length 0.05 a/sin a
    assert plan.actions[0, 1] == pytest.approx(math.radians(20.0) / 0.2, rel=1e-5)
    assert plan.actions[0, 0] == pytest.approx(0.05 * a / math.sin(a) / 0.2, rel=1e-5)
    assert np.allclose(
        actions_to_waypoints(torch.from_numpy(plan.actions), 0.2).numpy(),
        plan.waypoints,
        atol=1e-9,
    )
    assert plan.cmd == (pytest.approx(plan.actions[0, 0]), 1.0)  # w clamped to the limit
    # the rotated plan is re-checked: the (constant) head says 0.2 m again, raw kept apart
    assert np.allclose(plan.distances, 0.2, atol=1e-5)
    assert np.allclose(plan.raw_distances, 0.2, atol=1e-5)


def set_corr_logits(model, logits_by_deg, rest=-8.0):
    """Constant correction head: bin b gets logit logits_by_deg.get(b, rest)."""
    with torch.no_grad():
        corr = model.risk_aware_correction.head[-1]
        corr.weight.zero_()
        corr.bias.copy_(torch.tensor([logits_by_deg.get(float(b), rest) for b in BINS_DEG]))
    return model


def step_at(policy, goal, stamp_s=0.0, **kw):
    rgb, depth = next(frames(1))
    return policy.step(rgb, depth, goal, TB4, stamp_s, **kw)


def test_no_feasible_bin_stops_forward_motion_and_turns_in_place():
    policy = Policy(force_heads(make_model(), dist_m=0.1, feasible_deg=set()))
    plan = one_step(policy, max_angular_speed=1.0)  # goal (2, 0): ahead, p symmetric -> left
    assert plan.risky and plan.stopped and plan.correction_deg is None
    assert plan.cmd == (0.0, 0.5)  # half the angular limit, CCW
    assert plan.cmd[0] == 0.0
    assert np.all(plan.waypoints == 0)
    assert np.all(plan.actions[:, 0] == 0) and np.all(plan.actions[:, 1] == 0.5)
    assert plan.raw_waypoints[-1, 0] == pytest.approx(0.4, abs=1e-6)


def test_stop_turn_goes_to_the_goal_side_when_the_bins_are_symmetric():
    policy = Policy(force_heads(make_model(), dist_m=0.1, feasible_deg=set()))
    plan = step_at(policy, [1.0, -1.0], max_angular_speed=2.0)
    assert plan.stopped and plan.cmd == (0.0, -1.0)  # goal on the right: CW at 2.0 / 2


def test_stop_turn_follows_the_p_weighted_side_over_the_goal_side():
    model = force_heads(make_model(), dist_m=0.1, feasible_deg=set())
    # -30 deg has p = sigmoid(-0.5) = 0.38 < tau: nothing decodes, but the right looks better
    policy = Policy(set_corr_logits(model, {-30.0: -0.5}))
    plan = step_at(policy, [1.0, 1.0], max_angular_speed=1.0)  # goal on the left
    assert plan.stopped and plan.feasibility[BINS_DEG == -30.0][0] == pytest.approx(0.3775, 1e-3)
    assert plan.cmd == (0.0, -0.5)


def test_stop_turn_rate_keyword_default_limit_and_zero():
    policy = Policy(force_heads(make_model(), dist_m=0.1, feasible_deg=set()))
    assert one_step(policy, max_angular_speed=1.0, stop_turn_rate_rad_s=0.3).cmd == (0.0, 0.3)
    clamped = one_step(policy, max_angular_speed=1.0, stop_turn_rate_rad_s=2.0)
    assert clamped.cmd == (0.0, 1.0) and np.all(clamped.actions[:, 1] == 1.0)
    assert one_step(policy).cmd == (0.0, 0.5)  # no limit: DEFAULT_STOP_TURN_RATE_RAD_S
    still = one_step(policy, stop_turn_rate_rad_s=0.0)
    assert still.stopped and still.cmd == (0.0, 0.0) and np.all(still.actions == 0)
    with pytest.raises(ValueError, match='stop_turn_rate_rad_s'):
        one_step(policy, stop_turn_rate_rad_s=-0.1)
    with pytest.raises(ValueError, match='stop_clear_margin_m'):
        one_step(policy, stop_clear_margin_m=float('nan'))


def test_stop_turn_keeps_its_side_until_a_tick_is_not_stopped():
    policy = Policy(force_heads(make_model(), dist_m=0.1, feasible_deg=set()))
    kw = {'max_angular_speed': 1.0}
    assert step_at(policy, [1.0, 1.0], 0.0, **kw).cmd == (0.0, 0.5)
    assert step_at(policy, [1.0, -1.0], 0.1, **kw).cmd == (0.0, 0.5)  # still left
    # 0.1 m clears a 0.05 m threshold, but not the 0.2 m margin a running stop turn adds
    held = step_at(policy, [1.0, -1.0], 0.15, risk_threshold=0.05, **kw)
    assert held.risky and held.stopped and held.cmd == (0.0, 0.5)
    free = step_at(policy, [1.0, -1.0], 0.2, risk_threshold=0.05, stop_clear_margin_m=0.0, **kw)
    assert not free.risky and not free.stopped
    assert free.cmd[0] == pytest.approx(0.25, rel=1e-5)
    assert step_at(policy, [1.0, -1.0], 0.3, **kw).cmd == (0.0, -0.5)  # chosen afresh
    policy.reset()
    assert step_at(policy, [1.0, 1.0], 0.0, **kw).cmd == (0.0, 0.5)


def test_default_tau_comes_from_the_checkpoint(tmp_path):
    model = set_corr_logits(force_heads(make_model(), dist_m=0.1, feasible_deg=set()), {10: -1})
    plain = tmp_path / 'plain.safetensors'
    calibrated = tmp_path / 'calibrated.safetensors'
    save_checkpoint(model, plain)
    save_checkpoint(model, calibrated, {'correction_threshold': '0.2'})
    assert one_step(Policy.load(plain)).stopped  # p(10 deg) = 0.27 < 0.5
    loaded = Policy.load(calibrated)
    assert loaded.correction_threshold == 0.2
    assert one_step(loaded).correction_deg == 10.0
    assert one_step(loaded, correction_threshold=0.5).stopped  # an explicit float wins
    assert one_step(Policy(model, correction_threshold=0.2)).correction_deg == 10.0
    bad = tmp_path / 'bad_tau.safetensors'
    save_checkpoint(model, bad, {'correction_threshold': 'high'})
    with pytest.raises(CheckpointError, match='correction_threshold'):
        Policy.load(bad)


def test_stop_turn_side_helper():
    p = np.full(19, 0.1)
    assert stop_turn_side(p, goal_y_m=-0.3) == -1
    assert stop_turn_side(p, goal_y_m=0.0) == 1
    p[BINS_DEG == 45.0] = 0.2  # mean 45 * 0.1 / 2.0 = 2.25 deg < 2.5: still ambiguous
    assert stop_turn_side(p, goal_y_m=-0.3) == -1
    p[BINS_DEG == 45.0] = 0.3  # mean 45 * 0.2 / 2.1 = 4.3 deg: left
    assert stop_turn_side(p, goal_y_m=-0.3) == 1
    assert stop_turn_side(np.zeros(19), goal_y_m=0.5) == 1


def test_safe_plan_is_left_alone_and_correction_not_run():
    policy = Policy(force_heads(make_model(), dist_m=1.2, feasible_deg={20.0}))
    plan = one_step(policy, max_linear_speed=0.2)
    assert not plan.risky and plan.correction_deg is None and plan.feasibility is None
    assert np.array_equal(plan.waypoints, plan.raw_waypoints)
    assert plan.cmd == (0.2, pytest.approx(0.0, abs=1e-6))  # 0.25 m/s clamped to 0.2


def test_correction_off_and_zero_bin_keep_the_raw_plan():
    policy = Policy(force_heads(make_model(), dist_m=0.2, feasible_deg={0.0, 5.0}))
    off = one_step(policy, use_correction=False)
    assert off.risky and off.correction_deg is None and not off.stopped
    assert np.array_equal(off.waypoints, off.raw_waypoints)
    zero = one_step(policy)
    assert zero.correction_deg == 0.0 and np.array_equal(zero.waypoints, zero.raw_waypoints)


def test_thresholds_move_the_gate():
    policy = Policy(force_heads(make_model(), dist_m=0.4, feasible_deg={-5.0}))
    assert one_step(policy, risk_threshold=0.5).correction_deg == -5.0
    assert not one_step(policy, risk_threshold=0.3).risky
    assert one_step(policy, correction_threshold=0.99999).stopped


# --- history and cache ----------------------------------------------------------------------


def test_frame_cache_gives_the_same_plan_as_recomputing_all_frames():
    model = make_model()
    cached, recomputed = Policy(model), Policy(model, cache_frames=False)
    for i, (rgb, depth) in enumerate(frames(10, seed=4)):
        a = cached.step(rgb, depth, [1.5, -0.5], TB4, 0.1 * i, risk_threshold=10.0)
        b = recomputed.step(rgb, depth, [1.5, -0.5], TB4, 0.1 * i, risk_threshold=10.0)
        assert a.history_full == b.history_full
        for key in ('raw_waypoints', 'raw_distances', 'waypoints', 'feasibility'):
            assert np.allclose(getattr(a, key), getattr(b, key), atol=1e-5), key


def test_each_frame_is_encoded_once():
    model = make_model()
    seen = []
    model.input_encoder.rgb_encoder.register_forward_hook(
        lambda mod, inp, out: seen.append(inp[0].shape[0])
    )
    policy = Policy(model)
    for i, (rgb, depth) in enumerate(frames(6)):
        policy.step(rgb, depth, [1.0, 0.0], TB4, 0.2 * i)
    assert seen == [1] * 6


def test_history_fills_at_the_frame_interval_and_resets_on_a_time_jump():
    policy = Policy(make_model())  # k = 4 at 0.2 s: full once 0.6 s of frames are kept
    full = [
        policy.step(rgb, d, [1.0, 0.0], TB4, 0.1 * i).history_full
        for i, (rgb, d) in enumerate(frames(8))
    ]
    assert full == [False] * 6 + [True] * 2
    rgb, d = next(frames(1))
    assert not policy.step(rgb, d, [1.0, 0.0], TB4, 0.05).history_full  # stamp went back
    policy.reset()
    assert not policy.step(rgb, d, [1.0, 0.0], TB4, 5.0).history_full


def test_embodiment_changes_between_ticks_without_reload():
    policy = Policy(make_model())
    ((rgb, depth),) = frames(1)
    a = policy.step(rgb, depth, [1.0, 0.0], TB4, 0.0)
    b = policy.step(rgb, depth, [1.0, 0.0], GO2, 0.0)
    assert not np.allclose(a.raw_distances, b.raw_distances)
    c = policy.step(rgb, depth, [1.0, 0.0], TB4, 0.0)
    assert np.allclose(a.raw_distances, c.raw_distances, atol=1e-6)


# --- loading and inputs -------------------------------------------------------------------------


def test_load_from_checkpoint_reproduces_the_plan(tmp_path):
    model = make_model()
    path = tmp_path / 'tiny.safetensors'
    save_checkpoint(model, path, {'trained': 'false'})
    a = one_step(Policy(model))
    b = one_step(Policy.load(path))
    assert isinstance(b, Plan) and np.array_equal(a.raw_waypoints, b.raw_waypoints)
    bad = tmp_path / 'bad.safetensors'
    bad.write_text('nope')
    with pytest.raises(CheckpointError):
        Policy.load(bad)


def test_bf16_path_stays_close_to_fp32():
    fp32 = one_step(Policy(make_model()))
    bf16 = one_step(Policy(make_model(), precision='bf16'))
    assert np.abs(fp32.raw_waypoints - bf16.raw_waypoints).max() < 0.02
    assert bf16.raw_waypoints.dtype == np.float64


@pytest.mark.parametrize(
    'kwargs, match',
    [
        ({'rgb': np.zeros((4, 4), np.uint8)}, 'rgb'),
        ({'rgb': np.zeros((4, 4, 3), np.float32)}, 'rgb'),
        ({'depth': np.zeros((4, 4, 1), np.float32)}, 'depth_m'),
        ({'goal': [1.0, float('nan')]}, 'goal_xy'),
        ({'stamp': float('inf')}, 'stamp_s'),
        ({'max_linear_speed': -1.0}, 'max_linear_speed'),
    ],
)
def test_bad_inputs_are_named(kwargs, match):
    policy = Policy(make_model())
    ((rgb, depth),) = frames(1)
    with pytest.raises(ValueError, match=match):
        policy.step(
            kwargs.get('rgb', rgb),
            kwargs.get('depth', depth),
            kwargs.get('goal', [1.0, 0.0]),
            TB4,
            kwargs.get('stamp', 0.0),
            max_linear_speed=kwargs.get('max_linear_speed'),
        )
    with pytest.raises(TypeError, match='Embodiment'):
        policy.step(rgb, depth, [1.0, 0.0], TB4.as_vector(), 0.0)


# --- correction_mode='stop_only' (evaluation ablation) ------------------------------------------


def test_stop_only_never_rotates_a_risky_plan_it_stops_and_turns():
    model = force_heads(make_model(), dist_m=0.2, feasible_deg={10.0, -15.0, 30.0})
    full = one_step(Policy(model), max_angular_speed=1.0)
    assert full.correction_deg == 10.0 and not full.stopped  # the default: rotated by 10 deg
    policy = Policy(model)
    for t in range(4):
        plan = step_at(
            policy, [2.0, 0.0], 0.1 * t, max_angular_speed=1.0, correction_mode='stop_only'
        )
        assert plan.risky and plan.stopped and plan.correction_deg is None
        assert plan.cmd[0] == 0.0 and np.all(plan.waypoints == 0)
        assert plan.feasibility is not None  # the head still chooses the side of the turn
    # p-weighted mean bin angle (10 - 15 + 30) / 3 > 0: left, at half the angular limit
    assert plan.cmd == (0.0, 0.5)
    # the 0 deg bin feasible: the full mode drives the raw plan, stop_only still stops
    model0 = force_heads(make_model(), dist_m=0.2, feasible_deg={0.0})
    assert one_step(Policy(model0)).correction_deg == 0.0
    stop0 = one_step(Policy(model0), correction_mode='stop_only')
    assert stop0.stopped and stop0.correction_deg is None


def test_stop_only_leaves_safe_plans_and_correction_off_alone():
    safe = Policy(force_heads(make_model(), dist_m=2.0, feasible_deg=set()))
    a = one_step(safe, correction_mode='stop_only')
    b = one_step(Policy(force_heads(make_model(), dist_m=2.0, feasible_deg=set())))
    assert not a.risky and not a.stopped and a.cmd == b.cmd
    risky = Policy(force_heads(make_model(), dist_m=0.2, feasible_deg={10.0}))
    off = one_step(risky, use_correction=False, correction_mode='stop_only')
    assert off.risky and not off.stopped and off.correction_deg is None and off.cmd[0] > 0
    with pytest.raises(ValueError, match='correction_mode'):
        one_step(risky, correction_mode='rotate')


# --- verified correction ------------------------------------------------------------------------


def test_verified_correction_takes_the_smallest_bin_that_both_heads_clear():
    from ea_nav_core.correction import verified_correction

    p = np.full(19, 0.1)
    p[BINS_DEG == 0.0] = 0.9  # the correction head likes the plan as it is ...
    p[BINS_DEG == 10.0] = 0.8
    p[BINS_DEG == -20.0] = 0.8
    d = np.full(19, 0.5)
    d[BINS_DEG == 0.0] = 0.02  # ... Spatial Perception predicts a collision along it
    d[BINS_DEG == 10.0] = 0.05
    assert verified_correction(p, d, 0.5, 0.1) == -20.0
    assert verified_correction(p, d, 0.5, 0.0) == 0.0  # a lower floor lets bin 0 through
    assert verified_correction(p, d, 0.5, 0.6) is None  # nothing clears 0.6 m
    d[BINS_DEG == -20.0] = np.nan
    assert verified_correction(p, d, 0.5, 0.1) is None  # NaN never clears
    with pytest.raises(ValueError, match='19 bins'):
        verified_correction(p, d[:5], 0.5, 0.1)


def test_policy_verified_correction_uses_the_batched_bin_distances():
    # constant heads: every rotated plan is predicted at 0.2 m, bins 10 and -15 are feasible
    policy = Policy(force_heads(make_model(), dist_m=0.2, feasible_deg={10.0, -15.0}))
    clears = one_step(policy, max_angular_speed=1.0, correction_min_clearance_m=0.1)
    assert clears.correction_deg == 10.0 and not clears.stopped
    assert np.allclose(clears.distances, 0.2, atol=1e-5)
    policy.reset()
    blocked = one_step(policy, max_angular_speed=1.0, correction_min_clearance_m=0.3)
    assert blocked.stopped and blocked.correction_deg is None and blocked.cmd[0] == 0.0
    policy.reset()
    unverified = one_step(policy, max_angular_speed=1.0)
    assert unverified.correction_deg == 10.0
    # the batch gives what one call per rotated plan gives
    model = make_model(3)
    policy = Policy(model)
    rgb, depth = next(frames(1))
    policy.step(rgb, depth, [2.0, 0.5], TB4, 0.0)
    with torch.inference_mode():
        r, d, g, m = policy._tensors(rgb, depth, np.array([2.0, 0.5]), TB4)
        feats = model.encode_frames(r[None, None].expand(1, 4, *r.shape))
        out = model.forward_from_cache(feats, model.encode_depth(d[None]), g, m)
        raw = out['waypoints'][0].double().numpy()
        batch = policy._bin_distances(out['context'], raw, m)
        for i, a in enumerate(BINS_DEG):
            wp = torch.from_numpy(rotate_trajectory(raw, a, (0, 0)).astype(np.float32))[None]
            one = model.predict_distances(out['context'], wp, m)[0][0].double().numpy()
            assert np.allclose(batch[i], one, atol=1e-5), a


def test_verified_stop_turn_goes_to_the_clearest_side():
    from ea_nav_core.policy import clearest_side

    d = np.full((19, 8), 0.05)
    d[BINS_DEG == -30.0] = 0.4
    assert clearest_side(d, np.zeros(19), goal_y_m=1.0) == -1  # right, though the goal is left
    d[BINS_DEG == 0.0] = 0.9
    assert clearest_side(d, np.zeros(19), goal_y_m=1.0) == 1  # bin 0: the goal's side
