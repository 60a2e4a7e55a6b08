"""The two-stage training loop: one explicit loop, DDP when launched by ``torchrun``.

Stage 1 (``pretrain``): behaviour cloning of the action branch only, on every embodiment
category, with or without the embodiment token. Stage 2 (``finetune``): from the stage 1
checkpoint, on robot-platform episodes, with Risk Trajectory Augmentation labels feeding
Spatial Perception and Risk-Aware Correction; the model's three losses as a weighted sum.

Outputs in ``out_dir``: ``model.safetensors`` (the deployable checkpoint, model config and
training facts in its metadata), ``state.safetensors`` (resumable: weights + optimiser state +
step), ``metrics.csv`` (see ``metrics_log``) and ``train_config.json``.
"""

from __future__ import annotations

import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch

from ea_nav_core.train.config import TrainConfig
from ea_nav_core.train.distributed import DistContext, init_distributed, shutdown_distributed
from ea_nav_core.train.metrics_log import MetricsLog
from ea_nav_core.train.optim import build_optimizer, cosine_lr, set_lr
from ea_nav_core.train.state import load_train_state, read_state_metadata, save_train_state

__all__ = ['train', 'build_model', 'load_training_set']


def build_model(cfg: TrainConfig):
    """The model of ``cfg.preset`` (or the one stored in ``cfg.init_from``) and its config."""
    from ea_nav_core.model import EANav, EANavConfig
    from ea_nav_core.model.checkpoint import load_checkpoint

    weights = {
        'action_loss_weight': cfg.action_weight,
        'distance_loss_weight': cfg.dist_weight,
        'correction_loss_weight': cfg.corr_weight,
    }
    if cfg.action_dim_weights:
        weights['action_dim_weights'] = tuple(float(v) for v in cfg.action_dim_weights)
    if cfg.distance_near_gain is not None:
        weights['distance_near_gain'] = float(cfg.distance_near_gain)
    if cfg.distance_gate_weight is not None:
        weights['distance_gate_weight'] = float(cfg.distance_gate_weight)
    if cfg.init_from:
        start = load_checkpoint(cfg.init_from)
        start_cfg = start.cfg
        if bool(start_cfg.use_embodiment_token) != bool(cfg.use_embodiment_token):
            raise ValueError(
                f'--init-from {cfg.init_from} was trained with '
                f'use_embodiment_token={start_cfg.use_embodiment_token}, this run '
                f'asks for {cfg.use_embodiment_token}; pass the matching flag'
            )
        model_cfg = replace(start_cfg, **weights)
        model = EANav(model_cfg)
        model.load_state_dict(start.state_dict())
        return model, model_cfg
    if cfg.depth_grid:
        weights['depth_grid'] = cfg.depth_grid
    if cfg.max_depth_m:
        weights['max_depth_m'] = cfg.max_depth_m
    model_cfg = EANavConfig.preset(
        cfg.preset, use_embodiment_token=cfg.use_embodiment_token, **weights
    )
    return EANav(model_cfg), model_cfg


def load_training_set(cfg: TrainConfig, model_cfg, rank: int = 0):
    """Records (episodes and bags), timing, and for stage 2 the risk labels."""
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.data.training_set import TrainingSet

    records, counts = [], {}
    if cfg.data:
        from ea_nav_core.data.sim_dataset import load_sim_episodes

        recs, counts = load_sim_episodes(cfg.data, cfg.categories or None)
        records += recs
    if cfg.bags:
        from ea_nav_core.data.bag_stream import records_from_config

        records += records_from_config(cfg, model_cfg.image_size, progress=rank == 0)
        counts['bags'] = len(cfg.bags)
    if not records:
        raise ValueError(
            f'no usable episodes in {cfg.data + cfg.bags} (counts {counts}); '
            'check the paths and --categories'
        )
    for rec in records:
        if rec.rgb.shape[1:3] != (model_cfg.image_size, model_cfg.image_size):
            raise ValueError(
                f'episode {rec.source} has {rec.rgb.shape[1]}x{rec.rgb.shape[2]} '
                f'images, the {model_cfg.preset_name} model reads '
                f'{model_cfg.image_size}x{model_cfg.image_size}; regenerate with '
                f'--image-size {model_cfg.image_size}'
            )
    timing = model_timing(model_cfg, records[0].dt_s)
    labels = None
    if cfg.stage == 'finetune':
        from ea_nav_core.data.risk_build import cached_risk_labels

        labels = cached_risk_labels(cfg, records, timing, model_cfg, verbose=rank == 0)
    ts = TrainingSet(
        records,
        timing,
        hindsight_prob=cfg.hindsight_prob,
        risk_labels=labels,
        risk_fraction=cfg.risk_fraction if cfg.augment else 0.0,
        risk_frame_share=cfg.risk_frame_share if cfg.augment else 0.0,
        risk_threshold_m=float(model_cfg.risk_threshold_m),
    )
    return ts, counts


def _check_resume(state_path: Path, cfg: TrainConfig) -> int:
    meta = read_state_metadata(state_path)
    saved = meta['train_config']
    now = json.loads(json.dumps(cfg.resume_key()))
    diffs = [k for k in now if saved.get(k) != now[k]]
    if diffs:
        raise ValueError(
            f'cannot resume {state_path}: train.{diffs[0]} was '
            f'{saved.get(diffs[0])!r}, now {now[diffs[0]]!r} (fields {diffs})'
        )
    return meta['step']


def train(cfg: TrainConfig, ctx: DistContext | None = None) -> dict:
    """Run (or resume) one stage; returns a summary dict (rank 0 writes the files)."""
    own_ctx = ctx is None
    ctx = ctx or init_distributed(cfg.device)
    torch.set_num_threads(cfg.threads)
    # Trained weights and Adam moments drift into subnormal floats, which x86 computes on
    # microcode: measured 1.27 s vs 0.93 s per tiny-preset step of 64 late in stage 1.
    torch.set_flush_denormal(True)
    out = Path(cfg.out_dir)
    if ctx.is_main:
        out.mkdir(parents=True, exist_ok=True)
    try:
        return _train(cfg, ctx, out)
    finally:
        if own_ctx:
            shutdown_distributed(ctx)


def _train(cfg: TrainConfig, ctx: DistContext, out: Path) -> dict:
    torch.manual_seed(cfg.seed)  # identical initial weights on every rank
    model, model_cfg = build_model(cfg)
    if cfg.stage == 'finetune' and cfg.freeze_encoders:
        model.set_frozen(rgb=True, depth=True)
    if cfg.heads_only:
        _train_heads_only(model)
    model.to(ctx.device)
    data, counts = load_training_set(cfg, model_cfg, ctx.rank)
    if cfg.batch_size % ctx.world_size:
        raise ValueError(
            f'train.batch_size {cfg.batch_size} must divide by the number of DDP '
            f'processes {ctx.world_size}'
        )
    local_bs = cfg.batch_size // ctx.world_size
    optimizer = build_optimizer(model.parameters(), cfg.optimizer, cfg.lr_max, cfg.weight_decay)

    state_path = out / 'state.safetensors'
    start = 0
    if cfg.resume and state_path.exists():
        start = _check_resume(state_path, cfg)
        load_train_state(state_path, model, optimizer)
    module = _distributed(model, ctx)

    log = MetricsLog(out, resume_step=start if cfg.resume else None) if ctx.is_main else None
    end = cfg.steps if not cfg.stop_after else min(cfg.steps, cfg.stop_after)
    bar = None
    if ctx.is_main and cfg.progress:
        from tqdm import tqdm

        bar = tqdm(total=cfg.steps, initial=start, desc=f'ea-nav {cfg.stage}', unit='step')
    t0 = time.perf_counter()
    model.train()
    if cfg.heads_only:  # the frozen plan branch runs as at inference (no dropout)
        model.input_encoder.eval()
        model.action_prediction.eval()
    logs_acc: dict[str, list[float]] = {}
    for step in range(start, end):
        lr, loss, logs = _train_step(cfg, ctx, module, model, optimizer, data, step, local_bs)
        logs_acc.setdefault('loss', []).append(float(loss.detach()))
        for k, v in logs.items():
            logs_acc.setdefault(k, []).append(float(v.detach() if torch.is_tensor(v) else v))
        done = step + 1
        if bar is not None:
            bar.update(1)
            bar.set_postfix(loss=f'{logs_acc["loss"][-1]:.4f}')
        if log is not None and (done % cfg.log_every == 0 or done == end):
            log.log(done, {**{k: float(np.mean(v)) for k, v in logs_acc.items()}, 'lr': lr})
            logs_acc = {}
        if ctx.is_main and (done % cfg.ckpt_every == 0 or done == end):
            save_train_state(
                state_path, model, optimizer, done, cfg.resume_key(), _config_dict(model_cfg)
            )
    if bar is not None:
        bar.close()
    wall = time.perf_counter() - t0
    summary = {
        'stage': cfg.stage,
        'steps_done': end,
        'steps_total': cfg.steps,
        'resumed_from': start,
        'wall_s': wall,
        'world_size': ctx.world_size,
        'rank': ctx.rank,
        'frames': len(data),
        'counts': counts,
    }
    if ctx.is_main:
        if log is not None:
            log.close()
        _write_outputs(cfg, out, model, model_cfg, end, summary, camera_mount_metadata(data))
    return summary


def _train_heads_only(model) -> None:
    """Freeze every parameter but Spatial Perception's and Risk-Aware Correction's."""
    model.requires_grad_(False)
    model.spatial_perception.requires_grad_(True)
    model.risk_aware_correction.requires_grad_(True)


def _distributed(model, ctx: DistContext):
    """``model`` wrapped for DDP when ``ctx`` is distributed, else ``model`` itself."""
    if not ctx.enabled:
        return model
    return torch.nn.parallel.DistributedDataParallel(
        model,
        device_ids=[ctx.device.index] if ctx.device.type == 'cuda' else None,
        find_unused_parameters=True,
    )  # stage 1 leaves the perception/correction heads idle


def _train_step(cfg: TrainConfig, ctx: DistContext, module, model, optimizer, data, step, bs):
    """One optimiser step at ``step``: returns (learning rate, loss, the model's logs)."""
    lr = cosine_lr(step, cfg.steps, cfg.lr_max, cfg.lr_min, cfg.warmup_steps)
    set_lr(optimizer, lr)
    batch = data.batch(step, bs, cfg.seed, ctx.rank, with_labels=cfg.stage == 'finetune')
    batch = {k: v.to(ctx.device) for k, v in batch.items()}
    torch.manual_seed(
        int(np.random.default_rng([cfg.seed, step, ctx.rank, 7]).integers(2**31))
    )  # dropout etc.: a function of (seed, step, rank), so resume is exact
    loss, logs = module(batch, stage=cfg.stage)
    optimizer.zero_grad(set_to_none=True)
    loss.backward()
    if cfg.grad_clip > 0:
        gnorm = torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
        logs = {**logs, 'grad_norm': gnorm}
    optimizer.step()
    return lr, loss, logs


def camera_mount_metadata(data) -> dict[str, str]:
    """The camera mount the training records were made with, as checkpoint metadata (read by
    the node's mount check, ``ea_nav_ros.tf.trained_mount``): the median height [m], pitch
    [deg, down] and forward offset [m], and the height and pitch ranges ('min,max')."""
    records = getattr(data, 'records', None) or []
    if not records:
        return {}
    height = np.array([r.camera_height_m for r in records], dtype=np.float64)
    pitch = np.degrees([r.camera_pitch_rad for r in records])
    forward = np.array([r.camera_forward_m for r in records], dtype=np.float64)
    return {
        'camera_height_m': f'{float(np.median(height)):.4f}',
        'camera_pitch_deg': f'{float(np.median(pitch)):.3f}',
        'camera_forward_m': f'{float(np.median(forward)):.4f}',
        'camera_height_range_m': f'{height.min():.4f},{height.max():.4f}',
        'camera_pitch_range_deg': f'{pitch.min():.3f},{pitch.max():.3f}',
    }


def _write_outputs(cfg, out: Path, model, model_cfg, end: int, summary: dict, mount=None):
    """Rank 0's files: the deployable checkpoint (once all steps are done; ``mount``: the
    :func:`camera_mount_metadata` written into it), the config and the summary."""
    from ea_nav_core.model.checkpoint import save_checkpoint

    if end == cfg.steps:
        meta = {
            'train_stage': cfg.stage,
            'train_steps': str(cfg.steps),
            'train_seed': str(cfg.seed),
            'train_augment': str(cfg.augment),
            'train_data': json.dumps(cfg.data + cfg.bags),
            'frame_interval_s': str(model_cfg.frame_interval_s),
            'horizon_dt_s': str(model_cfg.horizon_dt_s),
            **(mount or {}),
        }
        save_checkpoint(model, out / 'model.safetensors', meta)
    (out / 'train_config.json').write_text(json.dumps(cfg.to_dict(), indent=2) + '\n')
    (out / 'summary.json').write_text(json.dumps(summary, indent=2) + '\n')


def _config_dict(model_cfg) -> dict:
    from dataclasses import asdict, is_dataclass

    return asdict(model_cfg) if is_dataclass(model_cfg) else dict(vars(model_cfg))
