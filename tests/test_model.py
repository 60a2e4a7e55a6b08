"""EA-Nav model (tiny preset): config, kinematics, shapes, Uni-Mask, Sub-Grad, checkpoints."""

import dataclasses
import math

import numpy as np
import pytest
import torch

from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.model.checkpoint import (
    CheckpointError,
    load_checkpoint,
    read_metadata,
    save_checkpoint,
)
from ea_nav_core.model.kinematics import (
    actions_to_deltas,
    actions_to_waypoints,
    deltas_to_actions,
    waypoints_to_actions,
)

H, K = 8, 4


def make_batch(cfg, B=3, seed=0):
    g = torch.Generator().manual_seed(seed)
    S = cfg.image_size
    depth = torch.rand(B, 1, S, S, generator=g) * 4 + 0.2
    depth[:, :, :4, :4] = float('nan')
    return {
        'rgb': torch.rand(B, K, 3, S, S, generator=g),
        'depth': depth,
        'goal': torch.randn(B, 2, generator=g) * 2,
        'embodiment': torch.tensor(
            [[0.34, 0.34, 0.35, 0.015], [0.7, 0.31, 0.4, 0.15], [0.14, 0.18, 0.19, 0.01]]
        )[:B],
        'actions': torch.stack(
            [torch.rand(B, H, generator=g) * 0.3, (torch.rand(B, H, generator=g) - 0.5)], dim=-1
        ),
        'traj': torch.cumsum(torch.rand(B, H, 2, generator=g) * 0.1, dim=1),
        'dist': torch.rand(B, H, generator=g) * 2 - 0.2,
        'feasible': (torch.rand(B, 19, generator=g) > 0.5).float(),
        'dist_mask': torch.tensor([True, True, False])[:B],
        'corr_mask': torch.tensor([True, False, True])[:B],
    }


@pytest.fixture
def tiny():
    torch.manual_seed(0)
    return EANav(EANavConfig.preset('tiny')).eval()


# --- config ---------------------------------------------------------------------------------


def test_paper_preset_matches_the_appendix_table():
    cfg = EANavConfig.preset('paper')
    assert (cfg.image_size, cfg.history, cfg.horizon, cfg.width) == (224, 4, 8, 384)
    assert (cfg.num_rgb_tokens, cfg.num_depth_tokens, cfg.num_context_tokens) == (64, 64, 130)
    assert (cfg.encoder_layers, cfg.spatial_layers, cfg.correction_layers) == (6, 3, 3)
    assert (cfg.num_bins, cfg.risk_threshold_m) == (19, 0.5)
    assert cfg.rgb_encoder == 'dinov3_vits16' and cfg.depth_encoder == 'convnext_tiny'
    assert cfg.freeze_rgb_encoder


def test_tiny_preset_keeps_the_ratios():
    cfg = EANavConfig.preset('tiny')
    assert (cfg.history, cfg.horizon, cfg.num_bins) == (4, 8, 19)
    assert cfg.num_rgb_tokens == cfg.num_depth_tokens
    assert cfg.encoder_layers == 2 * cfg.spatial_layers == 2 * cfg.correction_layers


@pytest.mark.parametrize(
    'field, value',
    [
        ('width', 63),
        ('history', 0),
        ('num_bins', 18),
        ('frame_interval_s', -0.1),
        ('rgb_encoder', 'vgg'),
        ('rgb_weights_path', 'w.pth'),
        ('rgb_std', (1, 0, 1)),
    ],
)
def test_config_rejects_bad_values_naming_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        EANavConfig.preset('tiny', **{field: value})


def test_config_json_round_trip():
    cfg = EANavConfig.preset('tiny', frame_interval_s=0.3, embodiment_mean=(1, 2, 3, 4))
    assert EANavConfig.from_json(cfg.to_json()) == cfg
    with pytest.raises(ValueError, match='unknown fields'):
        EANavConfig.from_json('{"wdith": 3}')


# --- kinematics (hand-worked) ---------------------------------------------------------------


def test_quarter_circle_and_straight_line():
    # v = pi/2 m/s, w = pi/2 rad/s for 1 s: a quarter of the unit circle, ends at (1, 1).
    a = torch.tensor([[[math.pi / 2, math.pi / 2], [1.0, 0.0]]], dtype=torch.float64)
    w = actions_to_waypoints(a, 1.0)
    # then 1 m straight along the new heading (+y): (1, 2)
    assert torch.allclose(w, torch.tensor([[[1.0, 1.0], [1.0, 2.0]]], dtype=torch.float64))
    back = waypoints_to_actions(w, 1.0)
    assert torch.allclose(back, a, atol=1e-12)


def test_conversions_invert_each_other_and_reverse_driving():
    g = torch.Generator().manual_seed(1)
    a = torch.stack(
        [torch.rand(5, H, generator=g) * 2 - 1, torch.rand(5, H, generator=g) * 4 - 2], dim=-1
    ).double()
    dt = 0.2
    assert torch.allclose(waypoints_to_actions(actions_to_waypoints(a, dt), dt), a, atol=1e-9)
    assert torch.allclose(deltas_to_actions(actions_to_deltas(a, dt), dt), a, atol=1e-9)
    # reverse at 0.5 m/s for 0.2 s: 0.1 m behind the robot
    w = actions_to_waypoints(torch.tensor([[-0.5, 0.0]], dtype=torch.float64), dt)
    assert torch.allclose(w, torch.tensor([[-0.1, 0.0]], dtype=torch.float64))


def test_kinematics_gradients_are_finite_at_zero_turn_rate():
    a = torch.zeros(1, H, 2, dtype=torch.float64)
    a[..., 0] = 0.3
    a.requires_grad_(True)
    actions_to_waypoints(a, 0.2).sum().backward()
    assert torch.isfinite(a.grad).all() and a.grad.abs().sum() > 0
    w = actions_to_waypoints(a.detach(), 0.2).requires_grad_(True)
    waypoints_to_actions(w, 0.2).sum().backward()
    assert torch.isfinite(w.grad).all()


def test_standing_still_gives_zero_actions():
    assert torch.equal(waypoints_to_actions(torch.zeros(H, 2), 0.2), torch.zeros(H, 2))


# --- shapes -----------------------------------------------------------------------------------


def test_every_part_has_the_documented_shapes(tiny):
    cfg = tiny.cfg
    b = make_batch(cfg, B=2)
    with torch.no_grad():
        feats = tiny.encode_frames(b['rgb'])
        assert feats.shape[:3] == (2, K, cfg.rgb_tokens_per_frame)
        depth_tokens = tiny.encode_depth(b['depth'])
        assert depth_tokens.shape == (2, cfg.num_depth_tokens, cfg.width)
        context, queries = tiny.encode_context(feats, depth_tokens, b['goal'], b['embodiment'])
        assert context.shape == (2, cfg.num_context_tokens, cfg.width)
        assert queries.shape == (2, H, cfg.width)
        deltas, actions, waypoints = tiny.predict_actions(queries)
        assert (deltas.shape, actions.shape, waypoints.shape) == ((2, H, 3), (2, H, 2), (2, H, 2))
        dist, z_dist = tiny.predict_distances(context, waypoints, b['embodiment'])
        assert dist.shape == (2, H) and z_dist.shape == (2, H, cfg.width)
        logits = tiny.predict_feasibility_logits(context, z_dist, waypoints)
        assert logits.shape == (2, 19)
        out = tiny.plan(b['rgb'], b['depth'], b['goal'], b['embodiment'])
    assert torch.allclose(out['waypoints'], actions_to_waypoints(out['actions'], 0.2), atol=1e-6)
    assert ((out['p_corr'] > 0) & (out['p_corr'] < 1)).all()


def test_invalid_depth_is_read_as_no_return(tiny):
    b = make_batch(tiny.cfg, B=1)
    zeros = b['depth'].clone()
    zeros[torch.isnan(zeros)] = 0.0
    with torch.no_grad():
        assert torch.equal(tiny.encode_depth(b['depth']), tiny.encode_depth(zeros))


# --- Uni-Mask and Sub-Grad --------------------------------------------------------------------


@pytest.mark.parametrize('uni_mask', [True, False])
def test_action_queries_never_change_the_context(uni_mask):
    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('tiny', uni_mask=uni_mask)).eval()
    g = torch.Generator().manual_seed(3)
    context = torch.randn(2, model.cfg.num_context_tokens, model.cfg.width, generator=g)
    q1 = torch.randn(2, H, model.cfg.width, generator=g)
    q2 = q1 + torch.randn(2, H, model.cfg.width, generator=g)
    with torch.no_grad():
        c1, a1 = model.input_encoder.run_transformer(context, q1)
        c2, a2 = model.input_encoder.run_transformer(context, q2)
    assert not torch.equal(a1, a2)
    if uni_mask:
        assert torch.equal(c1, c2)  # to the bit
    else:
        assert not torch.allclose(c1, c2)


@pytest.mark.parametrize('masked', [False, True])
def test_keep_last_gives_the_last_rows_of_the_full_pass_and_their_gradients(masked):
    from ea_nav_core.model.layers import Transformer

    torch.manual_seed(0)
    net = Transformer(32, 4, layers=2, mlp_ratio=4.0, dropout=0.0)
    g = torch.Generator().manual_seed(1)
    x = torch.randn(2, 11, 32, generator=g, requires_grad=True)
    mask = torch.rand(11, 11, generator=g) > 0.3 if masked else None
    if mask is not None:
        mask |= torch.eye(11, dtype=torch.bool)  # every row may attend to itself
    full = net(x, mask)[:, -3:]
    tail = net(x, mask, keep_last=3)
    assert tail.shape == (2, 3, 32)
    torch.testing.assert_close(tail, full, atol=1e-5, rtol=1e-5)
    (grad_full,) = torch.autograd.grad(full.square().sum(), x)
    (grad_tail,) = torch.autograd.grad(tail.square().sum(), x)
    torch.testing.assert_close(grad_tail, grad_full, atol=1e-5, rtol=1e-5)
    assert grad_tail[:, :8].abs().sum() > 0  # the earlier rows are still read
    with pytest.raises(ValueError, match='keep_last'):
        net(x, keep_last=12)


@pytest.mark.parametrize('sub_grad', [True, False])
def test_spatial_loss_reaches_the_context_only_with_sub_grad(sub_grad):
    torch.manual_seed(0)
    cfg = EANavConfig.preset(
        'tiny', sub_grad=sub_grad, action_loss_weight=0.0, correction_loss_weight=0.0
    )
    model = EANav(cfg).train()
    loss, logs = model(make_batch(cfg), stage='finetune')
    loss.backward()
    enc = model.input_encoder.transformer
    enc_grad = sum(float(p.grad.abs().sum()) for p in enc.parameters() if p.grad is not None)
    head_grad = sum(float(p.grad.abs().sum()) for p in model.spatial_perception.parameters())
    assert head_grad > 0
    assert (enc_grad > 0) == sub_grad
    assert logs['loss'] == pytest.approx(logs['loss_distance'])


def test_pretraining_trains_only_the_action_branch():
    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('tiny')).train()
    batch = make_batch(model.cfg)
    for key in ('traj', 'dist', 'feasible', 'dist_mask', 'corr_mask'):
        del batch[key]
    loss, logs = model(batch, stage='pretrain')
    loss.backward()
    assert set(logs) == {
        'loss',
        'loss_action',
        'waypoint_ade_m',
        'rgb_feature_std',
        'depth_token_std',
    }
    assert logs['depth_token_std'] > 0 and logs['rgb_feature_std'] > 0  # the encoders see
    assert all(p.grad is None for p in model.spatial_perception.parameters())
    assert all(p.grad is None for p in model.risk_aware_correction.parameters())
    assert model.action_prediction.mlp[0].weight.grad.abs().sum() > 0
    with pytest.raises(KeyError, match='traj'):
        model(batch, stage='finetune')


def test_masked_samples_do_not_count():
    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('tiny')).eval()
    b = make_batch(model.cfg)
    with torch.no_grad():
        _, logs1 = model(b)
        b['dist'][2] += 100.0  # sample 2 is outside dist_mask
        b['feasible'][1] = 1 - b['feasible'][1]  # sample 1 is outside corr_mask
        _, logs2 = model(b)
    assert logs1 == logs2


def test_a_few_steps_lower_the_loss_on_a_fixed_batch():
    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('tiny')).train()
    batch = make_batch(model.cfg)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], lr=1e-3)
    first = None
    for _ in range(15):
        loss, logs = model(batch)
        first = logs['loss'] if first is None else first
        opt.zero_grad()
        loss.backward()
        opt.step()
    assert logs['loss'] < 0.7 * first


# --- checkpoints ------------------------------------------------------------------------------


def test_saving_one_model_twice_gives_the_same_bytes(tiny, tmp_path):
    # safetensors orders the metadata keys at random; the header is written sorted
    extra = {key: str(i) for i, key in enumerate('abcdefgh')}
    files = [tmp_path / f'm{i}.safetensors' for i in range(4)]
    for path in files:
        save_checkpoint(tiny, path, extra)
    assert len({path.read_bytes() for path in files}) == 1
    assert {k: v for k, v in read_metadata(files[0]).items() if k in extra} == extra
    loaded = load_checkpoint(files[0])
    for name, tensor in tiny.state_dict().items():
        assert torch.equal(loaded.state_dict()[name], tensor.float()), name


def test_save_load_gives_the_same_outputs(tiny, tmp_path):
    path = tmp_path / 'm.safetensors'
    save_checkpoint(tiny, path, {'trained': 'false'})
    meta = read_metadata(path)
    assert meta['trained'] == 'false' and meta['format'] == 'ea_nav/1'
    loaded = load_checkpoint(path)
    assert loaded.cfg == tiny.cfg and not loaded.training
    b = make_batch(tiny.cfg, B=2)
    with torch.no_grad():
        o1 = tiny.plan(b['rgb'], b['depth'], b['goal'], b['embodiment'])
        o2 = loaded.plan(b['rgb'], b['depth'], b['goal'], b['embodiment'])
    for key in ('waypoints', 'distances', 'p_corr'):
        assert torch.equal(o1[key], o2[key])
    # the normalisation buffers travel with the weights
    assert torch.equal(loaded.normaliser.delta_scale, tiny.normaliser.delta_scale)


def test_checkpoint_mismatch_names_the_tensor(tiny, tmp_path):
    from safetensors.torch import load_file, save_file

    path = tmp_path / 'm.safetensors'
    save_checkpoint(tiny, path)
    meta = read_metadata(path)
    state = load_file(path)
    state['spatial_perception.traj_pos'] = torch.zeros(1, 9, tiny.cfg.width)
    save_file(state, str(path), metadata=meta)
    with pytest.raises(CheckpointError, match='spatial_perception.traj_pos'):
        load_checkpoint(path)
    del state['spatial_perception.traj_pos']
    save_file(state, str(path), metadata=meta)
    with pytest.raises(CheckpointError, match='lacks tensor .spatial_perception.traj_pos'):
        load_checkpoint(path)


def test_bad_checkpoint_files_raise_checkpoint_error(tmp_path):
    from safetensors.torch import save_file

    assert issubclass(CheckpointError, ValueError)
    with pytest.raises(CheckpointError, match='does not exist'):
        load_checkpoint(tmp_path / 'missing.safetensors')
    junk = tmp_path / 'junk.safetensors'
    junk.write_bytes(b'\x80\x04 not a safetensors file')
    with pytest.raises(CheckpointError, match='not a readable'):
        load_checkpoint(junk)
    foreign = tmp_path / 'foreign.safetensors'
    save_file({'x': torch.zeros(2)}, str(foreign))
    with pytest.raises(CheckpointError, match='no EA-Nav metadata'):
        load_checkpoint(foreign)


def test_config_is_frozen_and_replace_validates():
    cfg = EANavConfig.preset('tiny')
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.width = 3
    with pytest.raises(ValueError, match='heads'):
        dataclasses.replace(cfg, heads=5)
    assert np.isclose(cfg.horizon * cfg.horizon_dt_s, 1.6)


def test_distance_loss_near_gain_weighs_errors_at_obstacles_up():
    from ea_nav_core.model.losses import distance_loss

    target = torch.tensor([[0.1, 2.5]])
    mask = torch.ones(1, dtype=torch.bool)
    near_err = target + torch.tensor([[0.3, 0.0]])  # 0.3 m too optimistic at a wall
    far_err = target + torch.tensor([[0.0, 0.3]])  # the same error 2.5 m out
    plain = [float(distance_loss(p, target, mask, 3.0, 0.1)) for p in (near_err, far_err)]
    assert plain[0] == pytest.approx(plain[1])  # gain 0: the paper's plain Huber
    near, far = (
        float(distance_loss(p, target, mask, 3.0, 0.1, 3.0, 0.5)) for p in (near_err, far_err)
    )
    assert near > 3.0 * far  # 1 + 3 exp(-0.2) = 3.46 vs 1 + 3 exp(-5) = 1.02
    assert far == pytest.approx(plain[1] * (1 + 3 * math.exp(-5.0)), rel=1e-5)


def test_gate_loss_scores_the_thresholded_minimum():
    from ea_nav_core.model.losses import gate_loss

    target = torch.tensor([[2.0, 0.3, 2.0], [2.0, 0.8, 2.0]])  # risky, safe (delta 0.5)
    mask = torch.ones(2, dtype=torch.bool)
    right = torch.tensor([[2.0, 0.2, 2.0], [2.0, 0.9, 2.0]])
    wrong = torch.tensor([[2.0, 0.9, 2.0], [2.0, 0.2, 2.0]])  # a miss and a false alarm
    assert float(gate_loss(wrong, target, mask, 0.5, 0.1)) > 5 * float(
        gate_loss(right, target, mask, 0.5, 0.1)
    )
    # only the waypoint holding the minimum gets a gradient, pushed across the threshold
    pred = wrong.clone().requires_grad_(True)
    gate_loss(pred, target, mask, 0.5, 0.1).backward()
    # descent lowers the missed minimum and raises the false alarm's
    assert pred.grad[0, 1] > 0 and pred.grad[1, 1] < 0
    assert float(pred.grad[:, [0, 2]].abs().sum()) == 0.0
    assert float(gate_loss(wrong, target, torch.zeros(2, dtype=torch.bool), 0.5, 0.1)) == 0.0


def test_gate_weight_adds_the_gate_term_and_keeps_old_config_json():
    torch.manual_seed(0)
    cfg = EANavConfig.preset('tiny')
    assert 'distance_gate_weight' not in cfg.to_json()  # files from before it keep their bytes
    assert EANavConfig.from_json(cfg.to_json()) == cfg
    gated = dataclasses.replace(cfg, distance_gate_weight=0.5)
    assert EANavConfig.from_json(gated.to_json()) == gated
    model = EANav(cfg).eval()
    batch = make_batch(cfg)
    with torch.no_grad():
        _, plain = model(batch)
        model.cfg = gated
        _, logs = model(batch)
    assert 'loss_gate' not in plain and logs['loss_gate'] > 0
    assert logs['loss'] == pytest.approx(plain['loss'] + 0.5 * logs['loss_gate'], rel=1e-5)
