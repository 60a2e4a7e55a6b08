"""Write an untrained tiny-preset checkpoint (seeded) where the shipped one is expected.

``python -m ea_nav_core.checkpoints.make_untrained [PATH] [--force]``

The weights are EANav(EANavConfig.preset('tiny')) right after ``torch.manual_seed(0)``; the
metadata says ``trained: false`` so the node warns that the robot will not drive usefully.
Without ``--force`` an existing file (a trained checkpoint) is left alone.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ea_nav_core.checkpoints import default_checkpoint_path

__all__ = ['make_untrained']


def make_untrained(path: str | Path | None = None, seed: int = 0) -> Path:
    """Save the seeded untrained tiny model to ``path`` (default: the shipped location)."""
    import torch

    from ea_nav_core.model import EANav, EANavConfig
    from ea_nav_core.model.checkpoint import save_checkpoint

    path = Path(path) if path is not None else default_checkpoint_path()
    torch.manual_seed(seed)
    model = EANav(EANavConfig.preset('tiny'))
    path.parent.mkdir(parents=True, exist_ok=True)
    save_checkpoint(model, path, extra_metadata={'trained': 'false', 'seed': str(seed)})
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('path', nargs='?', default=None, help='output .safetensors')
    parser.add_argument('--force', action='store_true', help='overwrite an existing file')
    args = parser.parse_args(argv)
    target = Path(args.path) if args.path else default_checkpoint_path()
    if target.exists() and not args.force:
        print(f'{target} exists; not overwriting (use --force)', file=sys.stderr)
        return 1
    print(f'wrote untrained checkpoint {make_untrained(target)}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
