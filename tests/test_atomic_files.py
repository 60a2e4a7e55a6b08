"""Files written through ``atomic_files`` are whole or absent, never half-written."""

from __future__ import annotations

import numpy as np
import pytest

from ea_nav_core.atomic_files import atomic_path, write_npz_atomic, write_text_atomic
from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.model.checkpoint import load_checkpoint, save_checkpoint


def test_failed_write_keeps_the_previous_file_and_removes_the_temporary(tmp_path):
    path = tmp_path / 'report.md'
    write_text_atomic(path, 'old\n')
    with pytest.raises(RuntimeError, match='disk full'):
        with atomic_path(path) as tmp:
            tmp.write_text('half of the new')
            raise RuntimeError('disk full')
    assert path.read_text() == 'old\n'
    assert sorted(p.name for p in tmp_path.iterdir()) == ['report.md']


def test_temporary_name_is_not_matched_by_the_file_glob(tmp_path):
    path = tmp_path / 'episode_00003.npz'
    with atomic_path(path) as tmp:
        assert tmp.parent == tmp_path
        assert not tmp.match('episode_*.npz')
        assert not path.exists()  # nothing appears under the final name before the end
        tmp.write_bytes(b'x')
    assert path.read_bytes() == b'x'
    with atomic_path(tmp_path / 'model.safetensors', keep_extension=True) as tmp:
        assert tmp.name == 'model.tmp.safetensors'
        tmp.write_bytes(b'y')
    assert (tmp_path / 'model.safetensors').read_bytes() == b'y'


def test_npz_and_checkpoint_writers_go_through_it(tmp_path, monkeypatch):
    write_npz_atomic(tmp_path / 'a.npz', {'x': np.arange(3)})
    assert np.load(tmp_path / 'a.npz')['x'].tolist() == [0, 1, 2]

    model = EANav(EANavConfig.preset('tiny'))
    ckpt = tmp_path / 'model.safetensors'
    save_checkpoint(model, ckpt)
    before = ckpt.read_bytes()

    import safetensors.torch

    def failing_save(tensors, filename, metadata=None):
        with open(filename, 'wb') as f:
            f.write(b'truncated')
        raise OSError('No space left on device')

    monkeypatch.setattr(safetensors.torch, 'save_file', failing_save)
    with pytest.raises(OSError, match='No space'):
        save_checkpoint(model, ckpt)
    assert ckpt.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir() if 'tmp' in p.name] == []
    monkeypatch.undo()
    load_checkpoint(str(ckpt))  # still loads
