"""What rosbag2 Jazzy (0.26) writes where tools look, for the bags this package writes. No rclpy.

- Topic names are absolute: ``'odom'`` is stored as ``'/odom'`` (`absolute_topic`).
- Each topic's type hash is the ``RIHS01_...`` string of the installed interface package
  (``share/<pkg>/msg/<Type>.json``, written by rosidl at build time; `type_hash`), in the MCAP
  channel metadata as ``topic_type_hash`` and in metadata.yaml as ``type_description_hash``.
- The MCAP schema is the message's full definition in ``ros2msg`` encoding, assembled the way
  rosbag2's local message definition source does: the type's own ``.msg`` text, then for each
  dependency (sorted, each once) a line of 80 ``=``, ``MSG: <pkg>/<Type>`` and its text
  (`message_definition`).
- ``offered_qos_profiles`` are a list of profiles with Jazzy's (metadata version 9) keys and
  string enums (`qos_profile`): a YAML list in metadata.yaml, the same list dumped to a YAML
  string in the MCAP channel metadata.
- metadata.yaml has Jazzy's keys in Jazzy's order, ``version: 9`` and ``ros_distro: jazzy``;
  the same document (without the outer key) is the MCAP metadata record ``rosbag2`` /
  ``serialized_metadata`` (`bag_info`, `dump_bag_info`).

Where an interface is not installed as a ROS package (a type only the rosbags typestore
knows), the definition and hash come from the typestore instead (rosbags computes RIHS01 the
same way; the tests check it agrees with the installed hashes).
"""

from __future__ import annotations

import json
import os
import re
import sys
from collections.abc import Iterable, Mapping, Sequence
from functools import lru_cache
from pathlib import Path

import yaml
from rosbags.typesys.store import Typestore

__all__ = [
    'JAZZY_DISTRO',
    'QOS_DEFAULT',
    'QOS_LATCHED',
    'QOS_SENSOR_DATA',
    'QOS_TF',
    'QOS_TF_STATIC',
    'absolute_topic',
    'bag_info',
    'dump_bag_info',
    'dump_qos_profiles',
    'interface_share_dirs',
    'message_definition',
    'qos_profile',
    'type_hash',
]

JAZZY_DISTRO = 'jazzy'
METADATA_VERSION = 9
_INFINITE = {'sec': 9223372036, 'nsec': 854775807}  # RMW_DURATION_INFINITE as Jazzy dumps it
_HISTORY = ('keep_last', 'keep_all', 'system_default', 'unknown')
_RELIABILITY = ('reliable', 'best_effort', 'system_default', 'best_available', 'unknown')
_DURABILITY = ('volatile', 'transient_local', 'system_default', 'best_available', 'unknown')
_DELIMITER = '=' * 80 + '\n'
# rosbag2_cpp's parsing of .msg dependencies: the first word of each field line
_FIELD_TYPE = re.compile(r'(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+')
_TYPE_NAME = re.compile(r'^([a-zA-Z0-9_]+)/(?:msg/)?([a-zA-Z0-9_]+)$')
_PRIMITIVES = frozenset(
    'bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 '
    'string'.split()
)


class _Dumper(yaml.SafeDumper):
    """yaml-cpp never writes anchors: repeat shared values instead."""

    def ignore_aliases(self, data) -> bool:
        return True


def qos_profile(
    reliability: str = 'reliable',
    durability: str = 'volatile',
    depth: int = 10,
    history: str = 'keep_last',
) -> dict:
    """One offered QoS profile as rosbag2 Jazzy stores it (keys in its order, string enums,
    infinite deadline, lifespan and lease, automatic liveliness)."""
    if history not in _HISTORY:
        raise ValueError(f'QoS history must be one of {_HISTORY}, got {history!r}')
    if reliability not in _RELIABILITY:
        raise ValueError(f'QoS reliability must be one of {_RELIABILITY}, got {reliability!r}')
    if durability not in _DURABILITY:
        raise ValueError(f'QoS durability must be one of {_DURABILITY}, got {durability!r}')
    if isinstance(depth, bool) or not isinstance(depth, int) or depth < 0:
        raise ValueError(f'QoS depth must be an int >= 0, got {depth!r}')
    return {
        'history': history,
        'depth': depth,
        'reliability': reliability,
        'durability': durability,
        'deadline': dict(_INFINITE),
        'lifespan': dict(_INFINITE),
        'liveliness': 'automatic',
        'liveliness_lease_duration': dict(_INFINITE),
        'avoid_ros_namespace_conventions': False,
    }


# what the publishers of this package offer (rclpy's profiles of the same names)
QOS_DEFAULT = qos_profile()  # rclpy's default publisher QoS (depth 10)
QOS_SENSOR_DATA = qos_profile('best_effort', 'volatile', 5)  # qos_profile_sensor_data
QOS_LATCHED = qos_profile('reliable', 'transient_local', 1)  # a latched goal / status
QOS_TF = qos_profile('reliable', 'volatile', 100)  # tf2_ros' /tf
QOS_TF_STATIC = qos_profile('reliable', 'transient_local', 100)  # tf2_ros' /tf_static


def dump_qos_profiles(profiles: Sequence[Mapping]) -> str:
    """The YAML string rosbag2 Jazzy puts in MCAP channel metadata ``offered_qos_profiles``
    (block style, one list item per profile; ``'[]'`` for none)."""
    if not profiles:
        return '[]'
    return yaml.dump(
        [dict(p) for p in profiles], Dumper=_Dumper, sort_keys=False, default_flow_style=False
    ).rstrip('\n')


def absolute_topic(topic: str) -> str:
    """``topic`` resolved in the root namespace, as rosbag2 stores names: ``'odom'`` ->
    ``'/odom'``; a private ``'~/x'`` name has no meaning without its node and is refused."""
    if not isinstance(topic, str) or not topic.strip('/'):
        raise ValueError(f'topic must be a non-empty name, got {topic!r}')
    if topic.startswith('~'):
        raise ValueError(
            f'topic {topic!r} is private: resolve it with its node name first '
            f'(msg_adapters.topics.resolved)'
        )
    return topic if topic.startswith('/') else f'/{topic}'


def interface_share_dirs() -> list[Path]:
    """Where installed interface packages keep ``<pkg>/msg/*.msg|json``: this Python's prefix
    (the PyPI ``ros-jazzy-*`` wheels install there) and each ``AMENT_PREFIX_PATH`` entry
    (``/opt/ros/jazzy`` on a robot)."""
    prefixes = [sys.prefix, *os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep)]
    out: list[Path] = []
    for prefix in prefixes:
        share = Path(prefix) / 'share' if prefix else None
        if share is not None and share.is_dir() and share not in out:
            out.append(share)
    return out


@lru_cache(maxsize=512)
def _interface_file(package: str, name: str, suffix: str) -> Path | None:
    for share in interface_share_dirs():
        path = share / package / 'msg' / f'{name}{suffix}'
        if path.is_file():
            return path
    return None


def _split(msgtype: str) -> tuple[str, str] | None:
    match = _TYPE_NAME.match(msgtype)
    return None if match is None else (match[1], match[2])


def type_hash(msgtype: str, typestore: Typestore | None = None) -> str:
    """The ``RIHS01_<sha256>`` type hash of ``msgtype`` ('pkg/msg/Name'): from the installed
    package's type description file, else computed by the typestore; '' when neither knows
    the type."""
    parts = _split(msgtype)
    path = None if parts is None else _interface_file(*parts, '.json')
    if path is not None:
        try:
            for entry in json.loads(path.read_text())['type_hashes']:
                if entry['type_name'] == msgtype:
                    return str(entry['hash_string'])
        except (OSError, ValueError, KeyError, TypeError):
            pass  # an unreadable description: fall back to the typestore
    if typestore is not None and msgtype in typestore.fielddefs:
        return typestore.hash_rihs01(msgtype)
    return ''


def _msg_dependencies(text: str, package: str) -> list[str]:
    found = set()
    for match in _FIELD_TYPE.finditer(text):
        name = match[1]
        if name in _PRIMITIVES:
            continue
        found.add(name if '/' in name else f'{package}/{name}')
    return sorted(found)


def _installed_definition(msgtype: str) -> str | None:
    """rosbag2's full text for ``msgtype`` from installed .msg files, None if one is missing."""
    seen: set[str] = set()

    def text_of(name: str, depth: int) -> str | None:
        parts = _split(name)
        if parts is None or depth <= 0:
            return None
        path = _interface_file(*parts, '.msg')
        if path is None:
            return None
        text = path.read_text()
        out = text
        for dep in _msg_dependencies(text, parts[0]):
            if dep in seen:
                continue
            seen.add(dep)
            body = text_of(dep, depth - 1)
            if body is None:
                return None
            out += f'\n{_DELIMITER}MSG: {dep}\n{body}'
        return out

    return text_of(msgtype, 50)


def message_definition(msgtype: str, typestore: Typestore | None = None) -> tuple[str, str]:
    """(full definition text, schema encoding) of ``msgtype`` for an MCAP schema: rosbag2's
    ``ros2msg`` text from the installed .msg files, else the typestore's own generated text
    (``ros2msg``, or ``ros2idl`` for IDL-only types). ('', '') when neither has the type."""
    text = _installed_definition(msgtype)
    if text is not None:
        return text, 'ros2msg'
    if typestore is not None and msgtype in typestore.fielddefs:
        text, _ = typestore.generate_msgdef(msgtype, ros_version=2)
        return text, 'ros2idl' if text.startswith(_DELIMITER + 'IDL: ') else 'ros2msg'
    return '', ''


def bag_info(
    *,
    storage: str,
    files: Sequence[tuple[str, int, int, int]],
    topics: Iterable[tuple[str, str, Sequence[Mapping], str, int]],
    custom_data: Mapping[str, str] | None = None,
) -> dict:
    """The ``rosbag2_bagfile_information`` mapping, keys in Jazzy's order.

    ``files``: (relative path, start ns, duration ns, message count) per storage file;
    ``topics``: (name, type, offered QoS profiles, type hash, message count) per topic.
    """
    files = list(files)
    start = min((f[1] for f in files if f[3]), default=0)
    end = max((f[1] + f[2] for f in files if f[3]), default=0)
    return {
        'version': METADATA_VERSION,
        'storage_identifier': storage,
        'duration': {'nanoseconds': max(0, end - start)},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(f[3] for f in files),
        'topics_with_message_count': [
            {
                'topic_metadata': {
                    'name': name,
                    'type': msgtype,
                    'serialization_format': 'cdr',
                    'offered_qos_profiles': [dict(p) for p in qos],
                    'type_description_hash': rihs01,
                },
                'message_count': count,
            }
            for name, msgtype, qos, rihs01, count in topics
        ],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [f[0] for f in files],
        'files': [
            {
                'path': path,
                'starting_time': {'nanoseconds_since_epoch': first},
                'duration': {'nanoseconds': span},
                'message_count': count,
            }
            for path, first, span, count in files
        ],
        # yaml-cpp writes an empty map as null
        'custom_data': dict(custom_data) if custom_data else None,
        'ros_distro': JAZZY_DISTRO,
    }


def dump_bag_info(info: Mapping, *, outer: bool) -> str:
    """YAML of `bag_info`'s mapping: with the outer ``rosbag2_bagfile_information`` key for
    metadata.yaml (``outer=True``), without it for the MCAP ``serialized_metadata``."""
    doc = {'rosbag2_bagfile_information': dict(info)} if outer else dict(info)
    return yaml.dump(doc, Dumper=_Dumper, sort_keys=False, default_flow_style=False)
