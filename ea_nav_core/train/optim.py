"""Optimiser and learning-rate schedule of the paper's appendix (Adam, wd 1e-4, cosine).

The schedule is a pure function of the step, so a resumed run needs no scheduler state: the
learning rate at step ``s`` is recomputed from ``s`` alone.
"""

from __future__ import annotations

import math

import torch

__all__ = ['build_optimizer', 'cosine_lr', 'set_lr']


def cosine_lr(
    step: int, total_steps: int, lr_max: float, lr_min: float, warmup_steps: int = 0
) -> float:
    """Cosine decay from ``lr_max`` at step 0 (after a linear warm-up) to ``lr_min`` at the end."""
    if total_steps <= 0:
        raise ValueError(f'total_steps must be > 0, got {total_steps}')
    if warmup_steps > 0 and step < warmup_steps:
        return lr_max * (step + 1) / warmup_steps
    span = max(1, total_steps - warmup_steps)
    progress = min(1.0, max(0.0, (step - warmup_steps) / span))
    return lr_min + 0.5 * (lr_max - lr_min) * (1.0 + math.cos(math.pi * progress))


def build_optimizer(params, name: str, lr: float, weight_decay: float) -> torch.optim.Optimizer:
    """``adam`` (the paper: Adam with L2 weight decay) or ``adamw`` (decoupled decay)."""
    params = [p for p in params if p.requires_grad]
    if name == 'adam':
        return torch.optim.Adam(params, lr=lr, weight_decay=weight_decay)
    if name == 'adamw':
        return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay)
    raise ValueError(f"train.optimizer must be 'adam' or 'adamw', got {name!r}")


def set_lr(optimizer: torch.optim.Optimizer, lr: float) -> None:
    for group in optimizer.param_groups:
        group['lr'] = lr
