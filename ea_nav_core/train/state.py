"""Resumable training state in one ``.safetensors`` file (no pickles).

What a resume needs, and nothing else, because everything random in the loop is a pure function
of ``(seed, step, rank)`` (batch indices, goal relabelling, dropout seeds) and the learning rate
is a pure function of the step:

- ``model.<name>``: every tensor of the model's ``state_dict``;
- ``optim.<param index>.<key>``: every tensor of the optimiser state (Adam's ``step``,
  ``exp_avg``, ``exp_avg_sq``);
- metadata (strings): ``step`` (optimiser steps done), ``param_groups`` (JSON, hyper-parameters
  without the tensors), ``train_config`` and ``model_config`` (JSON) so that a mismatched resume
  is refused with a message naming the field.

The file is written to a temporary name and renamed, so an interrupted save never leaves a
truncated ``state.safetensors`` behind.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch
from safetensors.torch import load_file, safe_open, save_file

from ea_nav_core.atomic_files import atomic_path

__all__ = ['save_train_state', 'load_train_state', 'read_state_metadata']


def save_train_state(
    path: str | Path,
    model: torch.nn.Module,
    optimizer: torch.optim.Optimizer,
    step: int,
    train_config: dict,
    model_config: dict,
) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tensors: dict[str, torch.Tensor] = {}
    for name, value in model.state_dict().items():
        tensors[f'model.{name}'] = value.detach().cpu().contiguous().clone()
    opt = optimizer.state_dict()
    for index, entry in opt['state'].items():
        for key, value in entry.items():
            if not torch.is_tensor(value):
                value = torch.tensor(value)
            tensors[f'optim.{index}.{key}'] = value.detach().cpu().contiguous().clone()
    groups = [{k: v for k, v in g.items()} for g in opt['param_groups']]
    metadata = {
        'format': 'ea_nav.train_state.v1',
        'step': str(int(step)),
        'param_groups': json.dumps(groups),
        'train_config': json.dumps(train_config, sort_keys=True),
        'model_config': json.dumps(model_config, sort_keys=True),
    }
    with atomic_path(path) as tmp:
        save_file(tensors, str(tmp), metadata=metadata)


def read_state_metadata(path: str | Path) -> dict:
    with safe_open(str(path), framework='pt') as f:
        meta = f.metadata() or {}
    if meta.get('format') != 'ea_nav.train_state.v1':
        raise ValueError(
            f'{path} is not an ea_nav training state (metadata format '
            f'{meta.get("format")!r}); pass the run directory of `ea-nav train`'
        )
    return {
        'step': int(meta['step']),
        'param_groups': json.loads(meta['param_groups']),
        'train_config': json.loads(meta['train_config']),
        'model_config': json.loads(meta['model_config']),
    }


def load_train_state(
    path: str | Path, model: torch.nn.Module, optimizer: torch.optim.Optimizer | None
) -> dict:
    """Load weights (strictly) and optimiser state into the given objects; returns the metadata."""
    meta = read_state_metadata(path)
    tensors = load_file(str(path))
    weights = {k[len('model.') :]: v for k, v in tensors.items() if k.startswith('model.')}
    missing, unexpected = model.load_state_dict(weights, strict=False)
    if missing or unexpected:
        raise ValueError(
            f'training state {path} does not fit the model: missing {missing[:5]}, '
            f'unexpected {unexpected[:5]}; was it saved with another model config?'
        )
    if optimizer is not None:
        state: dict[int, dict[str, torch.Tensor]] = {}
        for key, value in tensors.items():
            if not key.startswith('optim.'):
                continue
            _, index, name = key.split('.', 2)
            state.setdefault(int(index), {})[name] = value
        groups = meta['param_groups']
        n_params = sum(len(g['params']) for g in optimizer.param_groups)
        n_saved = sum(len(g['params']) for g in groups)
        if n_params != n_saved:
            raise ValueError(
                f'training state {path} holds optimiser state for {n_saved} '
                f'parameters, the optimiser has {n_params}'
            )
        for group in groups:
            if 'betas' in group:
                group['betas'] = tuple(group['betas'])
        optimizer.load_state_dict({'state': state, 'param_groups': groups})
    return meta
