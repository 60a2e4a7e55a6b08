"""``ea-nav eval`` end to end on a minimal configuration (every table and plot is produced),
and the pieces that decide its numbers: route matching, world selection, exact test labels,
parallel workers equal to a serial run."""

import csv
import dataclasses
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
from ea_nav_core.evaluate.closed_loop import EpisodeOutcome, is_still, run_episode
from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.controllers import ExpertController
from ea_nav_core.evaluate.experiments_closed_loop import (
    embodiment_experiment,
    navigation_experiment,
    route_match,
)
from ea_nav_core.evaluate.navigation import select_worlds
from ea_nav_core.evaluate.offline import build_test_set
from ea_nav_core.evaluate.parallel import (
    EpisodeJob,
    PolicySpec,
    WorkerPool,
    plan_job,
    run_episode_job,
)
from ea_nav_core.evaluate.run import run_evaluation
from ea_nav_core.model.checkpoint import read_metadata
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


class _StandStill:
    """Commands no motion for ``still`` ticks, then drives straight at 0.2 m/s."""

    def __init__(self, still: int):
        self.still, self.ticks = still, 0

    def reset(self):
        self.ticks = 0

    def act(self, obs):
        self.ticks += 1
        return (0.0, 0.0) if self.ticks <= self.still else (0.2, 0.0)


@pytest.mark.parametrize('still', [20, 5])
def test_a_timeout_that_stands_still_counts_as_stalled(still):
    profile = body_sizes('turtlebot4')['Body']
    world = make_world('gap', 2)
    out = run_episode(world, profile, _StandStill(still), 'still', 'Body', max_steps=20)
    assert out.timeout and out.steps == 20
    assert out.still_ticks == still  # the goal stays far: every zero command counts
    assert out.stalled == (still >= 10)
    assert out.as_row()['still_ticks'] == still
    assert not is_still(0.0, 0.0, (0.5, 0.0))  # at the goal, standing still is right
    assert not is_still(0.0, 0.3, (3.0, 0.0))  # turning in place is not standing still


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
        workers=1,
        progress=False,
    )
    assert cfg.robot == ['turtlebot4', 'go2'] and cfg.test_labels == 'exact'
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
    for text in (
        'Ours (w/ corr)',
        'Ours (stop-turn only)',
        'Ours (w/o corr)',
        'embodiment token',
        'expert',
        'reactive',
        '## `turtlebot4`',
        '## `go2`',
        "the correction head's own effect",
        'w/o goal capture',
        "goal capture's own effect",
        'Wilson 95 %',
        '[0.0, 79.3]',  # 0 of 1 episode: the Wilson interval, not a bare 0 %
        'Stop-turn ticks',
        '## Why the timeouts',
        '| Method | Body | World | n | Timeouts | standing |',
    ):
        assert text in table4, text
    table2 = (out / 'table2_perception.md').read_text()
    for size in ('| S |', '| S+ |', '| M |', '| M+ |', '| L |'):
        assert size in table2
    assert "simulator's exact geometry" in table2
    table5 = (out / 'table5_embodiment.md').read_text()
    assert 'Route match' in table5 and 'Privileged expert' in table5
    assert '| In view at start |' in table5  # evaluate.route_view's split
    summary = json.loads((out / 'summary.json').read_text())
    nav = summary['navigation']['results']
    assert set(nav) == {'turtlebot4', 'go2'}
    assert set(nav['go2']['hard']) == {
        'ours_corr',
        'ours_stoponly',
        'ours_nocorr',
        'ours_nocapture',
        'ours_noguard',
        'ours_verified',
        'ours_scan',
        'ours_scan_goal',
        'ours_scan_stoponly',
        'ours_scan_nocorr',
        'ours_scan_rescan',
        'ours_scan_rescan_any',
        'ours_notoken',
        'expert',
        'reactive',
    }
    cell = nav['turtlebot4']['easy']['expert']
    assert cell['n'] == 1 and 0.0 <= cell['SR'] <= 1.0 and len(cell['SR_ci']) == 2
    assert cell['success'] + cell['collided'] + cell['timeout'] == 1
    assert nav['turtlebot4']['hard']['ours_stoponly']['corrections'] == 0
    assert 'ours_corr-ours_stoponly' in summary['navigation']['effects']['go2']
    assert 'ours_corr-ours_noguard' in summary['navigation']['effects']['go2']
    emb = summary['embodiment']
    assert set(emb['overall']) == {'ours_scan', 'ours_corr', 'expert'}  # the default rows
    assert len(emb['cells']) == 3 * 2 * 3 * 3  # methods x robots x kinds x sizes
    # tau: the checkpoints' calibrated value ('ours' holds 0.3), else 0.5
    assert summary['correction_threshold'] == 0.3
    assert summary['correction_threshold_no_token'] == 0.5
    assert 'tau = 0.3' in (out / 'table3_correction.md').read_text()
    with open(out / 'table5_embodiment_episodes.csv') as f:
        rows = list(csv.DictReader(f))
    assert len(rows) == 54 and {'expected_route', 'route_match', 'robot', 'size'} <= set(rows[0])
    for row in rows:  # a match needs a success
        assert row['route_match'] == 'False' or row['success'] == 'True'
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
    # simulated episodes carry their boxes: 'auto' labels from the exact geometry
    meta = json.loads(read_metadata(calibrated)['correction_threshold_data'])
    assert meta['labels'] == 'exact'
    depth = calibrate_checkpoint(
        checkpoints['noaug'],
        [str(out / '_heldout')],
        tmp_path / 'calibrated_depth.safetensors',
        frame_stride=10,
        risk_threshold=5.0,
        labels='depth',
    )
    assert [r['CSR'] for r in depth.rows] != [r['CSR'] for r in sweep.rows]
    with pytest.raises(ValueError, match='labels'):
        calibrate_checkpoint(
            checkpoints['noaug'], [str(out / '_heldout')], calibrated, labels='boxes'
        )
    policy = Policy.load(calibrated)
    assert policy.correction_threshold == sweep.tau
    before = Policy.load(checkpoints['noaug']).model.state_dict()
    after = policy.model.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before)
    scores = closed_loop_scores(policy.model, (0.5,), kinds=('easy',), episodes=1)
    assert set(scores) == {0.5} and scores[0.5]['easy']['SR'] in (0.0, 1.0)
    assert scores[0.5]['mean_SR'] == scores[0.5]['easy']['SR']


def test_parallel_workers_give_the_serial_results():
    """Two short episodes of the shipped policy, one that corrects and one that stop-turns:
    two worker processes give exactly what one in-process run gives."""
    from ea_nav_core.checkpoints import default_checkpoint_path

    ckpt = str(default_checkpoint_path())
    specs = {
        'ours_corr': PolicySpec(ckpt, 0.3, True),
        'ours_stoponly': PolicySpec(ckpt, 0.3, True, 'stop_only'),
    }
    jobs = [
        EpisodeJob('ours_corr', 'hard', 510_002, 'go2', '', 0.0, 64, 80),
        EpisodeJob('ours_stoponly', 'indoor', 520_000, 'go2', '', 0.0, 64, 80),
    ]
    with WorkerPool(specs, workers=1, progress=False) as pool:
        serial = pool.map(run_episode_job, jobs)
    with WorkerPool(specs, workers=2, progress=False) as pool:
        parallel = pool.map(run_episode_job, jobs, desc='test')
    assert [o.method for o in parallel] == ['ours_corr', 'ours_stoponly']
    for a, b in zip(serial, parallel, strict=True):
        assert a.as_row() == b.as_row()
        assert np.array_equal(a.trajectory, b.trajectory)
        assert len(a.risky_xy) == len(b.risky_xy)
        assert all(np.array_equal(x, y) for x, y in zip(a.risky_xy, b.risky_xy, strict=True))
    assert serial[0].corrections > 0  # the correction path ran
    assert serial[1].stops > 0 and serial[1].corrections == 0  # stop_only never corrects
    assert serial[1].body == 'go2'


def _outcome(success=False, collided=False, route='narrow', seed=1):
    return EpisodeOutcome(
        method='m',
        world_kind='gap',
        world_seed=seed,
        body='b',
        success=success,
        collided=collided,
        timeout=not (success or collided),
        steps=10,
        path_length_m=1.0,
        straight_m=1.0,
        shortest_m=1.0,
        route=route,
        trajectory=np.zeros((2, 2)),
    )


def test_route_match_counts_only_episodes_that_reach_the_goal_by_the_route():
    assert route_match(_outcome(success=True), 'narrow')
    assert not route_match(_outcome(success=True, route='detour'), 'narrow')
    assert not route_match(_outcome(collided=True), 'narrow')  # collided in the right region
    assert not route_match(_outcome(), 'narrow')  # stuck / timed out in the right region
    assert not route_match(_outcome(success=True, route=None), None)


class _CannedPool:
    """A WorkerPool stand-in: every world has a path by 'narrow' for every size; every episode
    visits 'narrow' and collides except on seed 600_000's Body, which succeeds."""

    workers = 1

    def map(self, fn, jobs, desc=None):
        if fn is plan_job:
            return [{s: ('narrow', 3.0) for s in job.sizes} for job in jobs]
        out = []
        for job in jobs:
            ok = job.seed == 600_000 and job.size == 'Body'
            o = _outcome(success=ok, collided=not ok, seed=job.seed)
            if self.stall_size is not None and job.size == self.stall_size:
                o = dataclasses.replace(o, collided=False, timeout=True, still_ticks=o.steps)
            out.append(dataclasses.replace(o, method=job.method, body=job.body_name))
        return out

    def __init__(self, stall_size=None):
        self.stall_size = stall_size  # episodes of this size time out standing still


def test_embodiment_experiment_counts_no_route_match_for_collided_episodes(tmp_path):
    cfg = EvalConfig(out=str(tmp_path), embodiment_episodes=2, embodiment_robots=['turtlebot4'])
    md, res = embodiment_experiment(cfg, _CannedPool(), ['ours_corr'], set(), lambda _: None)
    gap_body = res['cells']['ours_corr/turtlebot4/gap/Body']
    assert gap_body['n'] == 2 and gap_body['route_match_k'] == 1 and gap_body['collided'] == 1
    assert res['cells']['ours_corr/turtlebot4/gap/Body+']['route_match'] == 0.0
    # one match in 2 worlds x 3 kinds x 3 sizes; every other episode collided by the route
    assert res['overall']['ours_corr']['route_match'] == pytest.approx(1 / 18)
    assert res['overall']['ours_corr']['CR'] == pytest.approx(17 / 18)
    assert 'not met' in md.read_text() and '**Goal check** (Ours (w/ corr))' in md.read_text()
    # with the look-around evaluated, the goal is checked on it: what the node runs
    md, _ = embodiment_experiment(
        cfg, _CannedPool(), ['ours_scan', 'ours_corr'], set(), lambda _: None
    )
    assert "**Goal check** (Ours (w/ corr, look around first: the node's default))" in (
        md.read_text()
    )


def test_table4_on_some_world_kinds_runs_the_full_tables_worlds_of_those_kinds(tmp_path):
    cfg = EvalConfig(
        out=str(tmp_path), episodes=2, robot=['go2'], nav_kinds=['indoor'], world_seed0=500_000
    )
    methods = ['ours_scan', 'ours_scan_nocorr']
    md, res = navigation_experiment(cfg, _CannedPool(), methods, set(), lambda _: None)
    # indoor is the third kind of the full table: its seeds start 2 x 10000 after world_seed0
    assert res['worlds'] == {
        'go2/indoor': res['worlds']['go2/indoor'] | {'seed0': 520_000, 'seeds': [520_000, 520_001]}
    }
    assert set(res['results']['go2']) == {'indoor'}
    assert set(res['effects']['go2']['ours_scan-ours_scan_nocorr']) == {'indoor', 'all'}
    text = md.read_text()
    assert 'indoor SR' in text and 'hard SR' not in text
    assert 'correction + stop turn together, as the node runs' in text
    assert 'Delta SR (pp), paired 95 %' in text and 'SR verdict (paired)' in text
    with pytest.raises(ValueError, match='nav_kinds'):
        EvalConfig(nav_kinds=['lava'])
    with pytest.raises(ValueError, match='nav_kinds'):
        EvalConfig(nav_kinds=[])


def test_table5_counts_the_timeouts_that_stood_still(tmp_path):
    cfg = EvalConfig(out=str(tmp_path), embodiment_episodes=2, embodiment_robots=['turtlebot4'])
    md, res = embodiment_experiment(
        cfg, _CannedPool(stall_size='Body++'), ['ours_corr'], set(), lambda _: None
    )
    assert res['cells']['ours_corr/turtlebot4/gap/Body++']['stalled'] == 2
    assert res['cells']['ours_corr/turtlebot4/gap/Body+']['stalled'] == 0  # collided
    overall = res['overall']['ours_corr']
    assert overall['timeouts'] == overall['stalled_timeouts'] == 6  # 2 worlds x 3 kinds
    assert '| 6 of 6 |' in md.read_text()


def test_select_worlds_skips_training_seeds_and_reports_it():
    class Pool(_CannedPool):
        def map(self, fn, jobs, desc=None):
            return [{s: None if job.seed == 3 else ('a', 1.0) for s in job.sizes} for job in jobs]

    worlds, counts = select_worlds(Pool(), 'easy', 'go2', 3, 1, exclude={2})
    assert [s for s, _ in worlds] == [1, 4, 5]
    assert counts == {'skipped_training': 1, 'skipped_no_path': 1}


def test_exact_test_labels_are_the_simulator_geometry(tmp_path):
    from ea_nav_core.data.exact_labels import exact_frame_labels
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.data.sim_dataset import load_sim_episodes
    from ea_nav_core.model import EANavConfig
    from ea_nav_core.sim.catalogue import square_sizes
    from ea_nav_core.sim.episodes import generate_episodes

    generate_episodes(
        tmp_path, 1, kinds=('hard',), categories=('turtlebot4',), seed=9001, progress=False
    )
    records, _ = load_sim_episodes([tmp_path])
    timing = model_timing(EANavConfig.preset('tiny'), 0.1)
    sizes = dict(list(square_sizes().items())[:2])
    test = build_test_set(records, timing, sizes, 20, 0, labels='exact')
    assert len(test) > 0
    i, t = test.frame[0]
    ref = exact_frame_labels(
        records[i],
        int(t),
        timing,
        [0, int(i), int(t), 0],
        4,
        embodiment=sizes[test.size[0]].embodiment,
    )
    assert np.allclose(test.dist[0], ref.original.distances)
    assert np.array_equal(test.feasible[0], ref.original.feasible)
    # the shared-encoder prediction (what ea-nav eval uses) equals the per-sample one
    from ea_nav_core.evaluate.offline import predict_test_set, predict_test_set_shared
    from ea_nav_core.model import EANav

    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('tiny'))
    d_ref, p_ref = predict_test_set(model, records, timing, test, batch_size=8)
    d_new, p_new = predict_test_set_shared(model, records, timing, test, batch_size=8)
    assert np.allclose(d_ref, d_new, atol=1e-5) and np.allclose(p_ref, p_new, atol=1e-5)
    no_boxes = [dataclasses.replace(records[0], obstacles=None)]
    with pytest.raises(ValueError, match='obstacles'):
        build_test_set(no_boxes, timing, sizes, 20, 0, labels='exact')


def test_eval_config_lists_and_checks():
    assert EvalConfig(robot='go2').robot == ['go2']
    assert EvalConfig().episodes == 40 and EvalConfig().workers == 2
    with pytest.raises(ValueError, match='nav_methods'):
        EvalConfig(nav_methods=['ours_magic'])
    with pytest.raises(ValueError, match='robot'):
        EvalConfig(robot=['walle'])
    with pytest.raises(ValueError, match='test_labels'):
        EvalConfig(test_labels='lidar')
    with pytest.raises(ValueError, match='scan_accept_score'):
        EvalConfig(scan_accept_score=float('nan'))
    args = build_parser().parse_args(
        ['eval', '--robot', 'go2', '--workers', '3', '--test-labels', 'depth', '--no-progress']
    )
    assert (args.robot, args.workers, args.test_labels, args.progress) == (
        ['go2'],
        3,
        'depth',
        False,
    )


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


def test_train_data_without_episodes_is_named(tmp_path):
    from ea_nav_core.evaluate.run import training_world_seeds

    (tmp_path / 'dagger_8').mkdir()
    (tmp_path / 'dagger_8' / 'model.safetensors').write_bytes(b'')
    with pytest.raises(ValueError, match=r'train_data: .*dagger_8 holds no episode_\*\.npz'):
        training_world_seeds([str(tmp_path / 'dagger_8')])
    with pytest.raises(ValueError, match='does not exist'):
        training_world_seeds([str(tmp_path / 'nope')])
    from ea_nav_core.atomic_files import write_npz_atomic

    write_npz_atomic(tmp_path / 'episode_00000.npz', {'world_seed': np.int64(42)})
    assert training_world_seeds([str(tmp_path)]) == {42}


def test_guard_margin_reaches_every_learned_method_and_the_guard():
    from ea_nav_core.embodiment import ROBOT_PROFILES
    from ea_nav_core.evaluate.controllers import simulated_depth_guard
    from ea_nav_core.evaluate.run import _specs
    from ea_nav_core.safety import DEFAULT_GUARD_MARGIN_M

    with pytest.raises(ValueError, match='guard_margin'):
        EvalConfig(guard_margin=-0.01)
    default = _specs(EvalConfig(experiments=['navigation']), 'm.safetensors', 0.7, 0.5)
    assert {s.guard_margin_m for s in default.values()} == {None}
    narrow = _specs(
        EvalConfig(experiments=['navigation'], guard_margin=0.03), 'm.safetensors', 0.7, 0.5
    )
    assert set(narrow) == set(default)
    assert {s.guard_margin_m for s in narrow.values()} == {0.03}
    profile = ROBOT_PROFILES['turtlebot4']
    assert simulated_depth_guard(profile, 64).config.margin_m == DEFAULT_GUARD_MARGIN_M
    assert simulated_depth_guard(profile, 64, 0.03).config.margin_m == pytest.approx(0.03)
    args = build_parser().parse_args(['eval', '--guard-margin', '0.03'])
    assert args.guard_margin == pytest.approx(0.03)


def test_speed_lookahead_reaches_every_learned_method_and_its_controller():
    from ea_nav_core.embodiment import ROBOT_PROFILES
    from ea_nav_core.evaluate import parallel
    from ea_nav_core.evaluate.run import _specs

    with pytest.raises(ValueError, match='speed_lookahead_steps'):
        EvalConfig(speed_lookahead_steps=-1)
    default = _specs(EvalConfig(experiments=['navigation']), 'm.safetensors', 0.7, 0.5)
    assert {s.speed_lookahead_steps for s in default.values()} == {0}
    ahead = _specs(
        EvalConfig(experiments=['navigation'], speed_lookahead_steps=2), 'm.safetensors', 0.7, 0.5
    )
    assert set(ahead) == set(default)
    assert {s.speed_lookahead_steps for s in ahead.values()} == {2}
    parallel._STATE['specs'] = {'ours_scan': ahead['ours_scan']}
    parallel._STATE['policies'] = {('m.safetensors', 0.7): object()}
    try:
        ctrl = parallel.make_controller('ours_scan', ROBOT_PROFILES['go2'], None, 64)
    finally:
        parallel._STATE.update(specs={}, policies={})
    assert ctrl.settings.speed_lookahead_steps == 2
    args = build_parser().parse_args(['eval', '--speed-lookahead-steps', '1'])
    assert args.speed_lookahead_steps == 1


def test_a_robots_table5_worlds_do_not_depend_on_the_other_robots_of_the_run(tmp_path):
    """The Go2 evaluated alone gets the Go2's worlds of the default two-robot run (its place
    in ``embodiment_robots`` used to pick the seeds, so alone it got the TurtleBot 4's)."""
    from ea_nav_core.evaluate.experiments_closed_loop import (
        EMBODIMENT_ROBOT_SLOTS,
        _embodiment_jobs,
        embodiment_robot_slot,
    )

    def worlds(robots):
        cfg = EvalConfig(
            out=str(tmp_path), embodiment_robots=robots, embodiment_episodes=1, progress=False
        )
        with WorkerPool({}, workers=1, progress=False) as pool:
            _, _, _, info = _embodiment_jobs(cfg, pool, [], set())
        return info

    both, alone = worlds(['turtlebot4', 'go2']), worlds(['go2'])
    assert set(alone) == {'go2/gap', 'go2/overhang', 'go2/curb'}
    for cell, facts in alone.items():
        assert facts['seed0'] == both[cell]['seed0']
        assert facts['seeds'] == both[cell]['seeds']
    assert both['go2/gap']['seed0'] - both['turtlebot4/gap']['seed0'] == 30_000
    assert [embodiment_robot_slot(r) for r in EMBODIMENT_ROBOT_SLOTS] == [0, 1, 2]
    with pytest.raises(KeyError, match='spot'):
        embodiment_robot_slot('spot')


def test_scan_goal_margin_sets_the_goal_scan_alone(tmp_path):
    from ea_nav_core.evaluate.run import _specs
    from ea_nav_core.heading_scan import TRIED_SCAN_GOAL_MARGIN

    default = _specs(EvalConfig(out=str(tmp_path)), 'm.safetensors', 0.7, 0.7)
    assert default['ours_scan_goal'].scan_goal_margin == TRIED_SCAN_GOAL_MARGIN
    small = _specs(EvalConfig(out=str(tmp_path), scan_goal_margin=0.05), 'm.safetensors', 0.7, 0.7)
    assert small['ours_scan_goal'].scan_goal_margin == 0.05
    assert small['ours_scan'].scan_goal_margin == 0.0  # the node's scan keeps no margin
    with pytest.raises(ValueError, match='scan_goal_margin'):
        EvalConfig(out=str(tmp_path), scan_goal_margin=-0.1)
