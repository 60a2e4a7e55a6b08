"""``ea-nav eval`` end to end on a minimal configuration: every table and plot is produced."""

import json

import numpy as np
import pytest
import torch

from ea_nav_core.cli import build_parser
from ea_nav_core.cli import main as cli_main
from ea_nav_core.correction import BINS_DEG
from ea_nav_core.evaluate.calibrate import (
    TAU_GRID,
    calibrate_checkpoint,
    choose_tau,
    closed_loop_scores,
)
from ea_nav_core.evaluate.closed_loop import run_episode
from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.controllers import ExpertController
from ea_nav_core.evaluate.run import run_evaluation
from ea_nav_core.policy import Policy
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
        save_checkpoint(
            model, paths[name], {'correction_threshold': '0.3'} if name == 'ours' else {}
        )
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
    # tau: the checkpoints' calibrated value ('ours' holds 0.3), else 0.5
    assert summary['correction_threshold'] == 0.3
    assert summary['correction_threshold_no_token'] == 0.5
    assert 'tau = 0.3' in (out / 'table3_correction.md').read_text()
    # calibrating on the generated held-out episode writes tau into a copy of the checkpoint
    calibrated = tmp_path / 'calibrated.safetensors'
    sweep = calibrate_checkpoint(
        checkpoints['noaug'],
        [str(out / '_heldout')],
        calibrated,
        frame_stride=10,
        risk_threshold=5.0,  # one short easy episode has no sample under 0.5 m: take them all
    )
    assert sweep.tau in TAU_GRID and sweep.n_samples > 0
    policy = Policy.load(calibrated)
    assert policy.correction_threshold == sweep.tau
    before = Policy.load(checkpoints['noaug']).model.state_dict()
    after = policy.model.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    scores = closed_loop_scores(policy.model, (0.5,), kinds=('easy',), episodes=1)
    assert set(scores) == {0.5} and scores[0.5]['easy']['SR'] in (0.0, 1.0)
    assert scores[0.5]['mean_SR'] == scores[0.5]['easy']['SR']


def _p(bins_p: dict) -> np.ndarray:
    p = np.zeros(19)
    for deg, value in bins_p.items():
        p[BINS_DEG == deg] = value
    return p


def _f(bins: set) -> np.ndarray:
    return np.isin(BINS_DEG, sorted(bins))


def test_choose_tau_maximises_csr_under_the_mda_bound():
    # A: only +10 feasible (p 0.3); B: -5 feasible (p 0.6) but 0 deg (p 0.25) infeasible;
    # C: only +20 feasible (p 0.35).
    p = np.stack([_p({10: 0.3, 0: 0.1}), _p({-5: 0.6, 0: 0.25}), _p({20: 0.35})])
    feas = np.stack([_f({10}), _f({-5}), _f({20})])
    # tau 0.2: A -> 10 ok, B -> 0 (smallest |angle| above tau) wrong, C -> 20 ok:
    #   CSR 2/3, MDA (10 + 0 + 20) / 3 = 10 deg.  tau 0.5: only B -> -5 ok: CSR 1/3, MDA 5.
    sweep = choose_tau(p, feas, taus=(0.2, 0.5), max_mda_deg=15.0)
    assert sweep.tau == 0.2 and sweep.n_samples == 3
    assert sweep.rows[0]['CSR'] == pytest.approx(2 / 3)
    assert sweep.rows[0]['MDA'] == pytest.approx(10.0)
    assert sweep.rows[1]['decoded'] == pytest.approx(1 / 3)
    assert choose_tau(p, feas, taus=(0.2, 0.5), max_mda_deg=8.0).tau == 0.5
    none_ok = choose_tau(p, feas, taus=(0.2, 0.5), max_mda_deg=4.0)
    assert none_ok.tau == 0.5 and 'smallest MDA' in none_ok.criterion
    # equal CSR: the larger tau
    assert choose_tau(p[:2], feas[:2], taus=(0.2, 0.5)).tau == 0.5
    with pytest.raises(ValueError, match='no high-risk'):
        choose_tau(np.zeros((0, 19)), np.zeros((0, 19), bool))


def test_cli_correction_threshold_flag_defaults_to_the_checkpoint():
    parser = build_parser()
    assert parser.parse_args(['eval']).correction_threshold is None
    assert parser.parse_args(['eval', '--correction-threshold', '0.3']).correction_threshold == 0.3


def test_cli_rejects_an_unknown_experiment(capsys):
    assert cli_main(['eval', '--experiments', 'nonsense']) == 2
    assert 'nonsense' in capsys.readouterr().err
