"""PyTorch DDP set-up under ``torchrun`` (or any launcher that sets the standard variables).

``torchrun --nproc_per_node=N -m ea_nav_core.cli train ...`` sets ``RANK``, ``WORLD_SIZE``,
``LOCAL_RANK``, ``MASTER_ADDR`` and ``MASTER_PORT``; multi-node runs add ``--nnodes`` and
``--rdzv-endpoint`` to the same command. Without those variables training runs as a single
process. Backend: ``nccl`` when the process has a CUDA device, ``gloo`` otherwise (CPU, tests).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import torch
import torch.distributed as dist

__all__ = ['DistContext', 'init_distributed', 'shutdown_distributed']


@dataclass(frozen=True)
class DistContext:
    rank: int
    world_size: int
    local_rank: int
    device: torch.device
    initialised_here: bool  # this module created the process group and must destroy it

    @property
    def is_main(self) -> bool:
        return self.rank == 0

    @property
    def enabled(self) -> bool:
        return self.world_size > 1


def init_distributed(device: str = 'cpu', backend: str | None = None) -> DistContext:
    """Join the process group described by the environment (or an existing one)."""
    if dist.is_available() and dist.is_initialized():
        rank, world = dist.get_rank(), dist.get_world_size()
        local = int(os.environ.get('LOCAL_RANK', rank))
        return DistContext(rank, world, local, _device(device, local), False)
    world = int(os.environ.get('WORLD_SIZE', '1'))
    if world <= 1:
        return DistContext(0, 1, 0, _device(device, 0), False)
    rank = int(os.environ['RANK'])
    local = int(os.environ.get('LOCAL_RANK', rank))
    dev = _device(device, local)
    if backend is None:
        backend = 'nccl' if dev.type == 'cuda' else 'gloo'
    if dev.type == 'cuda':
        torch.cuda.set_device(dev)
    dist.init_process_group(backend=backend, rank=rank, world_size=world)
    return DistContext(rank, world, local, dev, True)


def _device(name: str, local_rank: int) -> torch.device:
    dev = torch.device(name)
    if dev.type == 'cuda' and dev.index is None:
        dev = torch.device('cuda', local_rank)
    return dev


def shutdown_distributed(ctx: DistContext) -> None:
    if ctx.initialised_here and dist.is_initialized():
        dist.destroy_process_group()
