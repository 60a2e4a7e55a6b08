"""``ea-nav eval``: the five experiments, one command, Markdown + PNG under ``cfg.out``."""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np
import torch

from ea_nav_core.evaluate.config import EvalConfig
from ea_nav_core.evaluate.report import write_markdown

__all__ = ['run_evaluation', 'held_out_records', 'training_world_seeds']

ROBOT_CATEGORIES = ('turtlebot3_burger', 'turtlebot4', 'go2')


def _log(msg: str) -> None:
    print(f'[ea-nav eval] {msg}', flush=True)


def training_world_seeds(dirs: list[str]) -> set[int]:
    """World seeds of every episode in the training directories (read from the files)."""
    seeds: set[int] = set()
    for d in dirs:
        for path in sorted(Path(d).glob('episode_*.npz')):
            with np.load(path, allow_pickle=False) as f:
                seeds.add(int(f['world_seed']))
    return seeds


def held_out_records(cfg: EvalConfig, exclude: set[int]):
    """Held-out test episodes (generated on first use) as records, minus training worlds."""
    from ea_nav_core.sim.episodes import generate_episodes
    from ea_nav_core.train.sim_dataset import load_sim_episodes

    folder = Path(cfg.test_data) if cfg.test_data else Path(cfg.out) / '_heldout'
    if not cfg.test_data:
        generate_episodes(
            folder,
            cfg.test_episodes,
            kinds=('easy', 'hard', 'indoor'),
            categories=ROBOT_CATEGORIES,
            seed=cfg.test_seed,
            image_size=cfg.image_size,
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
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import CORRECTION_THRESHOLD_KEY, DEFAULT_CORRECTION_THRESHOLD

    if cfg.correction_threshold is not None:
        return float(cfg.correction_threshold)
    value = read_metadata(path).get(CORRECTION_THRESHOLD_KEY) if path else None
    return DEFAULT_CORRECTION_THRESHOLD if value is None else float(value)


def _policy(model, tau: float):
    from ea_nav_core.policy import Policy

    return Policy(model, correction_threshold=tau)


def run_evaluation(cfg: EvalConfig) -> list[Path]:
    from ea_nav_core.checkpoints import default_checkpoint_path
    from ea_nav_core.train.loop import model_timing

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
    no_aug = _load(cfg.no_aug_checkpoint)
    no_token = _load(cfg.no_token_checkpoint)
    written: list[Path] = []
    facts: dict = {
        'checkpoint': cfg.checkpoint or str(default_checkpoint_path()),
        'training_world_seeds_excluded': len(exclude),
        'correction_threshold': tau_ours,
        'correction_threshold_no_token': tau_no_token,
    }
    timing = model_timing(ours.cfg, 0.1)
    exps = set(cfg.experiments)
    records = None
    if exps & {'perception', 'correction', 'pretrain'}:
        records, counts = held_out_records(cfg, exclude)
        facts['held_out'] = counts
    if exps & {'perception', 'correction'}:
        from ea_nav_core.evaluate.experiments_offline import correction_table, perception_table
        from ea_nav_core.evaluate.offline import build_test_set, predict_test_set
        from ea_nav_core.sim.catalogue import square_sizes

        t0 = time.perf_counter()
        test = build_test_set(
            records, timing, square_sizes(cfg.size_base), cfg.test_frame_stride, cfg.seed
        )
        n_frames = len({tuple(f) for f in test.frame.tolist()})
        _log(
            f'test set: {len(test)} samples from {n_frames} frames '
            f'({time.perf_counter() - t0:.0f} s)'
        )
        pred, p_corr = predict_test_set(ours, records, timing, test)
        pred_no = predict_test_set(no_aug, records, timing, test)[0] if no_aug else None
        if 'perception' in exps:
            md, res = perception_table(
                cfg, test, pred, pred_no, n_frames, len(records), ours.cfg.max_distance_m
            )
            written.append(md)
            facts['perception'] = res['aug']
            facts['perception_noaug'] = res['noaug']
        if 'correction' in exps:
            md, res = correction_table(cfg, test, p_corr)
            written.append(md)
            facts['correction'] = {
                k: {'ours': v['ours'], 'random': v['random'], 'n': v['n']} for k, v in res.items()
            }
    policies = {
        'ours_corr': (_policy(ours, tau_ours), True),
        'ours_nocorr': (_policy(ours, tau_ours), False),
    }
    if no_token is not None:
        policies['ours_notoken'] = (_policy(no_token, tau_no_token), True)
    if 'navigation' in exps:
        from ea_nav_core.evaluate.experiments_closed_loop import navigation_experiment

        md, res = navigation_experiment(cfg, policies, exclude, _log)
        written.append(md)
        facts['navigation'] = res
    if 'embodiment' in exps:
        from ea_nav_core.evaluate.experiments_closed_loop import embodiment_experiment

        md, res = embodiment_experiment(cfg, policies, exclude, _log)
        written.append(md)
        facts['embodiment'] = {
            '/'.join(k): {
                kk: vv for kk, vv in v.items() if kk in ('SR', 'CR', 'SPL', 'route_match')
            }
            for k, v in res.items()
        }
    if 'pretrain' in exps and cfg.pretrain_runs:
        written.append(_pretrain(cfg, records, timing, exclude, facts))
    facts['wall_s'] = time.perf_counter() - t_start
    # experiments may run as separate invocations into one folder: merge, do not overwrite
    summary_path = out / 'summary.json'
    merged = json.loads(summary_path.read_text()) if summary_path.exists() else {}
    walls = merged.get('wall_s_by_run', {})
    walls[','.join(cfg.experiments)] = facts.pop('wall_s')
    merged.update(facts)
    merged['wall_s_by_run'] = walls
    summary_path.write_text(json.dumps(merged, indent=2, default=_jsonable) + '\n')
    tables = sorted(p.name for p in out.glob('*.md') if p.name != 'README.md')
    readme = write_markdown(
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
    written.append(readme)
    return written


def _jsonable(x):
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    return str(x)


def _pretrain(cfg: EvalConfig, records, timing, exclude, facts) -> Path:
    """Held-out BC loss and closed-loop SR (no correction) of the stage-1 checkpoints."""
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.evaluate.experiments_closed_loop import pretrain_experiment
    from ea_nav_core.evaluate.navigation import episode_worlds, nav_summary, run_methods
    from ea_nav_core.policy import DEFAULT_CORRECTION_THRESHOLD
    from ea_nav_core.train.training_set import TrainingSet

    val_loss, sr = {}, {}
    data = TrainingSet(records, timing, hindsight_prob=0.0)
    profile = robot_profile(cfg.robot)
    for run in cfg.pretrain_runs:
        model = _load(str(Path(run) / 'model.safetensors'))
        model.eval()
        losses = []
        with torch.inference_mode():
            for step in range(8):
                batch = data.batch(step, 64, cfg.seed + 17)
                losses.append(float(model(batch, stage='pretrain')[0]))
        val_loss[run] = float(np.mean(losses))
        sr[run] = {}
        for k_i, kind in enumerate(('easy', 'hard')):
            worlds = episode_worlds(
                kind,
                profile,
                cfg.ablation_episodes,
                cfg.world_seed0 + 200_000 + 10_000 * k_i,
                exclude,
            )
            outs = run_methods(
                ['stage1'],
                kind,
                profile,
                cfg.robot,
                worlds,
                {'stage1': (_policy(model, DEFAULT_CORRECTION_THRESHOLD), False)},
                cfg.image_size,
                _log,
                cfg.max_steps,
            )
            sr[run][kind] = nav_summary(outs)
    facts['pretrain'] = {'val_loss': val_loss, 'sr': sr}
    return pretrain_experiment(cfg, cfg.pretrain_runs, val_loss, sr)
