"""Hostile checkpoints, bad start parameters and a damaged bag: the program refuses with one
line that says what is wrong, exit code 1, no traceback, and never loads a pickle."""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest
from harness import node_command, node_env

DOMAIN = 58
ROOT = Path(__file__).resolve().parents[2]


def _retagged(src: str, dst: Path, **metadata) -> Path:
    from safetensors import safe_open
    from safetensors.numpy import save_file

    with safe_open(src, framework='np') as f:
        tensors = {k: f.get_tensor(k) for k in f.keys()}
        meta = {**(f.metadata() or {}), **metadata}
    save_file(tensors, str(dst), metadata=meta)
    return dst


def _checkpoints(tmp: Path, untrained: str) -> dict[str, tuple[Path, str]]:
    """case -> (file, a word the one line must contain)."""
    marker = tmp / 'pickle_ran'
    evil = pickle.dumps(
        type('Evil', (), {'__reduce__': lambda self: (os.mkdir, (str(marker),))})(), protocol=2
    )
    pt = tmp / 'weights.pt'
    with zipfile.ZipFile(pt, 'w') as z:  # torch.save's layout: a zip with a pickle inside
        z.writestr('archive/data.pkl', evil)
    legacy = tmp / 'legacy.pth'
    legacy.write_bytes(evil)
    truncated = tmp / 'truncated.safetensors'
    truncated.write_bytes(Path(untrained).read_bytes()[:5000])
    empty = tmp / 'empty.safetensors'
    empty.write_bytes(b'')
    folder = tmp / 'a_folder.safetensors'
    folder.mkdir()
    return {
        'missing': (tmp / 'nope.safetensors', 'does not exist'),
        'directory': (folder, 'is a directory'),
        'torch_zip_pt': (pt, 'zip archive'),
        'legacy_pickle_pth': (legacy, 'pickle'),
        'truncated': (truncated, 'cannot be loaded'),
        'empty_file': (empty, 'cannot be loaded'),
        'tau_out_of_range': (
            _retagged(untrained, tmp / 'tau5.safetensors', correction_threshold='5'),
            'correction_threshold',
        ),
        'tau_not_a_number': (
            _retagged(untrained, tmp / 'tau_x.safetensors', correction_threshold='high'),
            'correction_threshold',
        ),
        'foreign_config': (
            _retagged(untrained, tmp / 'foreign.safetensors', ea_nav_config='{"width": -3}'),
            'ea_nav_config',
        ),
    }


def _launch(*args: str) -> subprocess.Popen:
    return subprocess.Popen(
        node_command(None, *args),
        env=node_env(DOMAIN),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _finish(proc: subprocess.Popen, timeout_s: float = 120.0) -> subprocess.CompletedProcess:
    try:
        out, err = proc.communicate(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, err = proc.communicate()
    return subprocess.CompletedProcess(proc.args, proc.returncode, out, err)


def _one_line(proc: subprocess.CompletedProcess, needle: str) -> str:
    assert proc.returncode == 1, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert 'Traceback' not in proc.stderr
    assert lines[0].startswith('ea_nav: ') and needle in lines[0], lines[0]
    return lines[0]


CASES = [
    'missing',
    'directory',
    'torch_zip_pt',
    'legacy_pickle_pth',
    'truncated',
    'empty_file',
    'tau_out_of_range',
    'tau_not_a_number',
    'foreign_config',
]
BAD_START_PARAMETERS = [
    ('embodiment.width:=-0.5', 'embodiment.width'),
    ('embodiment.max_traversable_height:=0.5', 'max_traversable_height'),
    ('goal:=[1.0e300, 0.0]', 'goal'),
    ('control_rate_hz:=0.0', 'control_rate_hz'),
    ('device:=cuda:7', 'device'),
]


@pytest.fixture(scope='module')
def started(tmp_path_factory, untrained):
    """Every refused start at once (each process spends its time importing torch), so the
    module costs about one start per core instead of one per case."""
    tmp = tmp_path_factory.mktemp('hostile')
    files = _checkpoints(tmp, untrained)
    procs = {case: _launch('-p', f'checkpoint:={files[case][0]}') for case in CASES}
    procs.update({arg: _launch('-p', arg) for arg, _ in BAD_START_PARAMETERS})
    done = {key: _finish(proc) for key, proc in procs.items()}
    return tmp, files, done


@pytest.mark.parametrize('case', CASES)
def test_hostile_checkpoint_is_refused_in_one_line(case, started):
    tmp, files, done = started
    line = _one_line(done[case], files[case][1])
    assert not (tmp / 'pickle_ran').exists(), 'a pickle was executed'
    if case == 'tau_out_of_range':
        assert "'5'" in line  # the value found, not a silent clamp


@pytest.mark.parametrize(('arg', 'needle'), BAD_START_PARAMETERS)
def test_bad_start_parameter_is_refused_in_one_line(arg, needle, started):
    _one_line(started[2][arg], needle)


def test_damaged_bag_is_refused_without_a_traceback(tmp_path):
    bag = ROOT / 'bags' / 'synthetic_corridor'
    mcaps = sorted(bag.glob('*.mcap'))
    assert mcaps, f'the shipped bag {bag} has no .mcap file'
    damaged = tmp_path / 'damaged.mcap'
    data = mcaps[0].read_bytes()
    damaged.write_bytes(data[: len(data) // 3])  # cut mid-recording
    replay = Path(sys.executable).with_name('ea-nav-replay')
    cmd = [str(replay)] if replay.exists() else [sys.executable, '-m', 'ea_nav_ros.replay']
    proc = subprocess.run(
        [*cmd, str(damaged), '--out', str(tmp_path / 'out')],
        env=node_env(DOMAIN),
        capture_output=True,
        text=True,
        timeout=180,
    )
    assert proc.returncode != 0, proc.stdout[-1000:]
    assert 'Traceback' not in proc.stderr, proc.stderr[-2000:]
    assert 'damaged.mcap' in proc.stderr or 'damaged.mcap' in proc.stdout
