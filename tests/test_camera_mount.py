"""The trained camera mount (issue 11, item 2): recorded in the checkpoint by training, read by
the node's mount check in preference to the robot profile; the mount from parameters when no
TF gives one. The last test runs the real node over Fast DDS (domain 63)."""

from __future__ import annotations

import math
import time
from types import SimpleNamespace

import pytest
from rclpy.parameter import Parameter
from test_node_support import make_untrained_checkpoint, ros_session, wait_for

from ea_nav_core.embodiment import robot_profile
from ea_nav_core.model.checkpoint import load_checkpoint, read_metadata, save_checkpoint
from ea_nav_core.train.config import TrainConfig
from ea_nav_core.train.loop import _write_outputs, camera_mount_metadata
from ea_nav_ros.tf import MountCheck, trained_mount

DOMAIN = 63


def _record(height, pitch_deg, forward):
    return SimpleNamespace(
        camera_height_m=height, camera_pitch_rad=math.radians(pitch_deg), camera_forward_m=forward
    )


def test_training_writes_the_mount_of_its_records_into_the_checkpoint(tmp_path):
    data = SimpleNamespace(
        records=[_record(0.17, 7.0, 0.07), _record(0.20, 10.0, 0.07), _record(0.33, 13.0, 0.10)]
    )
    meta = camera_mount_metadata(data)
    assert meta == {
        'camera_height_m': '0.2000',
        'camera_pitch_deg': '10.000',
        'camera_forward_m': '0.0700',
        'camera_height_range_m': '0.1700,0.3300',
        'camera_pitch_range_deg': '7.000,13.000',
    }
    assert camera_mount_metadata(SimpleNamespace(records=[])) == {}
    # the deployable checkpoint the training loop writes carries it
    model = load_checkpoint(make_untrained_checkpoint(tmp_path / 'init'))
    cfg = TrainConfig(steps=3, out_dir=str(tmp_path / 'run'), data=[str(tmp_path / 'episodes')])
    _write_outputs(cfg, tmp_path, model, model.cfg, 3, {'steps_done': 3}, meta)
    written = read_metadata(tmp_path / 'model.safetensors')
    assert {k: written[k] for k in meta} == meta
    assert written['train_steps'] == '3'


def test_the_checkpoints_mount_wins_over_the_profile_and_ranges_widen_it():
    profile = robot_profile('turtlebot3_burger')  # 0.17 m, 10 deg
    assert trained_mount({}, profile)['source'] == 'the robot profile'
    assert trained_mount({'camera_height_m': 'nan', 'camera_pitch_deg': '3'}, profile) == {
        'expected_height_m': profile.camera_height,
        'expected_pitch_deg': profile.camera_pitch_deg,
        'source': 'the robot profile',
    }
    meta = {
        'camera_height_m': '0.30',
        'camera_pitch_deg': '15',
        'camera_height_range_m': '0.25,0.45',
        'camera_pitch_range_deg': '12,18',
    }
    kwargs = trained_mount(meta, profile)
    assert kwargs['source'] == 'the checkpoint' and kwargs['expected_height_m'] == 0.30
    check = MountCheck(**kwargs)
    # parameters, no TF: 0.48 m is inside 0.25-0.45 m widened by 5 cm; 0.17 m (the profile) is not
    line = check.check(None, 'base_link', 'camera', fallback=(0.48, 16.0, 0.1))
    assert line is not None and 'matches' in line and 'parameters camera_height' in line
    line = check.check(None, 'base_link', 'camera', fallback=(0.17, 10.0, 0.1))
    assert line is not None and 'differs' in line and 'from the checkpoint' in line
    assert check.differs and check.measured == (0.17, 10.0)
    single = MountCheck(
        **trained_mount({'camera_height_m': '0.3', 'camera_pitch_deg': '15'}, profile)
    )
    assert 'differs' in single.check(None, 'b', 'c', fallback=(0.40, 15.0, 0.0))
    assert MountCheck(0.17, 10.0).check(None, 'b', 'c') is None  # neither TF nor parameters


def test_the_node_checks_the_parameter_mount_against_the_checkpoints(tmp_path, capfd):
    from ea_nav_ros.node import EANavNode

    path = make_untrained_checkpoint(tmp_path)
    meta = {k: v for k, v in read_metadata(path).items() if k not in ('format', 'ea_nav_config')}
    meta.update(camera_height_m='0.3300', camera_pitch_deg='10.000')
    save_checkpoint(load_checkpoint(path), path, meta)
    params = {
        'checkpoint': path,
        'use_tf': False,
        'camera_height': 0.17,  # the burger profile's: a profile-based check would match
        'camera_pitch_deg': 10.0,
        'camera_forward': 0.07,
    }
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(
            context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
        )
        executor.add_node(node)
        start()
        assert wait_for(lambda: node._mount.measured is not None, 5.0), 'no mount check ran'
        time.sleep(0.1)
        assert node._mount.differs and node._mount.measured == pytest.approx((0.17, 10.0))
    log = capfd.readouterr().err
    assert 'camera mount differs' in log and 'parameters camera_height' in log, log[-2000:]
    assert 'trained with 0.330 m, 10.0 deg, from the checkpoint' in log
