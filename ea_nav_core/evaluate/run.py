"""``ea-nav eval``: the five experiments, one command, Markdown + PNG under ``cfg.out``.

Offline experiments (Tables 2-3) run in this process with ``cfg.threads`` torch threads; the
closed-loop ones (Table 4, Table 5 / Fig. 8, the SR of Fig. 7(b)) in ``cfg.workers`` worker
processes (``parallel.WorkerPool``), with results identical to a serial run.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from ea_nav_core.data.sim_dataset import EPISODE_GLOB
from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.report import write_markdown

__all__ = ['run_evaluation', 'held_out_records', 'training_world_seeds']

ROBOT_CATEGORIES = ('turtlebot3_burger', 'turtlebot4', 'go2')


def _log(msg: str) -> None:
    print(f'[ea-nav eval] {msg}', flush=True)


def training_world_seeds(dirs: list[str]) -> set[int]:
    """World seeds of every episode in the training directories (read from the files).

    A directory with no ``episode_*.npz`` is an error, not an empty set: a wrong path (a
    training output folder instead of its ``data/<round>`` episodes) would otherwise exclude
    nothing without a word."""
    seeds: set[int] = set()
    for d in dirs:
        paths = sorted(Path(d).glob(EPISODE_GLOB))
        if not paths:
            what = 'does not exist' if not Path(d).exists() else f'holds no {EPISODE_GLOB} files'
            raise ValueError(
                f'train_data: {d} {what}; pass the episode folders the model was trained on '
                '(an ea-nav rebuild keeps them under OUT/data/, e.g. OUT/data/expert)'
            )
        for path in paths:
            with np.load(path, allow_pickle=False) as f:
                seeds.add(int(f['world_seed']))
    return seeds


def held_out_records(cfg: EvalConfig, exclude: set[int]):
    """Held-out test episodes (generated on first use) as records, minus training worlds."""
    from ea_nav_core.data.sim_dataset import load_sim_episodes
    from ea_nav_core.sim.episodes import generate_episodes

    folder = Path(cfg.test_data) if cfg.test_data else Path(cfg.out) / '_heldout'
    if not cfg.test_data:
        generate_episodes(
            folder,
            cfg.test_episodes,
            kinds=('easy', 'hard', 'indoor'),
            categories=ROBOT_CATEGORIES,
            seed=cfg.test_seed,
            image_size=cfg.image_size,
            workers=cfg.workers,
            progress=False,
        )
    records, counts = load_sim_episodes([folder])
    kept = [r for r in records if r.world_seed not in exclude]
    return kept, {**counts, 'overlap_with_training': len(records) - len(kept)}


def _load(path: str):
    from ea_nav_core.model.checkpoint import load_checkpoint

    return load_checkpoint(path) if path else None


def _tau(cfg: EvalConfig, path: str) -> float:
    """tau for a checkpoint: the flag, else its calibrated metadata, else the default."""
    from ea_nav_core.policy import resolve_correction_threshold

    return resolve_correction_threshold(path or None, cfg.correction_threshold)


def _specs(cfg: EvalConfig, ours_path: str, tau_ours: float, tau_no_token: float) -> dict:
    """The learned methods of the closed loop as ``parallel.PolicySpec`` (by method key)."""
    from ea_nav_core.control import TRIED_CORRECTION_MIN_CLEARANCE_M, TRIED_RISK_SPEED_FLOOR
    from ea_nav_core.evaluate.parallel import PolicySpec
    from ea_nav_core.heading_scan import TRIED_SCAN_GOAL_MARGIN
    from ea_nav_core.policy import DEFAULT_CORRECTION_THRESHOLD

    # what the node runs: the correction, the look-around before each goal
    scan = PolicySpec(
        ours_path, tau_ours, True, 'full', start_scan=True, scan_accept_score=cfg.scan_accept_score
    )
    specs = {
        'ours_corr': PolicySpec(ours_path, tau_ours, True, 'full'),
        'ours_stoponly': PolicySpec(ours_path, tau_ours, True, 'stop_only'),
        'ours_nocorr': PolicySpec(ours_path, tau_ours, False, 'full'),
        'ours_nocapture': PolicySpec(ours_path, tau_ours, True, 'full', goal_capture_radius_m=0.0),
        'ours_verified': PolicySpec(
            ours_path,
            tau_ours,
            True,
            'full',
            correction_min_clearance_m=TRIED_CORRECTION_MIN_CLEARANCE_M,
            risk_speed_floor=TRIED_RISK_SPEED_FLOOR,
        ),
        'ours_noguard': PolicySpec(ours_path, tau_ours, True, 'full', depth_guard=False),
        'ours_scan': scan,
        'ours_scan_stoponly': dataclasses.replace(scan, correction_mode='stop_only'),
        'ours_scan_nocorr': dataclasses.replace(scan, use_correction=False),
        'ours_scan_rescan': dataclasses.replace(scan, stall_rescan=True),
        'ours_scan_rescan_any': dataclasses.replace(scan, stall_rescan=True, stall_avoid_deg=0.0),
        'ours_scan_goal': dataclasses.replace(
            scan,
            scan_goal_margin=TRIED_SCAN_GOAL_MARGIN
            if cfg.scan_goal_margin is None
            else cfg.scan_goal_margin,
        ),
    }
    if cfg.no_token_checkpoint:
        specs['ours_notoken'] = PolicySpec(cfg.no_token_checkpoint, tau_no_token, True, 'full')
    if 'pretrain' in cfg.experiments:
        for i, run in enumerate(cfg.pretrain_runs):
            path = str(Path(run) / 'model.safetensors')
            specs[f'stage1_{i}'] = PolicySpec(path, DEFAULT_CORRECTION_THRESHOLD, False, 'full')
    if cfg.guard_margin is not None:
        specs = {
            k: dataclasses.replace(s, guard_margin_m=cfg.guard_margin) for k, s in specs.items()
        }
    if cfg.speed_lookahead_steps is not None:
        specs = {
            k: dataclasses.replace(s, speed_lookahead_steps=cfg.speed_lookahead_steps)
            for k, s in specs.items()
        }
    return specs


def _methods(wanted: list[str], specs: dict, what: str) -> list[str]:
    out = [m for m in wanted if m in specs or m in ('expert', 'reactive')]
    missing = [m for m in wanted if m not in out]
    if missing:
        _log(f'{what}: {missing} left out (no checkpoint given: --no-token-checkpoint)')
    return out


def run_evaluation(cfg: EvalConfig) -> list[Path]:
    from ea_nav_core.checkpoints import default_checkpoint_path
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.sim.simulator import CONTROL_DT_S

    torch.set_num_threads(cfg.threads)
    out = Path(cfg.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    exclude = training_world_seeds(cfg.train_data)
    ours_path = cfg.checkpoint or str(default_checkpoint_path())
    ours = _load(ours_path)
    tau_ours = _tau(cfg, ours_path)
    tau_no_token = _tau(cfg, cfg.no_token_checkpoint)
    cfg = dataclasses.replace(cfg, correction_threshold=tau_ours)  # Table 3 uses ours
    written: list[Path] = []
    facts: dict = {
        'checkpoint': ours_path,
        'training_world_seeds_excluded': len(exclude),
        'correction_threshold': tau_ours,
        'correction_threshold_no_token': tau_no_token,
        'test_labels': cfg.test_labels,
        'workers': cfg.workers,
        'scan_accept_score': cfg.scan_accept_score,
        'guard_margin_m': cfg.guard_margin,
        'speed_lookahead_steps': cfg.speed_lookahead_steps,
        'scan_goal_margin': cfg.scan_goal_margin,
    }
    timing = model_timing(ours.cfg, CONTROL_DT_S)
    exps = set(cfg.experiments)
    records = None
    if exps & {'perception', 'correction'} or ('pretrain' in exps and cfg.pretrain_runs):
        records, counts = held_out_records(cfg, exclude)
        facts['held_out'] = counts
    if exps & {'perception', 'correction'}:
        written += _offline_experiments(cfg, exps, ours, records, timing, facts)
    specs = _specs(cfg, ours_path, tau_ours, tau_no_token)
    written += _closed_loop_experiments(cfg, exps, specs, records, timing, exclude, facts)
    facts['wall_s'] = time.perf_counter() - t_start
    walls = _merge_summary(out / 'summary.json', cfg, facts)
    written.append(_write_readme(out, walls))
    return written


def table2_test_set(cfg: EvalConfig, records, timing):
    """Tables 2-3's labelled samples of the held-out ``records``: every size of
    ``cfg.size_base``, every ``cfg.test_frame_stride``-th frame, ``cfg.test_labels`` labels."""
    from ea_nav_core.evaluate.offline import build_test_set
    from ea_nav_core.sim.catalogue import square_sizes

    return build_test_set(
        records,
        timing,
        square_sizes(cfg.size_base),
        cfg.test_frame_stride,
        cfg.seed,
        labels=cfg.test_labels,
        progress=cfg.progress,
    )


def _offline_experiments(cfg: EvalConfig, exps: set, ours, records, timing, facts) -> list[Path]:
    """Tables 2 and 3 on the held-out test set, in this process; their numbers go to ``facts``."""
    from ea_nav_core.evaluate.experiments_offline import correction_table, perception_table
    from ea_nav_core.evaluate.offline import predict_test_set_shared as predict_test_set

    written: list[Path] = []
    t0 = time.perf_counter()
    test = table2_test_set(cfg, records, timing)
    n_frames = len({tuple(f) for f in test.frame.tolist()})
    _log(
        f'test set ({cfg.test_labels} labels): {len(test)} samples from {n_frames} frames '
        f'({time.perf_counter() - t0:.0f} s)'
    )
    no_aug = _load(cfg.no_aug_checkpoint)
    pred, p_corr = predict_test_set(ours, records, timing, test)
    pred_no = predict_test_set(no_aug, records, timing, test)[0] if no_aug else None
    if 'perception' in exps:
        md, res = perception_table(
            cfg,
            test,
            pred,
            pred_no,
            n_frames,
            len(records),
            ours.cfg.max_distance_m,
            labels=cfg.test_labels,
        )
        written.append(md)
        facts['perception'] = res['aug']
        facts['perception_noaug'] = res['noaug']
    if 'correction' in exps:
        md, res = correction_table(cfg, test, p_corr, labels=cfg.test_labels)
        written.append(md)
        facts['correction'] = {
            k: {
                'ours': v['ours'],
                'random': v['random'],
                'n': v['n'],
                'any_feasible': v['any_feasible'],
            }
            for k, v in res.items()
        }
    return written


def _closed_loop_experiments(
    cfg: EvalConfig, exps: set, specs: dict, records, timing, exclude, facts
) -> list[Path]:
    """Table 4, Table 5 / Fig. 8 and Fig. 7(b) in the worker pool; numbers go to ``facts``."""
    from ea_nav_core.evaluate.parallel import WorkerPool

    written: list[Path] = []
    with WorkerPool(specs, cfg.workers, cfg.progress) as pool:
        if 'navigation' in exps:
            from ea_nav_core.evaluate.experiments_closed_loop import navigation_experiment

            t0 = time.perf_counter()
            methods = _methods(cfg.nav_methods, specs, 'navigation')
            md, res = navigation_experiment(cfg, pool, methods, exclude, _log)
            written.append(md)
            facts['navigation'] = res
            _log(f'navigation: {time.perf_counter() - t0:.0f} s')
        if 'embodiment' in exps:
            from ea_nav_core.evaluate.experiments_closed_loop import embodiment_experiment

            t0 = time.perf_counter()
            methods = _methods(cfg.embodiment_methods, specs, 'embodiment')
            md, res = embodiment_experiment(cfg, pool, methods, exclude, _log)
            written.append(md)
            facts['embodiment'] = {
                'overall': res['overall'],
                'worlds': res['worlds'],
                'cells': {
                    k: {kk: vv for kk, vv in v.items() if kk not in ('taken', 'expected')}
                    for k, v in res['cells'].items()
                },
            }
            _log(f'embodiment: {time.perf_counter() - t0:.0f} s')
        if 'pretrain' in exps and cfg.pretrain_runs:
            written.append(_pretrain(cfg, pool, records, timing, exclude, facts))
    return written


def _merge_summary(summary_path: Path, cfg: EvalConfig, facts: dict) -> dict:
    """Write ``facts`` into ``summary.json``; returns the wall time (s) of each invocation.

    Experiments may run as separate invocations into one folder: merge, do not overwrite.
    """
    merged = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    walls = merged.get('wall_s_by_run', {})
    walls[','.join(cfg.experiments)] = facts.pop('wall_s')
    merged.update(facts)
    merged['wall_s_by_run'] = walls
    summary_path.write_text(json.dumps(merged, indent=2, default=_jsonable) + '\n')
    return walls


def _write_readme(out: Path, walls: dict) -> Path:
    """``README.md``: links to every table in ``out`` and the wall times."""
    tables = sorted(p.name for p in out.glob('*.md') if p.name != 'README.md')
    return write_markdown(
        out / 'README.md',
        'ea_nav evaluation reports',
        [
            'Regenerate with the commands in `ea_nav_core/checkpoints/MODEL_CARD.md`. Files:',
            '\n'.join(f'- [{name}]({name})' for name in tables),
            'Evaluation wall time (s) per invocation: '
            + ', '.join(f'`{k}` {v:.0f}' for k, v in walls.items())
            + '.',
        ],
    )


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _pretrain(cfg: EvalConfig, pool, records, timing, exclude, facts) -> Path:
    """Held-out BC loss and closed-loop SR (no correction) of the stage-1 checkpoints."""
    from ea_nav_core.data.training_set import TrainingSet
    from ea_nav_core.evaluate.experiments_closed_loop import (
        pretrain_closed_loop,
        pretrain_experiment,
    )

    val_loss = {}
    data = TrainingSet(records, timing, hindsight_prob=0.0)
    for run in cfg.pretrain_runs:
        model = _load(str(Path(run) / 'model.safetensors'))
        model.eval()
        losses = []
        with torch.inference_mode():
            for step in range(8):
                batch = data.batch(step, 64, cfg.seed + 17)
                losses.append(float(model(batch, stage='pretrain')[0]))
        val_loss[run] = float(np.mean(losses))
    methods = {f'stage1_{i}': run for i, run in enumerate(cfg.pretrain_runs)}
    sr = pretrain_closed_loop(cfg, pool, methods, exclude, _log)
    facts['pretrain'] = {'val_loss': val_loss, 'sr': sr}
    return pretrain_experiment(cfg, cfg.pretrain_runs, val_loss, sr)
