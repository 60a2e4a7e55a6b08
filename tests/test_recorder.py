"""The sim recorder's bags, and the committed sim bags, read back with msg_adapters.bags,
rosbags' AnyReader and the mcap library: topics, types, encodings, rates, contents."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader

from ea_nav_ros.recorder import RECORDED_QOS, main, record_episode
from ea_nav_ros.sim_rig import RigConfig
from msg_adapters import camera_info_to_intrinsics, image_to_depth, image_to_rgb
from msg_adapters.bags import BAG_EPOCH_NS, jazzy_typestore, open_bag

ROOT = Path(__file__).resolve().parents[1]
# the committed bags were recorded before names were stored absolute (they stay as they are)
SHIPPED_TYPES = {
    'camera/color/image_raw': 'sensor_msgs/msg/Image',
    'camera/depth/image_rect_raw': 'sensor_msgs/msg/Image',
    'camera/color/camera_info': 'sensor_msgs/msg/CameraInfo',
    'odom': 'nav_msgs/msg/Odometry',
    'goal_pose': 'geometry_msgs/msg/PoseStamped',
    'cmd_vel': 'geometry_msgs/msg/Twist',
}
# what the recorder writes now: absolute names, plus the sim bridge's /tf and /tf_static
TYPES = {
    **{f'/{topic}': msgtype for topic, msgtype in SHIPPED_TYPES.items()},
    '/tf': 'tf2_msgs/msg/TFMessage',
    '/tf_static': 'tf2_msgs/msg/TFMessage',
}
# committed bag -> (camera Hz, odom Hz, seconds)
COMMITTED = {
    'sim_turtlebot4_gap': (15, 20, 8.0),
    'sim_go2_curb': (30, 50, 6.0),
    'sim_turtlebot4_indoor': (15, 20, 6.0),
}


def _mcap_file(bag: Path) -> Path:
    (file,) = bag.glob('*.mcap')
    return file


def _stamps(bag: Path, topic: str) -> np.ndarray:
    with open_bag(bag, [topic]) as reader:
        return np.array([stamp for _, stamp, _ in reader], dtype=np.int64)


@pytest.fixture(scope='module')
def recorded(tmp_path_factory) -> tuple[Path, object, RigConfig]:
    out = tmp_path_factory.mktemp('rec') / 'tb4_gap'
    config = RigConfig(
        world='gap',
        seed=0,
        robot='turtlebot4',
        image_width=32,
        image_height=24,
        camera_rate_hz=15,
        odom_rate_hz=20,
    )
    return out, record_episode(out, config, 2.0), config


def test_recorder_bag_topics_counts_and_rates(recorded):
    out, rec, _ = recorded
    # 2 s inclusive of both ends: 15 Hz -> 31 frames, 20 Hz -> 41 odometry, 10 Hz -> 21 cmd_vel
    assert rec.counts == {
        '/goal_pose': 1,
        '/tf_static': 1,
        '/cmd_vel': 21,
        '/camera/color/image_raw': 31,
        '/camera/depth/image_rect_raw': 31,
        '/camera/color/camera_info': 31,
        '/odom': 41,
        '/tf': 41,
    }
    assert rec.seconds == pytest.approx(2.0) and rec.size_bytes < 3_000_000
    with open_bag(out) as reader:
        assert reader.topics == TYPES
        assert reader.start_ns == BAG_EPOCH_NS
        assert reader.end_ns == BAG_EPOCH_NS + 2_000_000_000
    camera = _stamps(out, 'camera/color/image_raw')
    odom = _stamps(out, 'odom')
    assert np.array_equal(np.diff(camera) // 1000, np.full(30, 66_666))  # 1/15 s, exact grid
    assert np.array_equal(np.diff(odom), np.full(40, 50_000_000))  # 1/20 s


def test_recorder_messages_decode_and_header_stamps_equal_log_times(recorded):
    out, _, config = recorded
    with open_bag(out) as reader:
        seen = {}
        for topic, stamp, msg in reader:
            if hasattr(msg, 'header'):
                header_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
                assert header_ns == stamp, topic
            seen.setdefault(topic, msg)
    rgb = image_to_rgb(seen['/camera/color/image_raw'])
    depth = image_to_depth(seen['/camera/depth/image_rect_raw'])
    assert rgb.shape == (24, 32, 3) and depth.shape == (24, 32)
    assert seen['/camera/depth/image_rect_raw'].encoding == '16UC1'
    assert seen['/camera/color/image_raw'].encoding == 'rgb8'
    assert np.nanmin(depth) > 0.05 and np.nanmax(depth) <= 10.0
    K = camera_info_to_intrinsics(seen['/camera/color/camera_info'])
    assert K[0, 0] == pytest.approx(16.0 / np.tan(np.radians(config.hfov_deg / 2)))
    odom = seen['/odom']
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    assert seen['/goal_pose'].header.frame_id == 'odom'


def test_recorder_bag_reads_with_anyreader_and_mcap(recorded):
    out, rec, _ = recorded
    store = jazzy_typestore()
    with AnyReader([out], default_typestore=store) as reader:
        assert {c.topic: c.msgtype for c in reader.connections} == TYPES
        odom = [c for c in reader.connections if c.topic == '/odom']
        xs = [
            reader.deserialize(raw, c.msgtype).pose.pose.position.x
            for c, _, raw in reader.messages(connections=odom)
        ]
        assert len(xs) == 41 and len(set(xs)) > 10  # the expert moved the robot
    with _mcap_file(out).open('rb') as f:
        mcap = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = mcap.get_summary()
        channels = {
            ch.topic: summary.schemas[ch.schema_id].name for ch in summary.channels.values()
        }
        assert channels == TYPES
        counts = {
            summary.channels[cid].topic: n
            for cid, n in summary.statistics.channel_message_counts.items()
        }
        assert counts == rec.counts
        _, channel, _, image = next(mcap.iter_decoded_messages(topics=['/camera/color/image_raw']))
        assert channel.message_encoding == 'cdr'
        assert (image.height, image.width, image.encoding) == (24, 32, 'rgb8')


def test_recorder_cli_refuses_an_unknown_world(tmp_path, capsys):
    assert main([str(tmp_path / 'x'), '--world', 'moon', '--seconds', '1']) == 2
    assert "world kind 'moon' is unknown" in capsys.readouterr().err
    assert not (tmp_path / 'x').exists()


@pytest.mark.parametrize('name', sorted(COMMITTED))
def test_committed_sim_bags_are_readable_with_their_rates(name):
    bag = ROOT / 'bags' / name
    camera_hz, odom_hz, seconds = COMMITTED[name]
    size = sum(f.stat().st_size for f in bag.iterdir())
    assert size < 3_000_000
    with open_bag(bag) as reader:
        assert reader.topics == SHIPPED_TYPES
        assert (reader.end_ns - reader.start_ns) * 1e-9 == pytest.approx(seconds)
        counts = reader.message_counts
    assert counts['camera/color/image_raw'] == round(seconds * camera_hz) + 1
    assert counts['odom'] == round(seconds * odom_hz) + 1
    assert counts['goal_pose'] == 1
    median_gap_s = np.median(np.diff(_stamps(bag, 'odom'))) * 1e-9
    assert median_gap_s == pytest.approx(1.0 / odom_hz)
    with open_bag(bag, ['camera/color/image_raw', 'camera/depth/image_rect_raw']) as reader:
        first = {}
        for topic, _, msg in reader:
            first.setdefault(topic, msg)
            if len(first) == 2:
                break
    assert image_to_rgb(first['camera/color/image_raw']).shape == (72, 96, 3)
    assert image_to_depth(first['camera/depth/image_rect_raw']).shape == (72, 96)
    with _mcap_file(bag).open('rb') as f:
        stats = make_reader(f).get_summary().statistics
        assert stats.message_count == sum(counts.values())


def test_recorder_tf_is_the_odometry_and_tf_static_the_simulated_mount(tmp_path):
    """A body of its own moves the camera: /tf_static must say where the simulator put it."""
    out = tmp_path / 'custom'
    body = (0.6, 0.45, 0.3, 0.02)  # L W H P_max: shorter than a TurtleBot 4's camera height
    config = RigConfig(
        world='gap', seed=0, robot='turtlebot4', embodiment=body, image_width=16,
        image_height=12, camera_rate_hz=10, odom_rate_hz=20,
    )  # fmt: skip
    record_episode(out, config, 1.0)
    profile = config.profile()
    assert profile.camera_height == pytest.approx(0.95 * 0.3)  # capped below the body top
    with open_bag(out, ['/tf', '/tf_static', 'odom']) as reader:
        items = list(reader)
    statics = [m for t, _, m in items if t == '/tf_static']
    assert len(statics) == 1
    mount = {(tr.header.frame_id, tr.child_frame_id): tr.transform for tr in statics[0].transforms}
    assert set(mount) == {
        ('base_link', 'camera_link'),
        ('camera_link', 'camera_color_optical_frame'),
        ('camera_link', 'camera_depth_optical_frame'),
    }
    base_cam = mount['base_link', 'camera_link']
    t, q = base_cam.translation, base_cam.rotation
    assert (t.x, t.y, t.z) == pytest.approx((0.3, 0.0, profile.camera_height))
    assert 2 * np.degrees(np.arctan2(q.y, q.w)) == pytest.approx(profile.camera_pitch_deg)
    odoms = [(s, m) for t, s, m in items if t == '/odom']
    tfs = [(s, m) for t, s, m in items if t == '/tf']
    assert len(odoms) == len(tfs) == 21
    for (s_odom, odom), (s_tf, tf) in zip(odoms, tfs, strict=True):
        (tr,) = tf.transforms
        assert s_tf == s_odom
        assert (tr.header.frame_id, tr.child_frame_id) == ('odom', 'base_link')
        p = odom.pose.pose.position
        assert (tr.transform.translation.x, tr.transform.translation.y) == (p.x, p.y)
        assert tr.transform.rotation.z == odom.pose.pose.orientation.z


def test_recorder_qos_is_what_the_bridge_offers_and_no_tf_leaves_tf_out(tmp_path):
    out = tmp_path / 'notf'
    code = main(
        [str(out), '--world', 'gap', '--seconds', '0.5', '--width', '16', '--height', '12',
         '--no-tf', '--embodiment', '0.5,0.4,0.45,0.03']
    )  # fmt: skip
    assert code == 0
    with open_bag(out) as reader:
        assert '/tf' not in reader.topics and '/tf_static' not in reader.topics
        assert set(reader.topics) == set(TYPES) - {'/tf', '/tf_static'}
    info = yaml.safe_load((out / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert info['custom_data']['ea_nav.embodiment_m'] == '0.5000 0.4000 0.4500 0.0300'
    qos = {
        t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
        for t in info['topics_with_message_count']
    }
    assert [(p['reliability'], p['durability'], p['depth']) for p in qos['/odom']] == [
        ('best_effort', 'volatile', 5)
    ]
    assert qos['/goal_pose'][0]['durability'] == 'transient_local'
    assert qos['/cmd_vel'][0]['reliability'] == 'reliable'
    assert RECORDED_QOS['/tf_static']['durability'] == 'transient_local'
    assert main([str(tmp_path / 'bad'), '--embodiment', '0.5,0.4']) == 2
