"""``ea-nav rebuild`` end to end at toy sizes: every step runs, the log records it, and a second
run resumes (nothing is redone, the checkpoint stays byte-identical)."""

import json

import numpy as np
import pytest

from ea_nav_core.model.checkpoint import read_metadata
from ea_nav_core.train.rebuild import RebuildConfig, rebuild


def test_rebuild_runs_every_step_and_resumes(tmp_path):
    cfg = RebuildConfig(
        out_dir=str(tmp_path / 'rb'),
        workers=1,
        threads=1,
        expert_episodes=2,
        stage1_steps=2,
        dagger_rounds=1,
        dagger_episodes=1,
        dagger_steps=2,
        stage2_steps=2,
        label_stride=12,
        val_episodes=1,
        batch_size=4,
        progress=False,
    )
    final = rebuild(cfg)
    log = json.loads((tmp_path / 'rb' / 'rebuild_log.json').read_text())
    assert list(log) == ['data', 'stage1', 'dagger_1', 'stage2', 'calibrate']
    assert log['dagger_1']['rollouts']['episodes'] == 1
    meta = read_metadata(final)
    assert meta['train_stage'] == 'finetune'
    assert 0.0 < float(meta['correction_threshold']) < 1.0
    assert json.loads(meta['train_data'])[-1].endswith('dagger_1')
    before = final.read_bytes()
    assert rebuild(cfg) == final and final.read_bytes() == before


def test_rebuild_refuses_a_wrong_pair_before_any_work(tmp_path):
    from ea_nav_core.train.rebuild import parse_pairs

    assert parse_pairs(['curb:go2', 'gap:scaled_robot']) == (
        ('curb', 'go2'),
        ('gap', 'scaled_robot'),
    )
    for wrong in ('curb', 'curb:robot_dog', 'stairs:go2'):
        with pytest.raises(ValueError, match=wrong):
            rebuild(RebuildConfig(out_dir=str(tmp_path / 'r'), dagger_pairs=[wrong]))
    assert not (tmp_path / 'r').exists()


@pytest.mark.parametrize(
    ('field', 'value', 'named'),
    [
        ('dagger_kinds', ['gap', 'stairs'], 'stairs'),
        ('dagger_robots', ['go2', 'robot_dog'], 'robot_dog'),
        ('dagger_kinds', [], 'dagger_kinds is empty'),
    ],
)
def test_rebuild_refuses_an_unknown_kind_or_robot_before_any_work(tmp_path, field, value, named):
    """A typo in the rollouts' mix used to surface only when a rollout drew it."""
    with pytest.raises(ValueError, match=named) as err:
        rebuild(RebuildConfig(out_dir=str(tmp_path / 'r'), **{field: value}))
    assert field in str(err.value)
    assert not (tmp_path / 'r').exists()


def test_rebuild_continues_from_a_checkpoint(tmp_path):
    """``init_checkpoint`` + ``first_round``: no stage 1, only the later rounds run, from that
    checkpoint, with their own world-body pairs, the round BC's own peak lr and the rollouts'
    controller (the depth guard, the correction gate and the look-around on), the earlier
    run's round data joined by ``extra_data``, and still views for the look-around drawn from
    the same pairs."""
    base = dict(workers=1, threads=1, expert_episodes=2, stage1_steps=2, dagger_episodes=1,
                dagger_steps=2, stage2_steps=2, label_stride=12, val_episodes=1, batch_size=4,
                progress=False)  # fmt: skip
    first = rebuild(RebuildConfig(out_dir=str(tmp_path / 'a'), dagger_rounds=1, **base))
    cfg = RebuildConfig(
        out_dir=str(tmp_path / 'b'),
        dagger_rounds=2,
        init_checkpoint=str(first),
        first_round=2,
        dagger_robots=['go2'],
        dagger_pairs=['overhang:turtlebot4'],  # takes the place of kinds x robots
        dagger_lr_max=2e-4,
        dagger_guard=True,
        dagger_correction=True,
        dagger_scan=True,
        extra_data=[str(tmp_path / 'a' / 'data' / 'dagger_1')],
        scan_views=1,
        scan_view_headings=2,
        **base,
    )
    final = rebuild(cfg)
    log = json.loads((tmp_path / 'b' / 'rebuild_log.json').read_text())
    assert list(log) == ['data', 'scan_views', 'dagger_2', 'stage2', 'calibrate']
    assert log['scan_views']['views'] == 2
    views = sorted((tmp_path / 'b' / 'data' / 'scan_views').glob('episode_*.npz'))
    assert len(views) == 2 and bool(np.load(views[0])['scan_view'])
    assert (str(np.load(views[0])['world_kind']), str(np.load(views[0])['category'])) == (
        'overhang',
        'turtlebot4',
    )
    round_cfg = json.loads((tmp_path / 'b' / 'dagger_2' / 'train_config.json').read_text())
    assert round_cfg['init_from'] == str(first)
    assert round_cfg['lr_max'] == 2e-4 and round_cfg['lr_min'] == 2e-5
    assert round_cfg['data'][-1].endswith('dagger_2') and len(round_cfg['data']) == 4
    assert round_cfg['data'][1] == str(tmp_path / 'a' / 'data' / 'dagger_1')
    assert round_cfg['data'][2] == str(tmp_path / 'b' / 'data' / 'scan_views')
    stage2_cfg = json.loads((tmp_path / 'b' / 'stage2' / 'train_config.json').read_text())
    assert stage2_cfg['data'] == round_cfg['data']
    ep = np.load(tmp_path / 'b' / 'data' / 'dagger_2' / 'episode_00000.npz')
    assert float(ep['beta']) == 0.25
    assert (str(ep['world_kind']), str(ep['category'])) == ('overhang', 'turtlebot4')
    assert bool(ep['guard']) and bool(ep['use_correction']) and bool(ep['start_scan'])
    first_round = np.load(tmp_path / 'a' / 'data' / 'dagger_1' / 'episode_00000.npz')
    assert not bool(first_round['guard']) and not bool(first_round['use_correction'])
    assert not bool(first_round['start_scan'])
    assert json.loads(read_metadata(final)['train_data'])[-1].endswith('dagger_2')


def test_rebuild_rejects_a_missing_init_checkpoint_or_round(tmp_path):
    def cfg(name, **kw):
        return RebuildConfig(out_dir=str(tmp_path / name), expert_episodes=0, progress=False, **kw)

    with pytest.raises(FileNotFoundError, match='init_checkpoint'):
        rebuild(cfg('c', init_checkpoint=str(tmp_path / 'missing.safetensors')))
    present = tmp_path / 'x.safetensors'
    present.write_bytes(b'')
    with pytest.raises(ValueError, match='first_round'):
        rebuild(cfg('d', init_checkpoint=str(present), first_round=3, dagger_rounds=2))
    with pytest.raises(FileNotFoundError, match='extra_data'):
        rebuild(cfg('e', init_checkpoint=str(present), extra_data=[str(tmp_path / 'none')]))
