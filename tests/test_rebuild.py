"""``ea-nav rebuild`` end to end at toy sizes: every step runs, the log records it, and a second
run resumes (nothing is redone, the checkpoint stays byte-identical)."""

import json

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
