"""msg_adapters.bag_reader on every layout: ROS 1 .bag (single and split), rosbag2 MCAP/sqlite3,
directories without metadata, unknown types on unasked topics, garbage metadata, empty
directories, and a flipped byte named in the chunk that holds it. Real recordings from
../shared/realdata where that folder exists."""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag1 import Writer as Ros1Writer
from rosbags.rosbag2 import Writer as Ros2Writer
from rosbags.rosbag2.enums import StoragePlugin
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

import msg_adapters as ma
from msg_adapters.bags import BagDamagedError, BagError, BagWriter, jazzy_typestore, open_bag
from msg_adapters.transforms import chain, tf_message_transforms

REALDATA = Path(__file__).resolve().parents[1].parent / 'shared' / 'realdata'
T0 = 1_600_000_000_000_000_000
K9 = [200.0, 0.0, 79.5, 0.0, 210.0, 59.5, 0.0, 0.0, 1.0]


def _ros1_messages(ts, k, rng):
    """(topic, stamp, msg) of one 100 ms step of a ROS 1 camera robot (seq in the headers)."""
    t = ts.types
    stamp = T0 + k * 100_000_000
    time = t['builtin_interfaces/msg/Time'](sec=stamp // 10**9, nanosec=stamp % 10**9)

    def header(frame):
        return t['std_msgs/msg/Header'](seq=k, stamp=time, frame_id=frame)

    rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
    jpeg = cv2.imencode('.jpg', rgb[:, :, ::-1])[1].reshape(-1)
    info = t['sensor_msgs/msg/CameraInfo'](
        header=header('camera'), height=120, width=160, distortion_model='plumb_bob',
        D=np.zeros(5), K=np.array(K9), R=np.eye(3).reshape(-1), P=np.zeros(12),
        binning_x=0, binning_y=0,
        roi=t['sensor_msgs/msg/RegionOfInterest'](
            x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
        ),
    )  # fmt: skip
    image = t['sensor_msgs/msg/CompressedImage'](header=header('camera'), format='jpeg', data=jpeg)
    vec = t['geometry_msgs/msg/Vector3']
    odom = t['nav_msgs/msg/Odometry'](
        header=header('odom'), child_frame_id='base_link',
        pose=t['geometry_msgs/msg/PoseWithCovariance'](
            pose=t['geometry_msgs/msg/Pose'](
                position=t['geometry_msgs/msg/Point'](x=0.05 * k, y=0.0, z=0.0),
                orientation=t['geometry_msgs/msg/Quaternion'](x=0.0, y=0.0, z=0.0, w=1.0),
            ),
            covariance=np.zeros(36),
        ),
        twist=t['geometry_msgs/msg/TwistWithCovariance'](
            twist=t['geometry_msgs/msg/Twist'](linear=vec(x=0.5, y=0.0, z=0.0),
                                               angular=vec(x=0.0, y=0.0, z=0.0)),
            covariance=np.zeros(36),
        ),
    )  # fmt: skip
    return [
        ('/raspicam/camera_info', stamp, info),
        ('/raspicam/image/compressed', stamp, image),
        ('/odom', stamp + 1, odom),
    ]


def write_ros1_bag(path: Path, steps: range, seed: int = 0):
    """A ROS 1 bag written by rosbags with the Noetic definitions; returns what went in."""
    ts = get_typestore(Stores.ROS1_NOETIC)
    rng = np.random.default_rng(seed)
    items = [m for k in steps for m in _ros1_messages(ts, k, rng)]
    with Ros1Writer(path) as writer:
        conns = {}
        for topic, stamp, msg in items:
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=ts)
            writer.write(conns[topic], stamp, ts.serialize_ros1(msg, msg.__msgtype__))
    return items


def test_ros1_bag_reads_with_ros1_fields_and_adapters_accept_them(tmp_path):
    items = write_ros1_bag(tmp_path / 'cam.bag', range(5))
    with open_bag(
        tmp_path / 'cam.bag', ['raspicam/camera_info', 'raspicam/image/compressed']
    ) as bag:
        assert bag.kind == 'ros1' and bag.message_counts['/odom'] == 5
        got = list(bag)
    assert [(t, s) for t, s, _ in got] == [(t, s) for t, s, _ in items if t != '/odom']
    info = got[0][2]
    assert info.header.seq == 0 and hasattr(info, 'K') and not hasattr(info, 'k')
    assert np.array_equal(ma.camera_info_to_intrinsics(info).reshape(-1), K9)
    assert ma.stamp_to_ns(got[1][2].header) == T0
    rgb = ma.image_to_rgb(got[1][2])
    sent = cv2.imdecode(items[1][2].data, cv2.IMREAD_COLOR)[:, :, ::-1]
    assert rgb.shape == (120, 160, 3) and np.array_equal(rgb, sent)


def test_ros1_to_ros2_cdr_matches_jazzy_messages(tmp_path):
    write_ros1_bag(tmp_path / 'cam.bag', range(3))
    jazzy = jazzy_typestore()
    with open_bag(tmp_path / 'cam.bag') as bag:
        cdr = list(bag.iter_ros2_cdr())
    assert len(cdr) == 9
    by_type = {m: jazzy.deserialize_cdr(d, m) for _, m, _, d in cdr}
    info = by_type['sensor_msgs/msg/CameraInfo']
    assert list(info.k) == K9 and info.d.shape == (5,) and info.header.frame_id == 'camera'
    odom = by_type['nav_msgs/msg/Odometry']
    assert ma.odometry_to_pose2d(odom) == pytest.approx((0.1, 0.0, 0.0))
    assert ma.stamp_to_ns(odom.header) == T0 + 200_000_000


def test_split_ros1_bags_merge_in_log_time_order(tmp_path):
    parts = tmp_path / 'split'
    parts.mkdir()
    write_ros1_bag(parts / 'run_1.bag', range(4, 8), seed=1)
    write_ros1_bag(parts / 'run_0.bag', range(0, 4), seed=0)
    for source in (parts, [parts / 'run_1.bag', parts / 'run_0.bag']):
        with open_bag(source, ['odom']) as bag:
            xs = [ma.odometry_to_pose2d(m)[0] for _, _, m in bag]
            assert bag.message_counts['/odom'] == 8 and len(bag.files) == 2
        assert xs == pytest.approx([0.05 * k for k in range(8)])


def _custom_type_bag(path, storage, defined=True):
    """rosbag2 bag with odom and a topic of a custom type (its definition dropped unless
    `defined`: what a bag recorded without the type's package installed looks like)."""
    ts = jazzy_typestore()
    ts.register(get_types_from_msg('uint32 count\nstring label', 'acme_msgs/msg/Blob'))
    plugin = StoragePlugin.MCAP if storage == 'mcap' else StoragePlugin.SQLITE3
    jazzy_odom = ma.builders.odometry(0.1, 0.0, 0.0, 0.0, 0.0, T0, types=ts)
    with Ros2Writer(path, version=9, storage_plugin=plugin) as writer:
        blob = writer.add_connection('/acme/blob', 'acme_msgs/msg/Blob', typestore=ts)
        od = writer.add_connection('/odom', 'nav_msgs/msg/Odometry', typestore=ts)
        for k in range(3):
            msg = ts.types['acme_msgs/msg/Blob'](count=k, label='x')
            writer.write(blob, T0 + k, ts.serialize_cdr(msg, 'acme_msgs/msg/Blob'))
            writer.write(od, T0 + k + 10, ts.serialize_cdr(jazzy_odom, 'nav_msgs/msg/Odometry'))
    if not defined:
        with sqlite3.connect(path / f'{path.name}.db3') as db:
            db.execute("DELETE FROM message_definitions WHERE topic_type = 'acme_msgs/msg/Blob'")


def test_unknown_type_on_unasked_topic_never_fails(tmp_path):
    _custom_type_bag(tmp_path / 'v8', 'sqlite3', defined=False)
    with open_bag(tmp_path / 'v8', ['odom']) as bag:
        assert bag.topics['/acme/blob'] == 'acme_msgs/msg/Blob'
        assert len(list(bag)) == 3
        assert len(list(bag.iter_raw(['/acme/blob']))) == 3  # raw bytes need no type
        with pytest.raises(BagError, match="'/acme/blob'.*acme_msgs/msg/Blob.*neither"):
            list(bag.messages(['/acme/blob']))
    _custom_type_bag(tmp_path / 'mc', 'mcap')  # MCAP embeds the definition: it reads
    with open_bag(tmp_path / 'mc', ['/acme/blob']) as bag:
        assert [m.count for _, _, m in bag] == [0, 1, 2]


def test_garbage_metadata_is_reported_and_the_storage_read(tmp_path):
    ts = jazzy_typestore()
    with BagWriter(tmp_path / 'b', typestore=ts) as writer:
        for k in range(4):
            writer.write(
                'odom', T0 + k, ma.builders.odometry(float(k), 0.0, 0.0, 0.0, 0.0, T0, types=ts)
            )
    (tmp_path / 'b' / 'metadata.yaml').write_text('{{{ not: yaml ::')
    with open_bag(tmp_path / 'b') as bag:
        assert len(list(bag)) == 4
        assert len(bag.warnings) == 1 and 'not rosbag2 metadata' in bag.warnings[0]
        assert 'not YAML' in bag.warnings[0]
    (tmp_path / 'b' / 'metadata.yaml').write_text('just a string\n')
    with open_bag(tmp_path / 'b') as bag:
        assert 'no rosbag2_bagfile_information' in bag.warnings[0]


def test_empty_directory_and_non_bags_are_named_for_what_they_are(tmp_path):
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='empty directory with no bag in it') as info:
        open_bag(tmp_path / 'empty').open()
    assert not isinstance(info.value, BagDamagedError)
    (tmp_path / 'fake.bag').write_bytes(b'hello world, not a bag at all')
    with pytest.raises(BagError, match='lacks the #ROSBAG V2.0 header'):
        open_bag(tmp_path / 'fake.bag').open()


def test_split_mcap_parts_without_metadata_merge(tmp_path):
    ts = jazzy_typestore()
    for part, ks in (('a', (0, 2, 4)), ('b', (1, 3, 5))):
        with BagWriter(tmp_path / part, typestore=ts) as writer:
            for k in ks:
                writer.write(
                    'odom',
                    T0 + k,
                    ma.builders.odometry(float(k), 0.0, 0.0, 0.0, 0.0, T0, types=ts),
                )
    (tmp_path / 'split').mkdir()
    shutil.copy(tmp_path / 'a' / 'a.mcap', tmp_path / 'split' / 'run_0.mcap')
    shutil.copy(tmp_path / 'b' / 'b.mcap', tmp_path / 'split' / 'run_1.mcap')
    with open_bag(tmp_path / 'split') as bag:
        assert [ma.odometry_to_pose2d(m)[0] for _, _, m in bag] == list(range(6))


@pytest.mark.parametrize('which', [0, 1, 2])
def test_flipped_byte_is_named_in_the_chunk_that_holds_it(tmp_path, which):
    ts = jazzy_typestore()
    rng = np.random.default_rng(which)
    out = tmp_path / 'run'
    with BagWriter(out, typestore=ts) as writer:
        for k in range(50):  # noise images: three chunks of about 1 MiB
            rgb = rng.integers(0, 256, (120, 160, 3), dtype=np.uint8)
            writer.write('img', T0 + k * 10**8, ma.builders.rgb_to_image(rgb, T0, 'cam', types=ts))
    file = out / 'run.mcap'
    with file.open('rb') as f:
        spans = sorted(
            (c.chunk_start_offset, c.chunk_start_offset + c.chunk_length)
            for c in make_reader(f).get_summary().chunk_indexes
        )
    assert len(spans) >= 3
    start, end = spans[which]
    data = bytearray(file.read_bytes())
    flip = start + (end - start) * 2 // 3
    data[flip] ^= 0x01
    file.write_bytes(bytes(data))
    with pytest.raises(BagDamagedError) as info:
        with open_bag(out) as bag:
            list(bag.iter_raw())
    assert info.value.byte_offset == start and f'{start}..{end}' in str(info.value)


# ------------------------------------------------------------------ real recordings
needs_realdata = pytest.mark.skipif(
    not (REALDATA / 'tf_example.bag').is_file(), reason='../shared/realdata not present'
)


@needs_realdata
def test_real_ros1_and_rosbag2_of_one_run_give_identical_ros2_messages():
    with open_bag(REALDATA / 'tf_example.bag') as ros1, open_bag(REALDATA / 'tf_example') as ros2:
        assert (ros1.kind, ros2.kind) == ('ros1', 'rosbag2')
        assert ros1.message_counts == ros2.message_counts == {'/tf': 517, '/tf_static': 1}
        a, b = list(ros1.iter_ros2_cdr()), list(ros2.iter_raw())
    assert len(a) == len(b) == 518 and a == b  # byte for byte the same CDR


@needs_realdata
def test_real_tf_static_reads_the_same_from_ros1_and_ros2():
    found = []
    for path in (REALDATA / 'tf_example.bag', REALDATA / 'tf_example'):
        with open_bag(path, ['tf_static', 'tf']) as bag:
            msgs = list(bag)
        if path.suffix == '.bag':
            assert msgs[0][2].transforms[0].header.seq >= 0  # a ROS 1 header
        static = tf_message_transforms(msgs[0][2])
        moving = [tr for _, _, m in msgs[1:] for tr in tf_message_transforms(m)]
        found.append((static, moving))
    (s1, m1), (s2, m2) = found
    assert [(t.parent, t.child) for t in s1] == [(t.parent, t.child) for t in s2]
    assert len(m1) == len(m2) > 500
    assert all(np.allclose(x.matrix(), y.matrix()) for x, y in zip(m1, m2, strict=True))
    last = {(t.parent, t.child): t for t in m1}
    parent, child = next(iter(last))
    pose = chain(list(last.values()) + s1, parent, child)
    assert np.allclose(pose, last[(parent, child)].matrix())
