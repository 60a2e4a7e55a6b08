"""``ea-nav eval`` end to end on a minimal configuration: every table and plot is produced."""

import json

import pytest

from ea_nav_core.cli import main as cli_main
from ea_nav_core.evaluate.closed_loop import run_episode
from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.controllers import ExpertController
from ea_nav_core.evaluate.run import run_evaluation
from ea_nav_core.sim.catalogue import body_sizes
from ea_nav_core.sim.worlds import make_world


@pytest.fixture(scope='module')
def checkpoints(tmp_path_factory):
    from ea_nav_core.model import EANav, EANavConfig
    from ea_nav_core.model.checkpoint import save_checkpoint
    from ea_nav_core.train.metrics_log import MetricsLog

    root = tmp_path_factory.mktemp('ckpt')
    paths = {}
    for name, token in (('ours', True), ('noaug', True), ('notoken', False)):
        model = EANav(EANavConfig.preset('tiny', use_embodiment_token=token))
        paths[name] = root / f'{name}.safetensors'
        save_checkpoint(model, paths[name])
    runs = []
    for name in ('pretrain_token', 'pretrain_notoken'):
        run = root / name
        run.mkdir()
        save_checkpoint(EANav(EANavConfig.preset('tiny')), run / 'model.safetensors')
        log = MetricsLog(run, tensorboard=False)
        for step, loss in ((10, 0.5), (20, 0.3)):
            log.log(step, {'loss_action': loss})
        runs.append(str(run))
    paths['runs'] = runs
    return paths


def test_expert_reaches_the_goal_in_closed_loop():
    profile = body_sizes('go2')['Body']
    world = make_world('gap', 2)
    out = run_episode(world, profile, ExpertController(world, profile), 'expert', 'Body')
    assert out.success and not out.collided
    # arrival counts within the 0.25 m goal tolerance, so the path may be that much shorter
    assert out.path_length_m >= out.straight_m - 0.25
    assert out.route in world.routes


def test_minimal_evaluation_writes_every_table(checkpoints, tmp_path):
    out = tmp_path / 'reports'
    cfg = EvalConfig(
        out=str(out),
        checkpoint=str(checkpoints['ours']),
        no_aug_checkpoint=str(checkpoints['noaug']),
        no_token_checkpoint=str(checkpoints['notoken']),
        pretrain_runs=checkpoints['runs'],
        test_episodes=1,
        test_frame_stride=40,
        episodes=1,
        embodiment_episodes=1,
        ablation_episodes=1,
        max_steps=8,
        threads=1,
    )
    written = run_evaluation(cfg)
    names = {p.name for p in written}
    assert {
        'table2_perception.md',
        'table3_correction.md',
        'table4_navigation.md',
        'table5_embodiment.md',
        'fig7b_pretrain_ablation.md',
        'README.md',
    } <= names
    for png in (
        'table2_perception.png',
        'table3_correction.png',
        'table4_navigation.png',
        'fig8_turtlebot4_gap.png',
        'fig8_go2_curb.png',
        'fig7b_pretrain_ablation.png',
    ):
        assert (out / png).stat().st_size > 1000, png
    table4 = (out / 'table4_navigation.md').read_text()
    for method in ('Ours (w/ corr)', 'Ours (w/o corr)', 'embodiment token', 'expert', 'reactive'):
        assert method in table4
    table2 = (out / 'table2_perception.md').read_text()
    for size in ('| S |', '| S+ |', '| M |', '| M+ |', '| L |'):
        assert size in table2
    summary = json.loads((out / 'summary.json').read_text())
    assert set(summary['navigation']) == {
        'ours_corr',
        'ours_nocorr',
        'ours_notoken',
        'expert',
        'reactive',
    }
    sr = summary['navigation']['expert']['easy']['SR']
    assert 0.0 <= sr <= 1.0


def test_cli_rejects_an_unknown_experiment(capsys):
    assert cli_main(['eval', '--experiments', 'nonsense']) == 2
    assert 'nonsense' in capsys.readouterr().err
