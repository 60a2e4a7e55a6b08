"""EA-Nav checkpoints: one ``.safetensors`` file, the EANavConfig as JSON in its metadata.

Metadata keys: ``format`` (``ea_nav/1``), ``ea_nav_config`` (EANavConfig JSON: preset,
normalisation, frame interval, horizon dt, ...), plus any ``extra_metadata`` strings (for
example ``trained``). Loading never unpickles anything; a file whose tensors do not match the
config's model raises ``CheckpointError`` naming the tensor.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import torch

from ea_nav_core.atomic_files import atomic_path

from .config import EANavConfig
from .eanav import EANav

__all__ = ['CheckpointError', 'save_checkpoint', 'load_checkpoint', 'read_metadata']

FORMAT = 'ea_nav/1'
_RESERVED = ('format', 'ea_nav_config')


class CheckpointError(ValueError):
    """A checkpoint file is missing, unreadable or does not match its own config."""


def save_checkpoint(model: EANav, path, extra_metadata: dict[str, str] | None = None) -> None:
    """Write every parameter and buffer (float32 copies) and the config to ``path``."""
    from safetensors.torch import save_file

    path = os.fspath(path)
    if not path.endswith('.safetensors'):
        raise ValueError(f'checkpoint path must end with .safetensors, got {path!r}')
    metadata = {'format': FORMAT, 'ea_nav_config': model.cfg.to_json()}
    for key, value in (extra_metadata or {}).items():
        if key in _RESERVED:
            raise ValueError(f'extra_metadata key {key!r} is reserved')
        if not isinstance(key, str) or not isinstance(value, str):
            raise ValueError(f'extra_metadata must map str to str, got {key!r}: {value!r}')
        metadata[key] = value
    state = {}
    for name, tensor in model.state_dict().items():
        t = tensor.detach().to('cpu')
        state[name] = (t.float() if t.is_floating_point() else t).contiguous().clone()
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    # a crash mid-write leaves the previous checkpoint, never a truncated one
    with atomic_path(path, keep_extension=True) as tmp:
        save_file(state, str(tmp), metadata=metadata)
        _sort_header(tmp)


def _sort_header(path) -> None:
    """Rewrite a .safetensors header with sorted keys, so equal contents give equal bytes.

    safetensors writes the metadata keys in a random order (a hash map), so saving one model
    twice gave two files with different sha256. The header is JSON after an 8-byte
    little-endian length, padded with spaces so the data starts on an 8-byte boundary; the
    tensors' offsets count from the data's start, so a header of another length is fine.
    """
    with open(path, 'rb') as f:
        raw = f.read()
    n = int.from_bytes(raw[:8], 'little')
    header = json.loads(raw[8 : 8 + n])
    text = json.dumps(header, sort_keys=True, separators=(',', ':'), ensure_ascii=False).encode()
    text += b' ' * (-(8 + len(text)) % 8)
    with open(path, 'wb') as f:
        f.write(len(text).to_bytes(8, 'little'))
        f.write(text)
        f.write(raw[8 + n :])


def read_metadata(path) -> dict[str, str]:
    """The metadata of a checkpoint without loading its tensors."""
    from safetensors import safe_open

    path = os.fspath(path)
    if os.path.isdir(path):
        raise CheckpointError(f'checkpoint {path!r} is a directory, not a .safetensors file')
    if not os.path.isfile(path):
        raise CheckpointError(f'checkpoint {path!r} does not exist')
    foreign = _foreign_format(path)
    if foreign is not None:
        raise CheckpointError(
            f'checkpoint {path!r} is not a readable .safetensors file: it is {foreign}; ea_nav '
            'never loads pickled weights: save the state dict with safetensors.torch.save_file'
        )
    try:
        with safe_open(path, framework='pt') as f:
            return dict(f.metadata() or {})
    except Exception as exc:  # safetensors raises its own error types for bad headers
        raise CheckpointError(
            f'checkpoint {path!r} is not a readable .safetensors file: {exc}'
        ) from None


def _foreign_format(path: str) -> str | None:
    """What a file that is certainly no safetensors file is, from its first bytes (a
    safetensors file starts with an 8-byte little-endian header length, then '{')."""
    try:
        with open(path, 'rb') as f:
            head = f.read(9)
    except OSError:
        return None
    if head[8:9] == b'{':
        return None  # a safetensors header (whose length may start like a pickle)
    if head.startswith(b'PK\x03\x04'):
        return 'a zip archive (a PyTorch torch.save .pt/.pth file)'
    if head[:2] in (b'\x80\x02', b'\x80\x03') or head[:3] in (b'\x80\x04\x95', b'\x80\x05\x95'):
        return 'a Python pickle (a legacy PyTorch .pt/.pth file)'
    return None


def load_checkpoint(path, device: str | torch.device = 'cpu') -> EANav:
    """Rebuild the model from the file's config and load its tensors (eval mode).

    Pretrained-weight paths in the stored config are not read: the checkpoint holds every
    weight already.
    """
    from safetensors.torch import load_file

    path = os.fspath(path)
    meta = read_metadata(path)
    if meta.get('format') != FORMAT or 'ea_nav_config' not in meta:
        raise CheckpointError(
            f'checkpoint {path!r} has no EA-Nav metadata (format '
            f'{meta.get("format")!r}, expected {FORMAT!r})'
        )
    try:
        cfg = EANavConfig.from_json(meta['ea_nav_config'])
    except (ValueError, TypeError) as exc:
        raise CheckpointError(f'checkpoint {path!r}: invalid ea_nav_config: {exc}') from None
    model = EANav(cfg, load_pretrained=False)
    try:
        state = load_file(path, device='cpu')
    except Exception as exc:
        raise CheckpointError(f'checkpoint {path!r}: cannot read tensors: {exc}') from None
    own = model.state_dict()
    missing = sorted(set(own) - set(state))
    unexpected = sorted(set(state) - set(own))
    if missing:
        raise CheckpointError(
            f'checkpoint {path!r} lacks tensor {missing[0]!r} '
            f'({len(missing)} missing) for preset {cfg.preset_name!r}'
        )
    if unexpected:
        raise CheckpointError(
            f'checkpoint {path!r} has unexpected tensor {unexpected[0]!r} '
            f'({len(unexpected)} unexpected) for preset {cfg.preset_name!r}'
        )
    for name, tensor in own.items():
        if tuple(state[name].shape) != tuple(tensor.shape):
            raise CheckpointError(
                f'checkpoint {path!r}: tensor {name!r} has shape {tuple(state[name].shape)}, '
                f'the config builds {tuple(tensor.shape)}'
            )
    model.load_state_dict(state, strict=True)
    return model.to(device).eval()
