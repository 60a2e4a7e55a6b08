"""msg_adapters.bags: write in tmp_path, read back with this reader, rosbags and mcap; damage."""

from __future__ import annotations

import shutil
import struct
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import StoragePlugin

from msg_adapters.bags import BagDamagedError, BagError, BagWriter, jazzy_typestore, open_bag

ROOT = Path(__file__).resolve().parents[1]
T0_NS = 1_700_000_000_000_000_000
IMAGE_TOPIC = '/camera/color/image_raw'  # absolute, as rosbag2 (and BagWriter) store names
ODOM_TOPIC = '/odom'
N_IMAGES = 40  # 40 x 57.6 kB of noise: three rosbags chunks of about 1 MiB each
N_ODOM = 80


def _header(ts, stamp_ns, frame_id):
    time_cls = ts.types['builtin_interfaces/msg/Time']
    stamp = time_cls(sec=stamp_ns // 1_000_000_000, nanosec=stamp_ns % 1_000_000_000)
    return ts.types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame_id)


def _image(ts, stamp_ns, rng):
    data = rng.integers(0, 256, 120 * 160 * 3, dtype=np.uint8)  # noise: zstd cannot shrink it
    return ts.types['sensor_msgs/msg/Image'](
        header=_header(ts, stamp_ns, 'camera_color_optical_frame'),
        height=120, width=160, encoding='rgb8', is_bigendian=0, step=480, data=data,
    )  # fmt: skip


def _odom(ts, stamp_ns, x_m):
    t = ts.types
    vec = t['geometry_msgs/msg/Vector3']
    pose = t['geometry_msgs/msg/Pose'](
        position=t['geometry_msgs/msg/Point'](x=x_m, y=0.0, z=0.0),
        orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
    )
    twist = t['geometry_msgs/msg/Twist'](linear=vec(x=0.2, y=0.0, z=0.0),
                                         angular=vec(x=0.0, y=0.0, z=0.0))  # fmt: skip
    cov = np.zeros(36)
    return t['nav_msgs/msg/Odometry'](
        header=_header(ts, stamp_ns, 'odom'), child_frame_id='base_link',
        pose=t['geometry_msgs/msg/PoseWithCovariance'](pose=pose, covariance=cov),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](twist=twist, covariance=cov),
    )  # fmt: skip


def _expected(seed=0):
    """(topic, stamp_ns, payload) in write order: images at 20 Hz, odom at 40 Hz shuffled."""
    rng = np.random.default_rng(seed)
    ts = jazzy_typestore()
    items = []
    for k in range(N_IMAGES):
        stamp = T0_NS + k * 50_000_000
        items.append((IMAGE_TOPIC, stamp, _image(ts, stamp, rng)))
        # odometry of this 50 ms slot written newest first: log time order != write order
        for j in (1, 0):
            i = 2 * k + j
            items.append((ODOM_TOPIC, T0_NS + i * 25_000_000 + 1, _odom(ts, 0, 0.005 * i)))
    return ts, items


@pytest.fixture(scope='module')
def written_bag(tmp_path_factory):
    ts, items = _expected()
    out = tmp_path_factory.mktemp('bags') / 'run1'
    with BagWriter(out, typestore=ts) as writer:
        writer.add_topic(IMAGE_TOPIC, 'sensor_msgs/msg/Image')
        writer.add_topic(IMAGE_TOPIC[1:], 'sensor_msgs/msg/Image')  # the same topic: no-op
        for topic, stamp, msg in items:
            writer.write(topic, stamp, msg)
    return out, items


def _sorted_keys(items):
    return sorted((stamp, topic) for topic, stamp, _ in items)


def test_writer_makes_rosbag2_dir_and_nothing_else(written_bag):
    out, _ = written_bag
    assert sorted(p.name for p in out.iterdir()) == ['metadata.yaml', 'run1.mcap']
    assert not out.with_name('run1.partial').exists()
    meta = (out / 'metadata.yaml').read_text()
    assert 'storage_identifier: mcap' in meta and 'version: 9' in meta


def test_reader_round_trip_in_log_time_order(written_bag):
    out, items = written_bag
    with open_bag(out) as bag:
        assert bag.topics == {
            IMAGE_TOPIC: 'sensor_msgs/msg/Image',
            ODOM_TOPIC: 'nav_msgs/msg/Odometry',
        }
        assert bag.message_counts == {IMAGE_TOPIC: N_IMAGES, ODOM_TOPIC: N_ODOM}
        assert bag.start_ns == T0_NS
        assert bag.end_ns == T0_NS + (N_ODOM - 1) * 25_000_000 + 1
        got = list(bag)
    assert [(s, t) for t, s, _ in got] == _sorted_keys(items)
    images = [m for t, _, m in got if t == IMAGE_TOPIC]
    sent = [m for t, _, m in items if t == IMAGE_TOPIC]
    assert all(np.array_equal(a.data, b.data) for a, b in zip(images, sent, strict=True))
    odom_x = [m.pose.pose.position.x for t, _, m in got if t == ODOM_TOPIC]
    assert odom_x == pytest.approx([0.005 * i for i in range(N_ODOM)])


def test_topic_filter_ignores_leading_slash_and_iter_raw_overrides(written_bag):
    out, items = written_bag
    with open_bag(out, topics=['odom']) as bag:
        stamps = [s for _, s, _ in bag]
        raw = list(bag.iter_raw(topics=[IMAGE_TOPIC]))
    assert stamps == sorted(s for t, s, _ in items if t == ODOM_TOPIC)
    assert len(raw) == N_IMAGES
    assert {(t, m) for t, m, _, _ in raw} == {(IMAGE_TOPIC, 'sensor_msgs/msg/Image')}
    assert all(isinstance(d, bytes) and len(d) > 57_600 for *_, d in raw)


def test_independent_readers_agree(written_bag):
    out, items = written_bag
    with AnyReader([out]) as reader:
        keys = [(s, c.topic) for c, s, _ in reader.messages()]
    assert keys == _sorted_keys(items)
    mcap_file = out / 'run1.mcap'
    with mcap_file.open('rb') as f:
        mreader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = mreader.get_summary()
        assert mreader.get_header().profile == 'ros2'
        assert {s.name for s in summary.schemas.values()} == {
            'sensor_msgs/msg/Image',
            'nav_msgs/msg/Odometry',
        }
        assert all(s.encoding == 'ros2msg' and len(s.data) > 100 for s in summary.schemas.values())
        assert all(c.compression == 'zstd' for c in summary.chunk_indexes)
        assert len(summary.chunk_indexes) >= 3
        decoded = [(m.log_time, c.topic, d) for _, c, m, d in mreader.iter_decoded_messages(
            log_time_order=True)]  # fmt: skip
    assert [(s, t) for s, t, _ in decoded] == _sorted_keys(items)
    assert decoded[0][2].width == 160
    # chunk CRCs were stamped, so flipped bytes are caught by any reader
    with mcap_file.open('rb') as f:
        for index in summary.chunk_indexes:
            f.seek(index.chunk_start_offset + 33)
            assert struct.unpack('<I', f.read(4))[0] != 0


def test_bare_mcap_and_dir_without_metadata(written_bag, tmp_path):
    out, items = written_bag
    for path in (out / 'run1.mcap', tmp_path / 'nometa'):
        if path.parent == tmp_path:
            path.mkdir()
            shutil.copy(out / 'run1.mcap', path / 'x.mcap')
        with open_bag(path) as bag:
            assert bag.message_counts == {IMAGE_TOPIC: N_IMAGES, ODOM_TOPIC: N_ODOM}
            assert [(s, t) for t, s, _ in bag] == _sorted_keys(items)


def test_sqlite3_directory(tmp_path):
    ts, items = _expected(seed=1)
    items = items[:12]
    out = tmp_path / 'sq'
    with Writer(out, version=9, storage_plugin=StoragePlugin.SQLITE3) as writer:
        conns = {}
        for topic, stamp, msg in items:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ts)
            writer.write(conns[topic], stamp, ts.serialize_cdr(msg, msg.__msgtype__))
    assert (out / 'sq.db3').exists()
    with open_bag(out) as bag:
        assert bag.topics[ODOM_TOPIC] == 'nav_msgs/msg/Odometry'
        got = list(bag)
    assert [(s, t) for t, s, _ in got] == _sorted_keys(items)
    with open_bag(out / 'sq.db3', topics=[IMAGE_TOPIC]) as bag:
        assert len(list(bag)) == 4
    # BagWriter writes sqlite3 too
    with BagWriter(tmp_path / 'sq2', storage='sqlite3') as writer:
        writer.write(ODOM_TOPIC, T0_NS, items[1][2])
    with open_bag(tmp_path / 'sq2') as bag:
        assert [s for _, s, _ in bag] == [T0_NS]


def _chunk_spans(mcap_file):
    with mcap_file.open('rb') as f:
        summary = make_reader(f).get_summary()
    return sorted(
        (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length, c.message_end_time)
        for c in summary.chunk_indexes
    )


def _drain(path):
    got = []
    with pytest.raises(BagDamagedError) as info:
        with open_bag(path) as bag:
            for topic, stamp, _ in bag:
                got.append((stamp, topic))
    return got, info.value


@pytest.mark.parametrize('form', ['bare', 'dir'])
def test_truncated_mcap_delivers_whole_chunks_then_raises(written_bag, tmp_path, form):
    out, items = written_bag
    data = (out / 'run1.mcap').read_bytes()
    cut = int(len(data) * 0.6)
    spans = _chunk_spans(out / 'run1.mcap')
    complete = [s for s in spans if s[1] <= cut]
    assert complete and len(complete) < len(spans)  # the cut falls inside a later chunk
    keys = _sorted_keys(items)
    expected = [k for k in keys if k[0] <= complete[-1][2]]
    if form == 'bare':
        target = tmp_path / 'cut.mcap'
        target.write_bytes(data[:cut])
        damaged_file = target
    else:
        target = tmp_path / 'run1'
        shutil.copytree(out, target)
        damaged_file = target / 'run1.mcap'
        damaged_file.write_bytes(data[:cut])
    got, err = _drain(target)
    assert len(expected) > 0 and got == expected
    assert isinstance(err, BagError) and isinstance(err, RuntimeError)
    assert err.path == damaged_file and err.messages_read == len(expected)
    assert err.last_stamp_ns == expected[-1][0]
    assert err.byte_offset is not None and err.byte_offset <= cut
    text = str(err)
    assert str(damaged_file) in text and f'{len(expected)} message(s)' in text
    assert 'truncated' in text and f'of {cut}' in text


def test_corrupted_chunk_delivers_earlier_chunks_then_raises(written_bag, tmp_path):
    out, items = written_bag
    data = bytearray((out / 'run1.mcap').read_bytes())
    spans = _chunk_spans(out / 'run1.mcap')
    start, end, _ = spans[1]  # zero 64 bytes in the middle of the second chunk's body
    middle = (start + end) // 2
    data[middle : middle + 64] = bytes(64)
    target = tmp_path / 'bad.mcap'
    target.write_bytes(bytes(data))
    expected = [k for k in _sorted_keys(items) if k[0] <= spans[0][2]]
    got, err = _drain(target)
    assert got == expected and err.messages_read == len(expected) > 0
    assert err.path == target and str(target) in str(err)
    assert err.byte_offset == start and f'{start}..{end}' in str(err)


def test_missing_and_unknown_inputs_raise_bag_error(tmp_path):
    with pytest.raises(BagError, match='does not exist'):
        open_bag(tmp_path / 'nope').open()
    (tmp_path / 'x.bag2').write_bytes(b'junk')
    with pytest.raises(BagError, match='neither .mcap nor .db3'):
        open_bag(tmp_path / 'x.bag2').open()
    (tmp_path / 'junk.db3').write_bytes(b'not sqlite at all' * 10)
    with pytest.raises(BagError, match='junk.db3'):
        open_bag(tmp_path / 'junk.db3').open()


def test_writer_exception_leaves_no_output(tmp_path):
    ts, items = _expected()
    out = tmp_path / 'broken'
    with pytest.raises(ZeroDivisionError):
        with BagWriter(out, typestore=ts) as writer:
            writer.write(*items[0])
            assert (tmp_path / 'broken.partial').is_dir() and not out.exists()
            _ = 1 / 0
    assert not out.exists() and not (tmp_path / 'broken.partial').exists()


def test_writer_rejects_bad_input(tmp_path):
    ts, items = _expected()
    out = tmp_path / 'w'
    with BagWriter(out, typestore=ts) as writer:
        with pytest.raises(BagError, match="topic '/odom' is registered as nav_msgs/msg/Odometry"):
            writer.write(ODOM_TOPIC, T0_NS, items[1][2])
            writer.add_topic(ODOM_TOPIC, 'sensor_msgs/msg/Image')
        with pytest.raises(BagError, match='not a rosbags message'):
            writer.write('x', T0_NS, object())
        with pytest.raises(BagError, match='stamp_ns'):
            writer.write(ODOM_TOPIC, -1, items[1][2])
        with pytest.raises(BagError, match="'no_pkg/msg/Nothing'"):
            writer.write_raw('y', 'no_pkg/msg/Nothing', T0_NS, b'\x00\x01\x00\x00')
        raw = ts.serialize_cdr(items[1][2], 'nav_msgs/msg/Odometry')
        writer.write_raw(ODOM_TOPIC, 'nav_msgs/msg/Odometry', T0_NS + 1, bytes(raw))
    with open_bag(out) as bag:
        assert bag.message_counts == {ODOM_TOPIC: 2}
    with pytest.raises(BagError, match='exists already'):
        BagWriter(out).open()


def test_shipped_bag_has_design_topics():
    with open_bag(ROOT / 'bags' / 'synthetic_corridor') as bag:
        assert bag.topics == {
            'camera/color/image_raw': 'sensor_msgs/msg/Image',
            'camera/depth/image_rect_raw': 'sensor_msgs/msg/Image',
            'camera/color/camera_info': 'sensor_msgs/msg/CameraInfo',
            'odom': 'nav_msgs/msg/Odometry',
            'goal_pose': 'geometry_msgs/msg/PoseStamped',
        }
        assert bag.message_counts == {
            'camera/color/image_raw': 45, 'camera/depth/image_rect_raw': 45,
            'camera/color/camera_info': 45, 'odom': 90, 'goal_pose': 1,
        }  # fmt: skip
        first = {}
        for topic, stamp, msg in bag:
            first.setdefault(topic, (stamp, msg))
    stamp, goal = first['goal_pose']
    assert stamp == bag.start_ns and goal.header.frame_id == 'odom'
    assert (goal.pose.position.x, goal.pose.position.y) == (5.0, 0.0)
    rgb = first['camera/color/image_raw'][1]
    assert (rgb.encoding, rgb.width, rgb.height, rgb.step) == ('rgb8', 160, 120, 480)
    depth = first['camera/depth/image_rect_raw'][1]
    depth_mm = np.asarray(depth.data).view(np.uint16).reshape(120, 160)
    assert depth.encoding == '16UC1'
    # centre pixel: box face at x = 3.0 m seen from the camera at x = 0.1 m
    assert depth_mm[60, 80] == 2900
    odom = first['odom'][1]
    assert (odom.header.frame_id, odom.child_frame_id) == ('odom', 'base_link')
    assert odom.twist.twist.linear.x == pytest.approx(0.2)
