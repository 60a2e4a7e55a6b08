"""Bags this package writes look as rosbag2 Jazzy's do where tools look (issue 12, item 6).

The expected layout is tests/fixtures/rosbag2_jazzy_layout.yaml (from rosbag2's jazzy sources
and a rosbag2-written bag). Two checks use real recordings and skip where they are absent:
the TFMessage hash of ../shared/realdata/tf_example, and the channel and metadata records of a
rosbag2-written MCAP test bag from a local mirror of ros2/rosbag2.
"""

from __future__ import annotations

import json
import re
import shutil
import sqlite3
import subprocess
from pathlib import Path

import pytest
import yaml
from mcap.reader import make_reader
from rosbags.typesys import get_types_from_msg

from ea_nav_core.bagtools.synthetic import main as synthetic_main
from msg_adapters import builders
from msg_adapters.bag_common import TopicDict
from msg_adapters.bag_jazzy import (
    QOS_TF_STATIC,
    absolute_topic,
    interface_share_dirs,
    message_definition,
    type_hash,
)
from msg_adapters.bags import BagError, BagWriter, jazzy_typestore, open_bag

HERE = Path(__file__).resolve().parent
LAYOUT = yaml.safe_load((HERE / 'fixtures' / 'rosbag2_jazzy_layout.yaml').read_text())
REALDATA = HERE.parents[1] / 'shared' / 'realdata'
ROSBAG2_MIRROR = Path('/work/.mirror/ros2+rosbag2/repo')
ROSBAG2_TEST_BAG = 'rosbag2_tests/resources/mcap/bag_with_topics_and_service_events'
T0 = 1_750_000_000_000_000_000


def _share_hash(msgtype: str) -> str:
    package, _, name = msgtype.split('/')
    for share in interface_share_dirs():
        path = share / package / 'msg' / f'{name}.json'
        if path.is_file():
            return json.loads(path.read_text())['type_hashes'][0]['hash_string']
    raise AssertionError(f'{msgtype} has no installed type description')


@pytest.fixture(scope='module')
def bags(tmp_path_factory):
    """A synthetic recording (CLI) and a BagWriter bag with a latched /tf_static."""
    root = tmp_path_factory.mktemp('jazzy')
    corridor = root / 'corridor'
    args = [str(corridor), '--seconds', '0.2', '--width', '16', '--height', '12']
    assert synthetic_main(args) == 0
    ts = jazzy_typestore()
    tf_bag = root / 'tfbag'
    tf_cls = ts.types['tf2_msgs/msg/TFMessage']
    with BagWriter(tf_bag, typestore=ts, qos={'tf_static': QOS_TF_STATIC}) as writer:
        writer.write('tf_static', T0, tf_cls(transforms=[]))
        writer.write('cmd_vel', T0 + 5, builders.twist(0.1, 0.0, ts))
    return corridor, tf_bag


def _info(bag: Path) -> dict:
    doc = yaml.safe_load((bag / 'metadata.yaml').read_text())
    assert list(doc) == [LAYOUT['metadata_yaml']['outer_key']]
    return doc[LAYOUT['metadata_yaml']['outer_key']]


def _check_qos_list(profiles) -> None:
    spec = LAYOUT['qos_profile']
    assert isinstance(profiles, list) and profiles
    for profile in profiles:
        assert list(profile) == spec['keys']
        for enum in ('history', 'reliability', 'durability', 'liveliness'):
            assert profile[enum] in spec[enum], (enum, profile[enum])
        for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
            assert list(profile[key]) == spec['time_keys'] and profile[key] == spec['infinite']
        assert isinstance(profile['depth'], int) and profile['depth'] >= 0
        assert profile['avoid_ros_namespace_conventions'] is False


def test_metadata_yaml_has_jazzys_fields_in_jazzys_layout(bags):
    spec = LAYOUT['metadata_yaml']
    for bag in bags:
        info = _info(bag)
        assert list(info) == spec['keys']
        assert info['version'] == spec['version'] and info['ros_distro'] == spec['ros_distro']
        assert list(info['duration']) == spec['duration_keys']
        assert list(info['starting_time']) == spec['starting_time_keys']
        assert [list(f) for f in info['files']] == [spec['file_keys']] * len(info['files'])
        assert info['relative_file_paths'] == [f['path'] for f in info['files']]
        total = 0
        for topic in info['topics_with_message_count']:
            assert list(topic) == spec['topic_keys']
            meta = topic['topic_metadata']
            assert list(meta) == spec['topic_metadata_keys']
            assert re.match(LAYOUT['topic_name_pattern'], meta['name']), meta['name']
            assert meta['serialization_format'] == 'cdr'
            assert re.match(LAYOUT['type_hash_pattern'], meta['type_description_hash'])
            assert meta['type_description_hash'] == _share_hash(meta['type'])
            _check_qos_list(meta['offered_qos_profiles'])
            total += topic['message_count']
        assert total == info['message_count'] == sum(f['message_count'] for f in info['files'])
    corridor, tf_bag = bags
    by_name = {
        t['topic_metadata']['name']: t['topic_metadata']
        for t in _info(corridor)['topics_with_message_count']
    }
    assert set(by_name) == {
        '/camera/color/image_raw', '/camera/depth/image_rect_raw', '/camera/color/camera_info',
        '/odom', '/goal_pose',
    }  # fmt: skip
    assert by_name['/odom']['offered_qos_profiles'][0]['reliability'] == 'best_effort'
    assert by_name['/goal_pose']['offered_qos_profiles'][0]['durability'] == 'transient_local'
    tf_meta = _info(tf_bag)['topics_with_message_count'][0]['topic_metadata']
    assert tf_meta['name'] == '/tf_static'
    assert tf_meta['offered_qos_profiles'] == [QOS_TF_STATIC]


def test_mcap_records_carry_jazzys_channel_metadata_schemas_and_metadata(bags):
    spec = LAYOUT['mcap']
    for bag in bags:
        info = _info(bag)
        qos_by_topic = {
            t['topic_metadata']['name']: t['topic_metadata']['offered_qos_profiles']
            for t in info['topics_with_message_count']
        }
        (file,) = bag.glob('*.mcap')
        with file.open('rb') as f:
            reader = make_reader(f)
            assert reader.get_header().profile == spec['profile']
            summary = reader.get_summary()
            for channel in summary.channels.values():
                schema = summary.schemas[channel.schema_id]
                assert channel.message_encoding == spec['message_encoding']
                assert schema.encoding == spec['schema_encoding']
                assert sorted(channel.metadata) == sorted(spec['channel_metadata_keys'])
                assert channel.metadata['topic_type_hash'] == _share_hash(schema.name)
                qos = yaml.safe_load(channel.metadata['offered_qos_profiles'])
                assert qos == qos_by_topic[channel.topic]
                assert schema.data.decode() == message_definition(schema.name)[0]
            records = list(reader.iter_metadata())
        assert [r.name for r in records] == [spec['metadata_record']]
        assert sorted(records[0].metadata) == spec['metadata_record_keys']
        assert yaml.safe_load(records[0].metadata['serialized_metadata']) == info


def test_definition_is_rosbag2s_full_text_and_parses():
    text, encoding = message_definition('nav_msgs/msg/Odometry')
    assert encoding == 'ros2msg'
    own = next(s / 'nav_msgs' / 'msg' / 'Odometry.msg' for s in interface_share_dirs())
    assert text.startswith(own.read_text())  # the .msg file verbatim, comments included
    delimiter = LAYOUT['mcap']['definition_delimiter']
    parts = text.split(f'\n{delimiter}\n')
    names = [p.split('\n', 1)[0] for p in parts[1:]]
    # depth first, dependencies of each file sorted, each type once
    assert names == [
        'MSG: geometry_msgs/PoseWithCovariance',
        'MSG: geometry_msgs/Pose',
        'MSG: geometry_msgs/Point',
        'MSG: geometry_msgs/Quaternion',
        'MSG: geometry_msgs/TwistWithCovariance',
        'MSG: geometry_msgs/Twist',
        'MSG: geometry_msgs/Vector3',
        'MSG: std_msgs/Header',
        'MSG: builtin_interfaces/Time',
    ]
    fields = get_types_from_msg(parts[0], 'nav_msgs/msg/Odometry')['nav_msgs/msg/Odometry'][1]
    assert [f[0] for f in fields] == ['header', 'child_frame_id', 'pose', 'twist']


@pytest.mark.parametrize(
    'msgtype',
    ['sensor_msgs/msg/Image', 'sensor_msgs/msg/CameraInfo', 'tf2_msgs/msg/TFMessage',
     'nav_msgs/msg/Path', 'visualization_msgs/msg/MarkerArray'],
)  # fmt: skip
def test_installed_type_hashes_agree_with_rosbags(msgtype):
    store = jazzy_typestore()
    assert type_hash(msgtype) == _share_hash(msgtype) == store.hash_rihs01(msgtype)


def test_names_are_stored_absolute_and_looked_up_either_way(tmp_path):
    assert absolute_topic('odom') == '/odom' and absolute_topic('/tf') == '/tf'
    assert absolute_topic('ea_nav/plan') == '/ea_nav/plan'
    for bad in ('~/plan', '', '/'):
        with pytest.raises(ValueError):
            absolute_topic(bad)
    counts = TopicDict({'/odom': 3})
    assert counts['odom'] == counts['/odom'] == 3 and 'odom' in counts
    assert counts.get('cmd_vel', 0) == 0 and 'cmd_vel' not in counts
    ts = jazzy_typestore()
    with BagWriter(tmp_path / 'b', typestore=ts) as writer:
        with pytest.raises(BagError, match='private'):
            writer.write('~/plan', T0, builders.twist(0.0, 0.0, ts))
        writer.write('cmd_vel', T0, builders.twist(0.0, 0.0, ts))
        writer.write('/cmd_vel', T0 + 1, builders.twist(0.1, 0.0, ts))  # the same topic
        assert writer.message_counts == {'/cmd_vel': 2}
    with open_bag(tmp_path / 'b') as bag:
        assert bag.topics == {'/cmd_vel': 'geometry_msgs/msg/Twist'}
        assert bag.message_counts['cmd_vel'] == 2 and bag.ros_distro == 'jazzy'


def test_sqlite3_bags_say_jazzy_too(tmp_path):
    ts = jazzy_typestore()
    out = tmp_path / 'sq'
    with BagWriter(out, typestore=ts, storage='sqlite3') as writer:
        writer.write('odom', T0, builders.odometry(1.0, 0.0, 0.0, 0.0, 0.0, T0, types=ts))
    info = _info(out)
    assert list(info) == LAYOUT['metadata_yaml']['keys'] and info['ros_distro'] == 'jazzy'
    _check_qos_list(info['topics_with_message_count'][0]['topic_metadata']['offered_qos_profiles'])
    con = sqlite3.connect(out / 'sq.db3')
    try:
        ((distro,),) = con.execute('SELECT ros_distro FROM schema').fetchall()
        ((stored,),) = con.execute('SELECT metadata FROM metadata').fetchall()
        ((name, rihs01),) = con.execute('SELECT name, type_description_hash FROM topics')
    finally:
        con.close()
    assert distro == 'jazzy' and yaml.safe_load(stored) == info
    assert name == '/odom' and rihs01 == _share_hash('nav_msgs/msg/Odometry')
    with open_bag(out) as bag:
        assert [s for _, s, _ in bag] == [T0]


@pytest.mark.skipif(
    not (REALDATA / 'tf_example' / 'metadata.yaml').is_file(),
    reason='../shared/realdata not present',
)
def test_tf_hash_is_the_one_a_real_recording_carries(bags):
    real = yaml.safe_load((REALDATA / 'tf_example' / 'metadata.yaml').read_text())
    hashes = {
        t['topic_metadata']['name']: t['topic_metadata']['type_description_hash']
        for t in real['rosbag2_bagfile_information']['topics_with_message_count']
    }
    ours = _info(bags[1])['topics_with_message_count'][0]['topic_metadata']
    assert ours['type_description_hash'] == hashes['/tf_static'] == hashes['/tf']


@pytest.mark.skipif(
    not ROSBAG2_MIRROR.is_dir() or shutil.which('git') is None,
    reason='no local mirror of ros2/rosbag2',
)
def test_channel_and_metadata_records_match_a_rosbag2_written_mcap(bags, tmp_path):
    real = tmp_path / 'real.mcap'
    name = ROSBAG2_TEST_BAG.rsplit('/', 1)[1]
    shown = subprocess.run(
        ['git', '--git-dir', str(ROSBAG2_MIRROR), 'show', f'jazzy:{ROSBAG2_TEST_BAG}/{name}.mcap'],
        capture_output=True,
        check=False,
    )
    assert shown.returncode == 0, f'the rosbag2 mirror lacks {ROSBAG2_TEST_BAG}: {shown.stderr!r}'
    real.write_bytes(shown.stdout)

    def layout(path: Path):
        with path.open('rb') as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            channels = {
                (
                    c.message_encoding,
                    summary.schemas[c.schema_id].encoding,
                    tuple(sorted(c.metadata)),
                )
                for c in summary.channels.values()
                if c.schema_id in summary.schemas and summary.schemas[c.schema_id].data
            }
            records = {(r.name, tuple(sorted(r.metadata))) for r in reader.iter_metadata()}
            return reader.get_header().profile, channels, records

    (ours,) = bags[0].glob('*.mcap')
    assert layout(ours) == layout(real)
