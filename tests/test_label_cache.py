"""Stage 2's label cache per data folder (``data.label_cache``): the same labels as one pass over
the whole list, reused by a later run that lists the folder at the same place, rebuilt when the
place or the content changes."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest

from ea_nav_core.data.exact_labels import build_exact_labels
from ea_nav_core.data.label_cache import group_cache_path, label_groups, record_digest
from ea_nav_core.data.risk_build import cached_risk_labels
from ea_nav_core.data.samples import SampleTiming
from ea_nav_core.data.sim_dataset import load_sim_episodes
from ea_nav_core.train.config import TrainConfig

TIMING = SampleTiming(history=4, horizon=8, frame_stride=2, horizon_stride=2, dt_s=0.1)
STRIDE = 6


@pytest.fixture(scope='module')
def folders(tmp_path_factory):
    """Three small folders of simulator episodes (gap and curb worlds: boxes near the path)."""
    from ea_nav_core.sim.episodes import generate_episodes

    root = tmp_path_factory.mktemp('label_cache')
    for name, n, seed in (('a', 2, 11), ('b', 1, 12), ('c', 1, 13)):
        generate_episodes(
            root / name, n, kinds=('gap', 'curb'), categories=('go2',), seed=seed, progress=False
        )
    return root


def _copy(folders: Path, tmp_path: Path, names) -> list[Path]:
    out = []
    for name in names:
        dst = tmp_path / name
        shutil.copytree(folders / name, dst, ignore=shutil.ignore_patterns('risk_labels_*'))
        out.append(dst)
    return out


def _records(dirs):
    records, _ = load_sim_episodes([str(d) for d in dirs])
    return records


def _cfg(dirs, out_dir) -> TrainConfig:
    return TrainConfig(
        data=[str(d) for d in dirs],
        out_dir=str(out_dir),
        stage='finetune',
        exact_labels=True,
        label_stride=STRIDE,
        seed=7,
        progress=False,
    )


def _same(a, b) -> None:
    for name in ('rec', 'step', 'is_gt', 'waypoints', 'distances', 'feasible'):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)
    assert a.sources == b.sources


def test_per_folder_caches_give_the_labels_of_one_pass_over_the_whole_list(folders, tmp_path):
    dirs = _copy(folders, tmp_path, ('a', 'b'))
    records = _records(dirs)
    assert [(g.start, g.stop) for g in label_groups(records)] == [(0, 2), (2, 3)]
    cfg = _cfg(dirs, tmp_path / 'run')
    merged = cached_risk_labels(cfg, records, TIMING, None, verbose=False)
    whole = build_exact_labels(
        records, TIMING, STRIDE, cfg.max_risk_per_frame, cfg.seed, progress=False
    )
    assert len(merged) > 0 and merged.n_risk > 0
    assert set(merged.rec.tolist()) == {0, 1, 2}
    _same(merged, whole)
    for d in dirs:  # one cache file in each folder, none where the run writes
        assert len(list(d.glob('risk_labels_group_*.npz'))) == 1
    assert not (tmp_path / 'run' / 'label_cache').exists()


def test_a_later_run_labels_only_the_folder_it_adds(folders, tmp_path, capsys):
    dirs = _copy(folders, tmp_path, ('a', 'b', 'c'))
    first = _cfg(dirs[:2], tmp_path / 'r1')
    cached_risk_labels(first, _records(dirs[:2]), TIMING, None)
    kept = {p: p.stat().st_mtime_ns for d in dirs[:2] for p in d.glob('risk_labels_group_*')}
    capsys.readouterr()
    records = _records(dirs)
    labels = cached_risk_labels(_cfg(dirs, tmp_path / 'r2'), records, TIMING, None)
    assert '2 of 3 data folders from their caches, 1 labelled' in capsys.readouterr().out
    assert {p: p.stat().st_mtime_ns for p in kept} == kept  # not written again
    assert len(list(dirs[2].glob('risk_labels_group_*.npz'))) == 1
    whole = build_exact_labels(records, TIMING, STRIDE, 4, 7, progress=False)
    _same(labels, whole)


def test_a_copied_folder_keeps_its_cache_and_a_moved_place_or_changed_record_does_not(
    folders, tmp_path
):
    (a,) = _copy(folders, tmp_path, ('a',))
    cached_risk_labels(_cfg([a], tmp_path / 'r1'), _records([a]), TIMING, None, verbose=False)
    twin = tmp_path / 'twin'
    shutil.copytree(a, twin)  # episodes and cache together, another path
    records = _records([twin])
    g = label_groups(records)[0]
    fields = {'stride': STRIDE, 'seed': 7, 'max_risk': 4, 'h': 8, 'hs': 2, 'exact': True}
    path = group_cache_path(records, g, fields, tmp_path / 'fallback')
    assert path.exists() and path.parent == twin
    # the same folder listed after another one: its records' seeds differ, so another file
    (b,) = _copy(folders, tmp_path, ('b',))
    later = _records([b, twin])
    g_later = label_groups(later)[1]
    assert g_later.start == 1
    assert group_cache_path(later, g_later, fields, tmp_path / 'fallback') != path
    # a record whose boxes changed has another digest
    changed = _records([twin])[0]
    before = record_digest(changed)
    changed.obstacles = changed.obstacles.copy()
    changed.obstacles[0, 0] += 0.01
    assert record_digest(changed) != before


def test_records_of_bags_keep_their_cache_under_the_run_not_beside_the_bags(folders, tmp_path):
    (a,) = _copy(folders, tmp_path, ('a',))
    records = _records([a])
    bags = tmp_path / 'bags'
    bags.mkdir()
    for i, rec in enumerate(records):  # bag records name their bag
        rec.source = str(bags / f'drive_{i}.mcap')
    fields = {'stride': STRIDE, 'seed': 7}
    g = label_groups(records)[0]
    assert group_cache_path(records, g, fields, tmp_path / 'run' / 'label_cache').parent == (
        tmp_path / 'run' / 'label_cache'
    )
    labels = cached_risk_labels(_cfg([a], tmp_path / 'run'), records, TIMING, None, verbose=False)
    assert len(labels) > 0
    assert len(list((tmp_path / 'run' / 'label_cache').glob('risk_labels_group_*.npz'))) == 1
    assert not list(bags.iterdir())
