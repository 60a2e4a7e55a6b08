"""ea-nav-replay on bags that are not ours: a Nav2-style bag without a camera (types rclpy here
lacks), camera topics under other names with the role flags and a custom type beside them, a
ROS 1 bag, and inputs or outputs that are refused before anything runs. Domain 46."""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np
import pytest
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ea_nav_ros.replay import GOLDEN_TOLERANCE, main
from msg_adapters import builders
from msg_adapters.bag_ros1 import convert_message
from msg_adapters.bags import BagWriter, jazzy_typestore, open_bag

pytestmark = pytest.mark.ros
ROOT = Path(__file__).resolve().parents[1]
CORRIDOR = ROOT / 'bags' / 'synthetic_corridor'
GOLDEN = json.loads((ROOT / 'tests' / 'golden' / 'synthetic_corridor.json').read_text())
PARAMS = str(ROOT / GOLDEN['params_file'])
RENAMED = {
    'camera/color/image_raw': '/oakd/rgb/image_raw',
    'camera/depth/image_rect_raw': '/oakd/stereo/depth',
    'camera/color/camera_info': '/oakd/rgb/camera_info',
    'odom': '/robot/odom',
    'goal_pose': '/goal_pose',
}


@pytest.fixture(autouse=True)
def _domain(monkeypatch):
    monkeypatch.setenv('ROS_DOMAIN_ID', '46')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')


def _blob_store():
    ts = jazzy_typestore()
    ts.register(get_types_from_msg('uint32 count\nstring label', 'acme_msgs/msg/Blob'))
    return ts


def _commands(out: Path):
    from geometry_msgs.msg import Twist
    from rclpy.serialization import deserialize_message

    with open_bag(out, ['cmd_vel']) as bag:
        return [(s, deserialize_message(d, Twist)) for _, _, s, d in bag.iter_raw()]


def _assert_matches_golden(out: Path):
    got = _commands(out)
    assert len(got) == GOLDEN['ticks']
    for (stamp, twist), (want_ns, v, w) in zip(got, GOLDEN['commands'], strict=True):
        assert stamp == want_ns
        assert twist.linear.x == pytest.approx(v, abs=GOLDEN_TOLERANCE)
        assert twist.angular.z == pytest.approx(w, abs=GOLDEN_TOLERANCE)


def test_nav2_style_bag_without_camera_reads_everything_and_publishes_zeros(tmp_path, capsys):
    ts = _blob_store()
    t0 = 1_700_000_000_000_000_000
    path = tmp_path / 'nav2'
    with BagWriter(path, typestore=ts) as writer:
        for k in range(40):  # 2 s: odom 20 Hz, tf 20 Hz, a custom type, a camera elsewhere
            stamp = t0 + k * 50_000_000
            writer.write(
                '/odom', stamp, builders.odometry(0.01 * k, 0, 0, 0.2, 0, stamp, types=ts)
            )
            tf = ts.types['tf2_msgs/msg/TFMessage'](transforms=[])
            writer.write('/tf', stamp + 1, tf)
            writer.write(
                '/acme/blob', stamp + 2, ts.types['acme_msgs/msg/Blob'](count=k, label='')
            )
            if k % 4 == 0:
                rgb = np.full((24, 32, 3), k, np.uint8)
                writer.write(
                    '/oakd/rgb/preview/image_raw',
                    stamp + 3,
                    builders.rgb_to_image(rgb, stamp, 'oakd', types=ts),
                )
    out = tmp_path / 'out'
    code = main([str(path), '--out', str(out), '--params-file', PARAMS])
    err = capsys.readouterr().err
    assert code == 4, err
    assert 'lacks these inputs' in err and 'camera/color/image_raw' in err
    assert 'camera/depth/image_rect_raw' in err and 'odom (' not in err
    assert '/oakd/rgb/preview/image_raw (sensor_msgs/msg/Image)' in err
    assert 'corrupt' not in err and 'damaged' not in err
    commands = _commands(out)
    assert 15 <= len(commands) <= 25  # one per 0.1 s tick over the bag's 2 s
    assert all(t.linear.x == 0.0 and t.angular.z == 0.0 for _, t in commands)


def _renamed_corridor(path: Path, ros1: bool = False) -> None:
    """The shipped corridor bag under other topic names, a custom-type topic beside them."""
    ts = _blob_store()
    with open_bag(CORRIDOR) as bag:
        items = [(RENAMED[t], s, m) for t, s, m in bag if t in RENAMED]
    if not ros1:
        with BagWriter(path, typestore=ts) as writer:
            for k, (topic, stamp, msg) in enumerate(items):
                writer.write(topic, stamp, msg)
                blob = ts.types['acme_msgs/msg/Blob'](count=k, label='x')
                writer.write('/acme/blob', stamp, blob)
        return
    noetic = get_typestore(Stores.ROS1_NOETIC)
    with Ros1Writer(path) as writer:
        conns = {}
        for topic, stamp, msg in items:
            ros1 = convert_message(msg, noetic)
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=noetic)
            writer.write(conns[topic], stamp, noetic.serialize_ros1(ros1, msg.__msgtype__))


def test_role_flags_map_renamed_topics_and_a_custom_type_does_not_matter(tmp_path, capsys):
    bag = tmp_path / 'renamed'
    _renamed_corridor(bag)
    topics_yaml = tmp_path / 'topics.yaml'
    topics_yaml.write_text('topics:\n  info: /oakd/rgb/camera_info\n  goal: /goal_pose\n')
    out = tmp_path / 'out'
    args = [str(bag), '--out', str(out), '--params', PARAMS, '--rgb-topic', '/oakd/rgb/image_raw']
    args += ['--depth-topic', 'oakd/stereo/depth', '--topic', 'odom=/robot/odom']
    args += ['--topics-yaml', str(topics_yaml)]
    code = main(args)
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert 'lacks' not in captured.err
    _assert_matches_golden(out)


def test_ros1_bag_replays_like_the_rosbag2_one(tmp_path, capsys):
    bag = tmp_path / 'corridor.bag'
    _renamed_corridor(bag, ros1=True)
    out = tmp_path / 'out'
    args = [str(bag), '--out', str(out), '--params', PARAMS]
    for role, ours in zip(('rgb', 'depth', 'info', 'odom', 'goal'), RENAMED, strict=True):
        args += [f'--{role}-topic', RENAMED[ours]]
    code = main(args)
    assert code == 0, capsys.readouterr().err
    _assert_matches_golden(out)


def test_refused_before_anything_runs(tmp_path, capsys):
    blocker = tmp_path / 'a_file'
    blocker.write_text('x')
    start = time.monotonic()
    assert main([str(CORRIDOR), '--out', str(blocker / 'sub' / 'out')]) == 3
    assert time.monotonic() - start < 5.0  # no node was started, no bag replayed
    assert 'is not a directory' in capsys.readouterr().err
    (tmp_path / 'empty').mkdir()
    assert main([str(tmp_path / 'empty'), '--out', str(tmp_path / 'o1')]) == 3
    err = capsys.readouterr().err
    assert 'empty directory' in err and 'corrupt' not in err
    assert main([str(CORRIDOR), '--out', str(tmp_path / 'o2'), '--topic', 'lidar=/scan']) == 3
    assert "unknown role 'lidar'" in capsys.readouterr().err
