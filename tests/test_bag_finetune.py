"""Fine-tuning from bags that are not ours: a ROS 1 bag in a public layout (ea_nav_core.bagtools),
topics from the layout, the camera mount from /tf_static, a custom body, memory-mapped frames,
the dry run, a few training steps, and the result loaded by the node in a replay. Domain 47."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ea_nav_core.bagtools.layouts import layout
from ea_nav_core.bagtools.ros1_layout_bag import write_layout_bag
from ea_nav_core.cli import main as ea_nav
from ea_nav_core.data.bag_stream import BagSource, plan_bag, stream_bag_record

BODY = '0.5,0.4,0.45,0.03'


@pytest.fixture(scope='module')
def layout_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('ros1') / 'run.bag'
    write_layout_bag(path, 'realsense_ros1', seconds=3.0)
    return path


def test_record_streams_with_mount_from_tf_static_and_a_custom_body(layout_bag, tmp_path):
    chosen = layout('realsense_ros1')
    source = BagSource(str(layout_bag), BODY, chosen['topics'], 'tf')
    plan = plan_bag(source)
    assert plan.kind == 'ros1' and not plan.problems and plan.usable_frames == 30
    assert plan.rates_hz['/odom'] == pytest.approx(30.0)
    rec = stream_bag_record(source, tmp_path / 'cache', image_size=32)
    assert isinstance(rec.rgb, np.memmap) or isinstance(rec.rgb.base, np.memmap)
    assert rec.rgb.shape == (30, 32, 32, 3) and rec.depth.shape == (30, 32, 32)
    assert rec.embodiment.tolist() == pytest.approx([0.5, 0.4, 0.45, 0.03])
    assert (rec.camera_height_m, rec.camera_forward_m) == pytest.approx((0.3, 0.1))
    assert rec.camera_pitch_rad == pytest.approx(0.0, abs=1e-9)
    assert rec.intrinsics[0, 0] == pytest.approx(120.0 * 32 / 160)
    # the box face 3.0 m ahead of the camera at x = 0.1 m, seen at the first frame's centre
    assert float(rec.depth[0, 16, 16]) == pytest.approx(3.2 - 0.2 - 0.1, abs=0.02)
    assert rec.pose[-1, 0] == pytest.approx(0.2 * 2.9, abs=0.01)  # 0.2 m/s
    again = stream_bag_record(source, tmp_path / 'cache', image_size=32)  # from the cache
    assert np.array_equal(np.asarray(again.rgb), np.asarray(rec.rgb))


def test_mount_flag_overrides_tf_and_missing_roles_are_named(layout_bag, tmp_path):
    topics = layout('realsense_ros1')['topics']
    rec = stream_bag_record(
        BagSource(str(layout_bag), BODY, topics, '0.42,10,0.05'), tmp_path, image_size=32
    )
    assert rec.camera_height_m == pytest.approx(0.42)
    assert rec.camera_pitch_rad == pytest.approx(math.radians(10))
    # the node's own names: RGB matches (a leading '/' is ignored), the aligned depth does not
    plan = plan_bag(BagSource(str(layout_bag), BODY, {'info': '/nope'}, 'tf'))
    assert not any('no RGB topic' in p for p in plan.problems)
    assert any('no depth topic' in p for p in plan.problems)
    assert "info: topic '/nope' is not in the bag" in plan.problems
    with pytest.raises(ValueError, match='no depth topic'):
        stream_bag_record(BagSource(str(layout_bag), BODY, {}, 'tf'), tmp_path)


def test_dry_run_then_train_then_the_node_loads_it(layout_bag, tmp_path, capsys, monkeypatch):
    common = ['--bags', str(layout_bag), '--bag-layout', 'realsense_ros1']
    common += ['--bag-embodiment', BODY]
    assert ea_nav(['bag-info', str(layout_bag), '--bag-layout', 'realsense_ros1']) == 0
    assert 'usable frames at the training grid: 30' in capsys.readouterr().out
    out = tmp_path / 'run'
    args = ['train', '--stage', 'pretrain', '--out-dir', str(out), *common]
    assert ea_nav([*args, '--dry-run']) == 0
    assert not out.exists()
    assert ea_nav([*args, '--steps', '2', '--batch-size', '4', '--no-progress']) == 0
    checkpoint = out / 'model.safetensors'
    assert checkpoint.is_file() and any((out / 'bag_cache').iterdir())

    monkeypatch.setenv('ROS_DOMAIN_ID', '47')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from ea_nav_ros.replay import replay

    root = Path(__file__).resolve().parents[1]
    result = replay(
        layout_bag,
        tmp_path / 'replayed',
        params_file=str(root / 'config' / 'turtlebot3_burger.yaml'),
        ros_args=['-p', f'checkpoint:={checkpoint}'],
        topic_map=layout('realsense_ros1')['topics'],
    )
    assert not result.missing_inputs and result.damage is None
    assert result.ticks >= 25 and len(result.commands) == result.ticks
