"""End to end (issue 12, item 4): record the simulated robot with a body and camera mount of its
own, fine-tune a few steps on that bag with the mount taken from its /tf_static, and load the
result in the node. Domain 57.

The bag is recorded by ``ea_nav_ros.recorder``: the sim bridge's rig, built from the bridge's own
parameters (``sim_bridge_params.rig_config``; ``body_scale`` and ``embodiment.height`` changed,
a small camera image), driven in-process by the expert, with /tf and /tf_static as the bridge
publishes them with ``publish_tf``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from ea_nav_core.cli import main as ea_nav
from ea_nav_core.data.bag_dataset import load_bag_record
from ea_nav_core.data.bag_stream import BagSource, plan_bag, stream_bag_record
from ea_nav_ros.recorder import record_episode
from ea_nav_ros.sim_bridge_params import bridge_parameters, rig_config
from msg_adapters.bags import open_bag

ROOT = Path(__file__).resolve().parents[1]
CHECKPOINT = ROOT / 'ea_nav_core' / 'checkpoints' / 'ea_nav_tiny.safetensors'


@pytest.fixture(scope='module')
def sim_bag(tmp_path_factory):
    values = {name: default for name, (default, _) in bridge_parameters('turtlebot4').items()}
    values |= {'robot': 'turtlebot4', 'world': 'gap', 'seed': 0, 'body_scale': 1.4}
    values |= {'embodiment.height': 0.3, 'image_width': 32, 'image_height': 24}
    values |= {'camera_rate_hz': 15, 'odom_rate_hz': 30, 'hfov_deg': 80.0}
    config = rig_config(values)
    out = tmp_path_factory.mktemp('sim') / 'tb4_custom'
    record_episode(out, config, 3.0, start_after_s=1.0)
    return out, config.profile()


def test_the_bag_carries_the_custom_mount_in_tf_static(sim_bag):
    bag, profile = sim_bag
    assert profile.embodiment.length == pytest.approx(0.342 * 1.4)
    assert profile.camera_height == pytest.approx(0.95 * 0.3)  # capped: not the preset's 0.33
    with open_bag(bag) as reader:
        assert reader.message_counts['/tf_static'] == 1
        assert reader.message_counts['/tf'] == reader.message_counts['odom'] == 91
        assert reader.ros_distro == 'jazzy'


def test_fine_tune_on_the_sim_bag_with_the_mount_from_tf_then_the_node_loads_it(
    sim_bag, tmp_path, monkeypatch
):
    bag, profile = sim_bag
    body = ','.join(f'{v:.4f}' for v in profile.embodiment.as_vector())
    source = BagSource(str(bag), body, {}, 'tf')
    plan = plan_bag(source)
    assert not plan.problems and plan.roles['tf_static'] == '/tf_static'
    assert plan.usable_frames == 31  # 3 s on the 0.1 s grid
    rec = stream_bag_record(source, tmp_path / 'cache', image_size=32)
    # the mount the simulator used, recovered from /tf_static (base_link -> optical frame)
    assert rec.camera_height_m == pytest.approx(profile.camera_height, abs=1e-6)
    assert rec.camera_pitch_rad == pytest.approx(math.radians(profile.camera_pitch_deg))
    assert rec.camera_forward_m == pytest.approx(profile.embodiment.length / 2.0, abs=1e-6)
    assert rec.embodiment.tolist() == pytest.approx(profile.embodiment.as_vector().tolist())
    travelled = np.hypot(*np.diff(rec.pose[:, :2], axis=0).T).sum()
    assert travelled > 0.2  # the expert drove
    # the in-memory loader is the streaming one: the same record
    same = load_bag_record(bag, body, image_size=32)
    assert np.array_equal(same.rgb, np.asarray(rec.rgb)) and np.allclose(same.pose, rec.pose)
    assert same.camera_height_m == rec.camera_height_m

    out = tmp_path / 'run'
    args = ['train', '--stage', 'finetune', '--init-from', str(CHECKPOINT)]
    args += ['--out-dir', str(out), '--bags', str(bag), '--bag-embodiment', body]
    args += ['--bag-mount', 'tf', '--steps', '2', '--batch-size', '4', '--no-progress']
    assert ea_nav(args) == 0
    checkpoint = out / 'model.safetensors'
    assert checkpoint.is_file()

    monkeypatch.setenv('ROS_DOMAIN_ID', '57')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from ea_nav_ros.replay import replay

    result = replay(
        bag,
        tmp_path / 'replayed',
        params_file=str(ROOT / 'config' / 'turtlebot4.yaml'),
        ros_args=['-p', f'checkpoint:={checkpoint}'],
    )
    assert not result.missing_inputs and result.damage is None
    assert result.ticks >= 25 and len(result.commands) == result.ticks
    with open_bag(tmp_path / 'replayed') as replayed:
        assert replayed.ros_distro == 'jazzy'
        assert all(topic.startswith('/') for topic in replayed.topics)
        assert replayed.message_counts['cmd_vel'] >= result.ticks
