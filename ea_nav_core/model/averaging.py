"""Weight averaging of EA-Nav checkpoints that share one architecture and one starting point.

``average_checkpoints(paths, out, weights)`` writes the weighted mean of every floating-point
tensor of the inputs (a "model soup"): models fine-tuned from one checkpoint lie in one basin of
the loss, and their mean is often better than any one of them. The inputs must have the same
``EANavConfig`` and the same tensor names and shapes; every buffer that is not learned (the
normaliser's fixed scales, integer tensors) must be equal in all of them, since a mean of two
normalisations normalises nothing. The output's metadata is the first input's (its tau, camera
mount, training record) plus ``averaged_from`` (file names with their sha256 prefixes) and
``averaged_weights``; run ``ea-nav calibrate`` on it to choose tau for the mean itself.
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path

import torch

from .checkpoint import CheckpointError, load_checkpoint, read_metadata, save_checkpoint

__all__ = ['average_checkpoints', 'AVERAGED_FROM_KEY', 'AVERAGED_WEIGHTS_KEY']

AVERAGED_FROM_KEY = 'averaged_from'
AVERAGED_WEIGHTS_KEY = 'averaged_weights'
# tensors whose values are fixed by the config or the data statistics, not learned
_FIXED_PREFIXES = ('normaliser.',)


def _sha256_prefix(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, 'rb') as f:
        for block in iter(lambda: f.read(1 << 20), b''):
            digest.update(block)
    return digest.hexdigest()[:16]


def _is_fixed(name: str) -> bool:
    return name.startswith(_FIXED_PREFIXES)


def average_checkpoints(
    paths: list[str | os.PathLike],
    out: str | os.PathLike,
    weights: list[float] | None = None,
) -> dict[str, str]:
    """Write the weighted mean of ``paths`` to ``out``; returns the metadata written.

    ``weights`` (default equal) must be positive, one per path; they are normalised to sum 1.
    Raises ``CheckpointError`` naming the file and the tensor or config field that differs.
    """
    paths = [Path(p) for p in paths]
    if len(paths) < 2:
        raise ValueError(f'averaging needs at least two checkpoints, got {len(paths)}')
    if weights is None:
        weights = [1.0] * len(paths)
    if len(weights) != len(paths):
        raise ValueError(f'{len(weights)} weights for {len(paths)} checkpoints')
    if any(not w > 0.0 for w in weights):
        raise ValueError(f'averaging weights must be positive, got {weights}')
    total = float(sum(weights))
    weights = [float(w) / total for w in weights]

    models = [load_checkpoint(p) for p in paths]
    first, first_cfg = models[0], models[0].cfg.to_json()
    for path, model in zip(paths[1:], models[1:], strict=True):
        if model.cfg.to_json() != first_cfg:
            a, b = json.loads(first_cfg), json.loads(model.cfg.to_json())
            field = next(k for k in sorted(set(a) | set(b)) if a.get(k) != b.get(k))
            raise CheckpointError(
                f'{path} has another config than {paths[0]} (field {field!r}: '
                f'{b.get(field)!r} against {a.get(field)!r}); only one architecture averages'
            )
    states = [m.state_dict() for m in models]
    mean = {}
    for name, ref in states[0].items():
        if not ref.is_floating_point() or _is_fixed(name):
            for path, state in zip(paths[1:], states[1:], strict=True):
                if not torch.equal(state[name], ref):
                    raise CheckpointError(
                        f"{path}: fixed tensor {name!r} differs from {paths[0]}'s; the "
                        'checkpoints were not trained with one normalisation'
                    )
            mean[name] = ref.clone()
            continue
        acc = torch.zeros_like(ref, dtype=torch.float64)
        for w, state in zip(weights, states, strict=True):
            acc += w * state[name].double()
        mean[name] = acc.to(ref.dtype)
    first.load_state_dict(mean, strict=True)

    meta = {
        k: v for k, v in read_metadata(paths[0]).items() if k not in ('format', 'ea_nav_config')
    }
    meta[AVERAGED_FROM_KEY] = json.dumps(
        [{'file': str(p), 'sha256_16': _sha256_prefix(p)} for p in paths]
    )
    meta[AVERAGED_WEIGHTS_KEY] = json.dumps([round(w, 6) for w in weights])
    save_checkpoint(first, out, extra_metadata=meta)
    return meta
