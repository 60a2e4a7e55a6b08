"""Training data and loop: sample timing, hindsight goals, bags, risk labels, loss, resume."""

import math

import numpy as np
import pytest
import torch
from safetensors.torch import load_file

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_labels import RiskLabels
from ea_nav_core.data.samples import (
    SampleTiming,
    build_sample,
    future_pose_indices,
    history_indices,
    odom_to_base,
    poses_to_actions,
)
from ea_nav_core.data.sim_dataset import load_sim_episodes
from ea_nav_core.data.training_set import TrainingSet
from ea_nav_core.train.config import TrainConfig
from ea_nav_core.train.loop import train
from ea_nav_core.train.metrics_log import MetricsLog, read_metrics_csv
from ea_nav_core.train.optim import cosine_lr

TIMING = SampleTiming.from_intervals(4, 8, 0.2, 0.2, 0.1)  # the tiny preset's intervals


@pytest.fixture(scope='module')
def episodes_dir(tmp_path_factory):
    from ea_nav_core.sim.episodes import generate_episodes

    out = tmp_path_factory.mktemp('episodes')
    # two short, successful Go2 runs (about 60 steps each)
    generate_episodes(
        out, 2, kinds=('easy', 'gap'), categories=('go2',), seed=3, image_size=64, progress=False
    )
    return out


def _line_record(n=30, speed=0.5, yaw=0.0, goal=(10.0, 0.0)):
    """A body driving straight along its heading at ``speed`` m/s, 0.1 s per step."""
    t = np.arange(n) * 0.1
    pose = np.stack(
        [speed * t * math.cos(yaw), speed * t * math.sin(yaw), np.full(n, yaw)], axis=1
    ).astype(np.float32)
    return EpisodeRecord(
        rgb=np.zeros((n, 64, 64, 3), np.uint8),
        depth=np.ones((n, 64, 64), np.float16),
        pose=pose,
        action=np.tile([speed, 0.0], (n, 1)).astype(np.float32),
        embodiment=np.array([0.34, 0.34, 0.35, 0.015], np.float32),
        intrinsics=np.array([[33.7, 0, 31.5], [0, 33.7, 31.5], [0, 0, 1.0]]),
        camera_height_m=0.33,
        camera_pitch_rad=0.17,
        dt_s=0.1,
        goal_odom=np.array(goal),
        source='line',
    )


def test_timing_strides_and_indices():
    assert (TIMING.frame_stride, TIMING.horizon_stride) == (2, 2)
    assert history_indices(5, TIMING).tolist() == [0, 1, 3, 5]  # t-6 and t-4 clamp to 0/1
    assert history_indices(0, TIMING).tolist() == [0, 0, 0, 0]
    assert history_indices(9, TIMING).tolist() == [3, 5, 7, 9]
    # horizon t+2 .. t+16, held at the last step (index 19) past the end
    assert future_pose_indices(10, 20, TIMING).tolist() == [12, 14, 16, 18, 19, 19, 19, 19]
    with pytest.raises(ValueError, match='frame_interval_s'):
        SampleTiming.from_intervals(4, 8, 0.25, 0.2, 0.1)


def test_odom_to_base_and_unicycle_actions_by_hand():
    # robot at (1, 2) facing +y: the point (1, 3) is 1 m straight ahead, (0, 2) 1 m to its left
    pts = odom_to_base(np.array([[1.0, 3.0], [0.0, 2.0]]), np.array([1.0, 2.0, math.pi / 2]))
    np.testing.assert_allclose(pts, [[1.0, 0.0], [0.0, 1.0]], atol=1e-12)
    # 1 m straight in 0.5 s: v = 2 m/s, w = 0
    a = poses_to_actions(np.array([[0, 0, 0], [1.0, 0, 0]]), 0.5)
    np.testing.assert_allclose(a, [[2.0, 0.0]], atol=1e-6)
    # a quarter circle of radius 1 m in 1 s: arc pi/2 m, turn pi/2 rad
    a = poses_to_actions(np.array([[0, 0, 0], [1.0, 1.0, math.pi / 2]]), 1.0)
    np.testing.assert_allclose(a, [[math.pi / 2, math.pi / 2]], atol=1e-6)
    # driving backwards 0.3 m in 0.1 s
    a = poses_to_actions(np.array([[0, 0, 0], [-0.3, 0, 0]]), 0.1)
    np.testing.assert_allclose(a, [[-3.0, 0.0]], atol=1e-6)


def test_sample_targets_and_hindsight_goal_by_hand():
    rec = _line_record(n=40, speed=0.5, yaw=math.pi / 2, goal=(0.0, 10.0))
    rng = np.random.default_rng(0)
    s = build_sample(rec, 4, TIMING, rng, hindsight_prob=0.0)
    assert s['rgb'].shape == (4, 3, 64, 64) and s['depth'].shape == (1, 64, 64)
    # 0.5 m/s for 0.2 s per waypoint, straight ahead in the base frame
    np.testing.assert_allclose(s['traj'][:, 0], 0.1 * np.arange(1, 9), atol=1e-5)
    np.testing.assert_allclose(s['traj'][:, 1], 0.0, atol=1e-5)
    np.testing.assert_allclose(s['actions'], np.tile([0.5, 0.0], (8, 1)), atol=1e-5)
    # the true goal: 10 m - 0.2 m travelled = 9.8 m ahead
    np.testing.assert_allclose(s['goal'], [9.8, 0.0], atol=1e-5)
    assert s['hindsight'] == 0.0
    # hindsight: a point of the recording after the horizon (t + 16 .. 39): 0.6 .. 1.75 m ahead
    for _ in range(20):
        h = build_sample(rec, 4, TIMING, rng, hindsight_prob=1.0)
        assert h['hindsight'] == 1.0
        x = h['goal'][0]
        assert abs(h['goal'][1]) < 1e-5 and 0.6 - 1e-5 <= x <= 1.75 + 1e-5
        assert abs(round(x / 0.05) * 0.05 - x) < 1e-4  # on the 5 cm grid of the recording
    # at the end the plan is held: standing still, zero actions
    end = build_sample(rec, 39, TIMING, rng, hindsight_prob=0.0)
    np.testing.assert_allclose(end['traj'], 0.0, atol=1e-6)
    np.testing.assert_allclose(end['actions'], 0.0, atol=1e-6)


def test_sim_dataset_batches(episodes_dir):
    recs, counts = load_sim_episodes([episodes_dir])
    assert counts['files'] == 2 and counts['kept'] == 2
    assert recs and recs[0].dt_s == pytest.approx(0.1)
    ts = TrainingSet(recs, TIMING, hindsight_prob=0.5)
    b = ts.batch(step=3, batch_size=5, seed=1)
    shapes = {k: tuple(v.shape) for k, v in b.items()}
    assert shapes == {
        'rgb': (5, 4, 3, 64, 64),
        'depth': (5, 1, 64, 64),
        'goal': (5, 2),
        'embodiment': (5, 4),
        'actions': (5, 8, 2),
        'traj': (5, 8, 2),
    }
    assert float(b['rgb'].min()) >= 0.0 and float(b['rgb'].max()) <= 1.0
    again = ts.batch(step=3, batch_size=5, seed=1)
    # a pure function of (seed, step); depth holds NaN for "no return"
    assert all(np.array_equal(b[k].numpy(), again[k].numpy(), equal_nan=True) for k in b)
    other = ts.batch(step=4, batch_size=5, seed=1)
    assert not torch.equal(b['goal'], other['goal'])


def test_bag_record_resampled_from_odometry(tmp_path):
    from ea_nav_core.bagtools.synthetic import main as write_bag
    from ea_nav_core.data.bag_dataset import load_bag_record, parse_embodiment_spec

    # 2 s straight at 0.2 m/s, odometry 30 Hz, RGB-D 15 Hz at 32 x 24 px, fx = fy = 24 px
    write_bag([str(tmp_path / 'bag'), '--seconds', '2.0', '--width', '32', '--height', '24',
               '--focal', '24'])  # fmt: skip
    rec = load_bag_record(tmp_path / 'bag', 'turtlebot4', image_size=64)
    assert rec.goal_odom is None  # bags carry no goal: every sample is relabelled
    assert rec.rgb.shape == (rec.length, 64, 64, 3) and rec.length >= 18
    np.testing.assert_allclose(rec.pose[:4, 0], [0.0, 0.02, 0.04, 0.06], atol=1e-6)
    np.testing.assert_allclose(rec.action[:-1], np.tile([0.2, 0.0], (rec.length - 1, 1)),
                               atol=1e-5)  # fmt: skip
    # 32 -> 64 px: fx doubles, cx = (15.5 + 0.5) * 2 - 0.5; 24 -> 64 px: fy x 8/3
    np.testing.assert_allclose(rec.intrinsics[0], [48.0, 0.0, 31.5])
    np.testing.assert_allclose(rec.intrinsics[1], [0.0, 64.0, (11.5 + 0.5) * 64 / 24 - 0.5])
    body, height, _ = parse_embodiment_spec('0.5,0.4,0.3,0.05')
    assert body.width == 0.4 and height is None
    with pytest.raises(ValueError, match='robot preset'):
        parse_embodiment_spec('huge')
    s = build_sample(rec, 2, TIMING, np.random.default_rng(0), hindsight_prob=0.0)
    assert s['goal'][0] > 0.0 and abs(s['goal'][1]) < 1e-6


def test_risk_labels_roundtrip_and_stage2_mix(tmp_path):
    rec = _line_record(n=20)
    h = 8
    wp = np.tile(np.linspace(0.1, 0.8, h)[:, None] * [1.0, 0.0], (3, 1, 1)).astype(np.float32)
    dist = np.array([np.full(h, 2.0), np.full(h, -0.1), np.full(h, 0.2)], np.float32)
    feas = np.zeros((3, 19), bool)
    feas[1, 0] = feas[2, 18] = True
    labels = RiskLabels([0, 0, 0], [4, 4, 4], [True, False, False], wp, dist, feas, ['line'])
    labels.save(tmp_path / 'labels.npz')
    assert [p.name for p in tmp_path.iterdir()] == ['labels.npz']  # no temporary file left
    back = RiskLabels.load(tmp_path / 'labels.npz', expected_sources=['line'])
    assert back.n_risk == 2 and back.frame_index().tolist() == [[0, 4]]
    with pytest.raises(ValueError, match='other episodes'):
        RiskLabels.load(tmp_path / 'labels.npz', expected_sources=['another'])
    always = TrainingSet([rec], TIMING, risk_labels=back, risk_fraction=1.0)
    b = always.batch(0, 16, seed=0, with_labels=True)
    assert torch.all(b['corr_mask'] == 1) and torch.all(b['dist_mask'] == 1)
    assert torch.all(b['dist'].min(dim=1).values < 0.5)  # only the two risk trajectories
    never = TrainingSet([rec], TIMING, risk_labels=back, risk_fraction=0.0)  # "w/o Aug"
    b = never.batch(0, 8, seed=0, with_labels=True)
    assert torch.all(b['dist'] == 2.0) and torch.all(b['corr_mask'] == 0)


def test_cosine_schedule_by_hand():
    assert cosine_lr(0, 100, 1e-3, 1e-4) == pytest.approx(1e-3)
    assert cosine_lr(50, 100, 1e-3, 1e-4) == pytest.approx(5.5e-4)
    assert cosine_lr(100, 100, 1e-3, 1e-4) == pytest.approx(1e-4)
    assert cosine_lr(4, 100, 1e-3, 1e-4, warmup_steps=10) == pytest.approx(5e-4)


def test_metrics_log_resume_drops_later_rows(tmp_path):
    log = MetricsLog(tmp_path, tensorboard=False)
    for step in (10, 20, 30):
        log.log(step, {'loss': 1.0 / step})
    log.close()
    log = MetricsLog(tmp_path, resume_step=20, tensorboard=False)
    log.log(30, {'loss': 0.5, 'lr': 1e-4})
    rows = read_metrics_csv(tmp_path / 'metrics.csv')
    assert [r['step'] for r in rows] == [10, 20, 30]
    assert rows[-1]['loss'] == 0.5 and rows[-1]['lr'] == 1e-4 and 'lr' not in rows[0]


def test_a_few_steps_lower_the_loss_on_a_fixed_batch(episodes_dir):
    from ea_nav_core.model import EANav, EANavConfig

    recs, _ = load_sim_episodes([episodes_dir])
    batch = TrainingSet(recs, TIMING).batch(0, 4, seed=0)
    model = EANav(EANavConfig.preset('tiny'))
    opt = torch.optim.Adam(model.parameters(), lr=2e-3)
    losses = []
    for _ in range(12):
        loss, _ = model(batch, stage='pretrain')
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0], losses


def _cfg(data, out, **kw):
    base = dict(
        stage='pretrain',
        data=[str(data)],
        out_dir=str(out),
        steps=6,
        batch_size=4,
        log_every=2,
        ckpt_every=100,
        warmup_steps=2,
        threads=1,
        progress=False,
        seed=5,
    )
    base.update(kw)
    return TrainConfig(**base)


def test_resume_gives_the_uninterrupted_parameters(episodes_dir, tmp_path):
    train(_cfg(episodes_dir, tmp_path / 'full'))
    part = _cfg(episodes_dir, tmp_path / 'split', stop_after=3)
    summary = train(part)
    assert summary['steps_done'] == 3 and not (tmp_path / 'split' / 'model.safetensors').exists()
    resumed = train(_cfg(episodes_dir, tmp_path / 'split', resume=True))
    assert resumed['resumed_from'] == 3 and resumed['steps_done'] == 6
    a = load_file(tmp_path / 'full' / 'model.safetensors')
    b = load_file(tmp_path / 'split' / 'model.safetensors')
    assert a.keys() == b.keys()
    assert all(torch.equal(a[k], b[k]) for k in a)
    start = load_file(tmp_path / 'split' / 'state.safetensors')
    assert any('optim.' in k for k in start)
    rows = read_metrics_csv(tmp_path / 'split' / 'metrics.csv')
    assert [r['step'] for r in rows] == [2, 3, 4, 6]  # 3: logged when it stopped
    # a resume with other settings is refused and names the field
    with pytest.raises(ValueError, match='lr_max'):
        train(_cfg(episodes_dir, tmp_path / 'split', resume=True, lr_max=5e-3))


def test_finetune_stage_runs_with_risk_labels(episodes_dir, tmp_path):
    train(_cfg(episodes_dir, tmp_path / 's1', steps=2))
    s = train(
        _cfg(
            episodes_dir,
            tmp_path / 's2',
            stage='finetune',
            steps=2,
            label_stride=8,
            init_from=str(tmp_path / 's1' / 'model.safetensors'),
        )
    )
    assert s['steps_done'] == 2
    rows = read_metrics_csv(tmp_path / 's2' / 'metrics.csv')
    assert 'loss_distance' in rows[-1] and 'loss_correction' in rows[-1]
    assert list(episodes_dir.glob('risk_labels_*.npz'))


def test_heads_only_finetune_keeps_the_plan_and_trains_the_two_heads(episodes_dir, tmp_path):
    train(_cfg(episodes_dir, tmp_path / 's1', steps=2))
    init = tmp_path / 's1' / 'model.safetensors'
    train(
        _cfg(
            episodes_dir,
            tmp_path / 'heads',
            stage='finetune',
            steps=3,
            label_stride=8,
            init_from=str(init),
            heads_only=True,
            freeze_encoders=False,  # heads_only freezes the encoders whatever this says
        )
    )
    before = load_file(init)
    after = load_file(tmp_path / 'heads' / 'model.safetensors')
    heads = ('spatial_perception.', 'risk_aware_correction.')
    plan_keys = [k for k in before if not k.startswith(heads)]
    assert plan_keys and all(torch.equal(before[k], after[k]) for k in plan_keys)
    moved = [k for k in before if k.startswith(heads) and not torch.equal(before[k], after[k])]
    assert any(k.startswith(heads[0]) for k in moved) and any(
        k.startswith(heads[1]) for k in moved
    )
    with pytest.raises(ValueError, match='heads_only'):
        TrainConfig(data=['x'], stage='finetune', heads_only=True)  # no --init-from
    with pytest.raises(ValueError, match='heads_only'):
        TrainConfig(data=['x'], init_from=str(init), heads_only=True)  # stage 1
    assert 'heads_only' not in TrainConfig(data=['x']).resume_key()


def test_default_optimizer_leaves_idle_weights_alone():
    """With Adam's L2 decay in the gradient, a weight whose data gradient is ~0 moves by ~lr a
    step (Adam normalises the decay term) and collapses to 0: that blinded the encoders of the
    old shipped model. The default (decoupled AdamW) shrinks it by lr * wd a step only."""
    from ea_nav_core.train.config import TrainConfig
    from ea_nav_core.train.optim import build_optimizer

    def run(name):
        w = torch.nn.Parameter(torch.full((4,), 0.1))
        opt = build_optimizer([w], name, lr=1e-3, weight_decay=1e-4)
        for _ in range(200):
            opt.zero_grad()
            (w.sum() * 0.0).backward()  # no data gradient at all
            opt.step()
        return float(w.detach().abs().max())

    cfg = TrainConfig(data=['x'])
    assert run(cfg.optimizer) > 0.0999  # decoupled: 0.1 * (1 - 1e-7) ** 200
    assert run('adam') < 0.01  # the collapse the default avoids


def test_feasible_clearance_is_checked_and_keeps_old_resume_keys():
    with pytest.raises(ValueError, match='feasible_clearance_m'):
        TrainConfig(data=['x'], feasible_clearance_m=-0.1)
    assert 'feasible_clearance_m' not in TrainConfig(data=['x']).resume_key()
    assert TrainConfig(data=['x'], feasible_clearance_m=0.1).resume_key()['feasible_clearance_m']
