"""Episode files: keys and shapes, determinism per (seed, index), resume, CLI; catalogue."""

import math

import numpy as np
import pytest

from ea_nav_core.embodiment import ROBOT_PROFILES
from ea_nav_core.sim.catalogue import (
    CATEGORIES,
    body_sizes,
    sample_body,
    square_sizes,
)
from ea_nav_core.sim.episodes import generate_episodes, main

KW = dict(
    kinds=('gap', 'easy'),
    categories=('go2', 'dog'),
    seed=7,
    image_size=32,
    max_steps=25,
    progress=False,
)


def test_episode_files_have_the_documented_keys(tmp_path):
    paths = generate_episodes(tmp_path / 'a', 2, **KW)
    assert [p.name for p in paths] == ['episode_00000.npz', 'episode_00001.npz']
    assert not list((tmp_path / 'a').glob('*.tmp'))
    with np.load(paths[0], allow_pickle=False) as ep:
        T = len(ep['pose'])
        assert 2 <= T <= 26
        assert ep['rgb'].shape == (T, 32, 32, 3) and ep['rgb'].dtype == np.uint8
        assert ep['depth'].shape == (T, 32, 32) and ep['depth'].dtype == np.float16
        assert ep['pose'].dtype == np.float32 and ep['action'].shape == (T, 2)
        assert ep['goal_odom'].shape == (2,) and ep['embodiment'].shape == (4,)
        assert ep['intrinsics'].shape == (3, 3)
        assert float(ep['dt']) == pytest.approx(0.1)
        assert str(ep['world_kind']) in ('gap', 'easy')
        assert str(ep['category']) in ('go2', 'dog')
        assert ep['obstacles'].ndim == 2 and ep['obstacles'].shape[1] == 8
        assert ep['success'].dtype == np.bool_ and ep['collided'].dtype == np.bool_
        assert 0.0 < float(ep['camera_pitch_rad']) < math.radians(20.0)
        finite = np.isfinite(ep['depth'])
        assert finite.mean() > 0.5 and np.nanmax(ep['depth']) <= 10.0
        # the first pose is the world's start (odom = world at the start)
        np.testing.assert_allclose(ep['pose'][0], ep['true_pose'][0])
        # 25 steps are too few to arrive: a cut-off episode is no success
        assert not bool(ep['success'])


def test_generation_is_deterministic_and_resumes(tmp_path):
    a = generate_episodes(tmp_path / 'a', 2, **KW)
    b_dir = tmp_path / 'b'
    b_dir.mkdir()
    keep = b_dir / 'episode_00000.npz'
    keep.write_bytes(b'already here')  # a finished episode from an earlier run
    b = generate_episodes(b_dir, 2, **KW)
    assert keep.read_bytes() == b'already here'  # skipped, not rewritten
    with np.load(a[1]) as x, np.load(b[1]) as y:
        assert set(x.files) == set(y.files)
        for k in x.files:
            np.testing.assert_array_equal(x[k], y[k], err_msg=k)


def test_two_workers_write_the_same_files(tmp_path):
    one = generate_episodes(tmp_path / 'one', 2, **KW)
    two = generate_episodes(tmp_path / 'two', 2, workers=2, **KW)
    assert len(one) == len(two) == 2, (one, two)  # an empty result must not pass
    for a, b in zip(one, two, strict=True):
        with np.load(a) as x, np.load(b) as y:
            np.testing.assert_array_equal(x['rgb'], y['rgb'])
            np.testing.assert_array_equal(x['action'], y['action'])


def test_cli_writes_episodes(tmp_path, capsys):
    rc = main(
        [
            str(tmp_path / 'cli'),
            '--n',
            '1',
            '--kinds',
            'curb',
            '--categories',
            'cat',
            '--image-size',
            '16',
            '--max-steps',
            '5',
            '--seed',
            '1',
        ]
    )
    assert rc == 0
    with np.load(tmp_path / 'cli' / 'episode_00000.npz') as ep:
        assert ep['rgb'].shape[1:] == (16, 16, 3) and str(ep['world_kind']) == 'curb'


def test_bad_arguments_name_the_field(tmp_path):
    with pytest.raises(ValueError, match='kinds'):
        generate_episodes(tmp_path, 1, kinds=('moon',), progress=False)
    with pytest.raises(ValueError, match='categories'):
        generate_episodes(tmp_path, 1, categories=('horse',), progress=False)


def test_catalogue_categories_and_evaluation_sizes():
    assert len(CATEGORIES) >= 8
    for name in (
        'person',
        'wheelchair',
        'cat',
        'dog',
        'delivery_robot',
        'turtlebot3_burger',
        'turtlebot4',
        'go2',
    ):
        assert name in CATEGORIES
        a = sample_body(name, np.random.default_rng(1))
        b = sample_body(name, np.random.default_rng(1))
        assert a == b
        e = a.embodiment
        assert 0 <= e.max_traversable_height < e.height and 0 < a.camera_height < e.height
    person = sample_body('person', np.random.default_rng(0)).embodiment
    cat = sample_body('cat', np.random.default_rng(0)).embodiment
    assert person.height > 4 * cat.height
    sizes = body_sizes('go2')
    go2 = ROBOT_PROFILES['go2'].embodiment
    assert sizes['Body++'].embodiment.length == pytest.approx(2 * go2.length)
    assert sizes['Body+'].embodiment.width == pytest.approx(1.5 * go2.width)
    assert sizes['Body+'].embodiment.height == go2.height
    sq = square_sizes()
    assert [round(p.embodiment.width, 3) for p in sq.values()] == [0.2, 0.3, 0.4, 0.5, 0.6]
    assert list(sq) == ['S', 'S+', 'M', 'M+', 'L']
