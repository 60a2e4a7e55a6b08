"""Weight averaging of checkpoints (``ea-nav average``): the mean, its guards, its record."""

from __future__ import annotations

import json

import pytest
import torch

from ea_nav_core.cli import main
from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.model.averaging import AVERAGED_FROM_KEY, average_checkpoints
from ea_nav_core.model.checkpoint import (
    CheckpointError,
    load_checkpoint,
    read_metadata,
    save_checkpoint,
)


def _model(seed: int, **overrides) -> EANav:
    torch.manual_seed(seed)
    return EANav(EANavConfig.preset('tiny', **overrides), load_pretrained=False).eval()


@pytest.fixture()
def two_files(tmp_path):
    a, b = _model(0), _model(1)
    b.normaliser.load_state_dict(a.normaliser.state_dict())
    pa, pb = tmp_path / 'a.safetensors', tmp_path / 'b.safetensors'
    save_checkpoint(a, pa, {'correction_threshold': '0.7'})
    save_checkpoint(b, pb, {'correction_threshold': '0.75'})
    return pa, pb


def test_weighted_mean_of_every_learned_tensor(two_files, tmp_path):
    pa, pb = two_files
    out = tmp_path / 'soup.safetensors'
    average_checkpoints([pa, pb], out, weights=[3.0, 1.0])
    a, b, soup = load_checkpoint(pa), load_checkpoint(pb), load_checkpoint(out)
    sa, sb, ss = a.state_dict(), b.state_dict(), soup.state_dict()
    learned = [n for n in sa if sa[n].is_floating_point() and not n.startswith('normaliser.')]
    moved = 0
    for name in learned:
        torch.testing.assert_close(ss[name], 0.75 * sa[name] + 0.25 * sb[name])
        moved += int(not torch.equal(sa[name], sb[name]))
    assert moved > 10  # the two seeds differ, so the check above is not trivially true
    for name in sa:
        if name.startswith('normaliser.'):
            assert torch.equal(ss[name], sa[name])


def test_metadata_keeps_the_first_and_records_the_inputs(two_files, tmp_path):
    pa, pb = two_files
    out = tmp_path / 'soup.safetensors'
    average_checkpoints([pa, pb], out)
    meta = read_metadata(out)
    assert meta['correction_threshold'] == '0.7'
    record = json.loads(meta[AVERAGED_FROM_KEY])
    assert [r['file'] for r in record] == [str(pa), str(pb)]
    assert all(len(r['sha256_16']) == 16 for r in record)
    assert json.loads(meta['averaged_weights']) == [0.5, 0.5]


def test_refuses_another_config(two_files, tmp_path):
    pa, _ = two_files
    other = tmp_path / 'other.safetensors'
    save_checkpoint(_model(2, frame_interval_s=0.3), other)
    with pytest.raises(CheckpointError, match='frame_interval_s'):
        average_checkpoints([pa, other], tmp_path / 'soup.safetensors')


def test_refuses_another_normalisation(tmp_path):
    a, b = _model(0), _model(1)
    b.normaliser.load_state_dict(a.normaliser.state_dict())
    with torch.no_grad():
        b.normaliser.goal_scale_m.mul_(2.0)
    pa, pb = tmp_path / 'a.safetensors', tmp_path / 'b.safetensors'
    save_checkpoint(a, pa)
    save_checkpoint(b, pb)
    with pytest.raises(CheckpointError, match='normaliser.goal_scale_m'):
        average_checkpoints([pa, pb], tmp_path / 'soup.safetensors')
    assert not (tmp_path / 'soup.safetensors').exists()


@pytest.mark.parametrize(
    ('weights', 'message'), [([1.0], '1 weights for 2'), ([1.0, 0.0], 'positive')]
)
def test_bad_weights_are_named(two_files, tmp_path, weights, message):
    with pytest.raises(ValueError, match=message):
        average_checkpoints(list(two_files), tmp_path / 's.safetensors', weights)


def test_cli_writes_the_mean_and_reports_errors(two_files, tmp_path, capsys):
    pa, pb = two_files
    out = tmp_path / 'soup3' / 'model.safetensors'  # a folder not made yet, as in the chain
    assert main(['average', str(pa), str(pb), '--out', str(out)]) == 0
    assert out.is_file()
    assert main(['average', str(pa), '--out', str(tmp_path / 'one.safetensors')]) == 2
    assert 'at least two' in capsys.readouterr().err
