"""Checkpoints shipped with the package (``.safetensors``, model config in the metadata)."""

from __future__ import annotations

from pathlib import Path

__all__ = ['DEFAULT_CHECKPOINT_NAME', 'default_checkpoint_path']

DEFAULT_CHECKPOINT_NAME = 'ea_nav_tiny.safetensors'


def default_checkpoint_path() -> Path:
    """Path of the shipped tiny-preset checkpoint (the node's default ``checkpoint``)."""
    return Path(__file__).resolve().parent / DEFAULT_CHECKPOINT_NAME
