"""What the node needs before it can run: the policy from its checkpoint, or one line why not.

No rclpy: the node turns :class:`StartupError` into an exit code, the demo reads the same
``trained`` flag.
"""

from __future__ import annotations

from pathlib import Path

__all__ = ['StartupError', 'checkpoint_is_untrained', 'load_policy', 'ready_line']


class StartupError(RuntimeError):
    """The node cannot start (bad parameter, missing or incompatible checkpoint, no CUDA)."""


def checkpoint_is_untrained(metadata: dict) -> bool:
    """True when a checkpoint's metadata says ``trained=false`` (also ``0``, ``no``)."""
    return str(metadata.get('trained', 'true')).lower() in ('false', '0', 'no')


def load_policy(settings):
    """Load ``settings.checkpoint`` on ``settings.device`` with ``settings.inference``'s path;
    returns (policy, metadata).

    ``settings``: the node's ``NodeSettings``. Raises :class:`StartupError` with one line saying
    what is wrong and what to do.
    """
    path = Path(settings.checkpoint).expanduser()
    if path.is_dir():
        raise StartupError(
            f'parameter checkpoint: {path} is a directory; pass the .safetensors file in it, '
            '-p checkpoint:=<dir>/<file>.safetensors'
        )
    if not path.is_file():
        raise StartupError(
            f'parameter checkpoint: {path} does not exist; pass -p checkpoint:=<file>.safetensors '
            '(create an untrained one with python -m ea_nav_core.checkpoints.make_untrained)'
        )
    import torch

    if settings.device.startswith('cuda') and not torch.cuda.is_available():
        raise StartupError(
            f'parameter device: {settings.device!r} requested but CUDA is not '
            'available to torch here; use -p device:=cpu'
        )
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import CheckpointError, Policy

    try:
        metadata = read_metadata(path)
        policy = Policy.load(
            str(path),
            device=settings.device,
            inference=getattr(settings, 'inference', 'reference'),
        )
    except (CheckpointError, ValueError, OSError, RuntimeError, KeyError) as exc:
        detail = ' '.join(str(exc).split()) or type(exc).__name__
        raise StartupError(f'parameter checkpoint: {path} cannot be loaded: {detail}') from None
    return policy, metadata


def ready_line(settings, rgb_topic: str, policy=None) -> str:
    """The one line the node logs once it runs: robot, body [m], limits, rate, device, and
    for ``inference:=fast`` the weight precision ``policy`` chose for this device."""
    body = settings.embodiment
    line = (
        f'ea_nav ready: robot={settings.robot} body L={body.length:.3f} W={body.width:.3f} '
        f'H={body.height:.3f} P_max={body.max_traversable_height:.3f} m, '
        f'v<={settings.max_linear_speed} m/s, w<={settings.max_angular_speed} rad/s, '
        f'{settings.control_rate_hz} Hz on {settings.device}, rgb from {rgb_topic}'
    )
    # the node also runs with other policy objects, which may have no inference attribute
    if getattr(policy, 'inference', 'reference') == 'fast':
        p = policy.precision
        what = 'int8 linear layers' if p == 'int8' else f'{p} weights'
        line += f', inference fast with {what}'
        if p != 'bf16':
            line += ' (this device has no native bf16)'
    return line
