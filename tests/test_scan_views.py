"""Still views for the look-around (``train.scan_views``): the view as every history frame, the
expert's plan from rest as the label (fast along its path, slow facing away), resumable files."""

import math

import numpy as np
import pytest

from ea_nav_core.data.samples import SampleTiming, build_sample, poses_to_actions
from ea_nav_core.data.sim_dataset import load_sim_episodes
from ea_nav_core.data.training_set import TrainingSet
from ea_nav_core.frames import wrap_angle
from ea_nav_core.sim.episodes import episode_spec, spec_world
from ea_nav_core.sim.expert import PathPlanner
from ea_nav_core.train.scan_views import generate_scan_views, scan_view_arrays, view_headings

TIMING = SampleTiming.from_intervals(4, 8, 0.2, 0.2, 0.1)


def _mean_speed(data) -> float:
    """m/s over the label's horizon, computed here from the poses (not by ``label_score``)."""
    chain = np.concatenate([data['pose'][:1], data['label_poses'][0]], 0)
    return float(poses_to_actions(chain, 0.2)[:, 0].mean())


def test_view_headings_cover_the_circle_evenly():
    yaws = view_headings(12, np.random.default_rng(0))
    assert yaws.shape == (12,) and np.all((yaws >= -math.pi) & (yaws < math.pi))
    gaps = np.sort(wrap_angle(np.diff(np.sort(yaws), append=np.sort(yaws)[0] + 2 * math.pi)))
    np.testing.assert_allclose(gaps, 2 * math.pi / 12, atol=1e-9)
    with pytest.raises(ValueError, match='at least one heading'):
        view_headings(0, np.random.default_rng(0))


def test_a_view_facing_the_experts_path_is_labelled_faster_than_one_facing_away():
    spec = episode_spec(4, 0, ('gap',), ('turtlebot4',))
    world = spec_world(spec)
    path = PathPlanner(world, spec.body.embodiment).path_from(world.start[:2])
    ahead = path[min(len(path) - 1, 10)] - np.asarray(world.start[:2])
    along = math.atan2(ahead[1], ahead[0])
    views = scan_view_arrays(spec, [along, along + math.pi], 32, seed=0)
    facing, away = views
    assert facing is not None and away is not None
    limit = spec.body.max_linear_speed
    assert _mean_speed(facing) > 0.5 * limit
    assert _mean_speed(away) < 0.15 * limit
    # the label starts at rest at the view's pose: its first waypoint is close to it
    step = np.hypot(*(facing['label_poses'][0, 0, :2] - facing['pose'][0, :2]))
    assert step < limit * 0.2 + 1e-6
    # each heading is its own frame
    assert not np.array_equal(facing['rgb'][0], away['rgb'][0])


def test_generated_views_train_on_one_repeated_frame_and_resume(tmp_path):
    out = tmp_path / 'views'
    counts = generate_scan_views(
        out, 2, ('gap', 'curb'), ('go2',), seed=1, headings=3, weight=2, image_size=32,
        workers=1, progress=False,
    )  # fmt: skip
    # a path from the start does not depend on the heading, and episode_spec draws worlds with one
    assert counts == {'worlds': 2, 'new_worlds': 2, 'views': 6, 'no_path': 0}
    files = sorted(out.glob('episode_*.npz'))
    assert len(files) == counts['views'] > 0
    records, kept = load_sim_episodes([out])
    assert kept['kept'] == len(files)
    rec = records[0]
    assert rec.length == 3 and rec.label_poses is not None  # weight 2: three rows
    sample = build_sample(rec, 1, TIMING, np.random.default_rng(0), hindsight_prob=0.5)
    frames = sample['rgb']
    assert all(np.array_equal(frames[0], f) for f in frames[1:])  # the view, k times
    np.testing.assert_allclose(sample['goal'], build_sample(rec, 0, TIMING, None, 0.0)['goal'])
    assert len(TrainingSet(records, TIMING).index) == 2 * len(records)  # weight samples each
    before = {f: f.stat().st_mtime_ns for f in files}
    again = generate_scan_views(
        out, 2, ('gap', 'curb'), ('go2',), seed=1, headings=3, weight=2, image_size=32,
        workers=1, progress=False,
    )  # fmt: skip
    assert again['new_worlds'] == 0 and again['views'] == 0
    assert {f: f.stat().st_mtime_ns for f in files} == before
    files[0].unlink()  # a world killed half-way is made again
    assert generate_scan_views(
        out, 2, ('gap', 'curb'), ('go2',), seed=1, headings=3, weight=2, image_size=32,
        workers=1, progress=False,
    )['new_worlds'] == 1  # fmt: skip


def test_scan_views_refuse_a_weight_below_one(tmp_path):
    with pytest.raises(ValueError, match='weight must be >= 1'):
        generate_scan_views(tmp_path, 1, ('gap',), ('go2',), seed=0, weight=0, progress=False)
