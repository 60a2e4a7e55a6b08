"""Write files so that a reader never sees half of one.

Every file the project writes for later (checkpoints, training state, episodes, labels, logs,
reports) goes to a temporary name beside its final path and is renamed over it only when the
write has finished. A crash, a full disk or Ctrl-C leaves the previous file (or none), never a
truncated one; the temporary file is removed on failure. ``os.replace`` is atomic on POSIX when
both names are in one directory, which is why the temporary name is a sibling.
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Iterator
from pathlib import Path

import numpy as np

__all__ = ['atomic_path', 'write_npz_atomic', 'write_text_atomic']


@contextlib.contextmanager
def atomic_path(path, keep_extension: bool = False) -> Iterator[Path]:
    """Yield a temporary sibling of ``path`` to write; rename it to ``path`` on success.

    The temporary name is ``<name>.tmp``, so globs such as ``episode_*.npz`` never pick up a
    file left by a killed process. ``keep_extension`` gives ``<stem>.tmp<suffix>`` instead, for
    writers that check the extension (``save_checkpoint`` wants ``.safetensors``).
    """
    path = Path(path)
    name = f'{path.stem}.tmp{path.suffix}' if keep_extension else f'{path.name}.tmp'
    tmp = path.with_name(name)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary sibling and a rename."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)


def write_npz_atomic(path, data: dict) -> None:
    """``np.savez_compressed`` of ``data`` (name -> array; no pickles) to ``path`` through a
    temporary sibling and a rename."""
    with atomic_path(path) as tmp, open(tmp, 'wb') as f:
        np.savez_compressed(f, **data)
