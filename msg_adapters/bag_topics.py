"""Which topic of a recording plays which input role, for the replay and for training.

Roles and the node's own names (``msg_adapters.topics``): ``rgb`` (sensor_msgs/Image),
``rgb_compressed`` (CompressedImage jpeg/png), ``depth`` (Image 16UC1/32FC1, or CompressedImage
in ``compressedDepth`` format), ``info`` (CameraInfo), ``odom`` (Odometry), ``goal``
(PoseStamped), ``tf_static`` (TFMessage, the camera mount). A map is given as flags
(``role=/topic``) or as a small YAML file::

    topics:
      rgb: /oakd/rgb/image_raw/compressed   # an Image or a CompressedImage topic
      depth: /oakd/stereo/image_raw/compressedDepth
      info: /oakd/rgb/camera_info
      odom: /odom

A role not given keeps the node's name; matching ignores a leading '/'. An ``rgb`` topic whose
type is CompressedImage is read as ``rgb_compressed``.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Mapping
from pathlib import Path

import yaml

from msg_adapters import topics as names

__all__ = [
    'DEFAULT_TOPICS',
    'ROLE_TYPES',
    'TopicMapError',
    'camera_like_topics',
    'load_topic_map',
    'parse_topic_flags',
    'resolve_roles',
]

DEFAULT_TOPICS = {
    'rgb': names.TOPIC_RGB,
    'rgb_compressed': names.TOPIC_RGB_COMPRESSED,
    'depth': names.TOPIC_DEPTH,
    'info': names.TOPIC_CAMERA_INFO,
    'odom': names.TOPIC_ODOM,
    'goal': names.TOPIC_GOAL,
    'tf_static': '/tf_static',
}
IMAGE = 'sensor_msgs/msg/Image'
COMPRESSED = 'sensor_msgs/msg/CompressedImage'
ROLE_TYPES = {
    'rgb': (IMAGE, COMPRESSED),
    'rgb_compressed': (COMPRESSED,),
    'depth': (IMAGE, COMPRESSED),
    'info': ('sensor_msgs/msg/CameraInfo',),
    'odom': ('nav_msgs/msg/Odometry',),
    'goal': ('geometry_msgs/msg/PoseStamped',),
    'tf_static': ('tf2_msgs/msg/TFMessage',),
}
_CAMERA_WORDS = re.compile(r'image|camera|cam\b|rgb|color|colour|depth|compressed', re.I)


class TopicMapError(ValueError):
    """A topic map flag or file is malformed; the text names the entry."""


def parse_topic_flags(items: Iterable[str]) -> dict[str, str]:
    """['rgb=/cam/image', 'odom=/odom'] -> {'rgb': '/cam/image', 'odom': '/odom'}."""
    out = {}
    for item in items:
        role, sep, topic = str(item).partition('=')
        role = role.strip().replace('-', '_')
        if not sep or not topic.strip():
            raise TopicMapError(
                f'topic flag {item!r} is not ROLE=TOPIC (roles {list(ROLE_TYPES)})'
            )
        if role not in ROLE_TYPES:
            raise TopicMapError(f'topic flag {item!r}: unknown role {role!r} ({list(ROLE_TYPES)})')
        out[role] = topic.strip()
    return out


def load_topic_map(path: str | Path) -> dict[str, str]:
    """The ``topics:`` mapping of a YAML file (see the module docstring)."""
    try:
        data = yaml.safe_load(Path(path).read_text())
    except (OSError, yaml.YAMLError) as err:
        raise TopicMapError(f'topic map {path}: {" ".join(str(err).split())}') from None
    table = data.get('topics', data) if isinstance(data, dict) else None
    if not isinstance(table, Mapping):
        raise TopicMapError(f'topic map {path}: expected a mapping "topics: {{role: topic}}"')
    return parse_topic_flags(f'{k}={v}' for k, v in table.items())


def _norm(topic: str) -> str:
    return topic.lstrip('/')


def resolve_roles(
    bag_topics: Mapping[str, str], overrides: Mapping[str, str] | None = None
) -> tuple[dict[str, str], list[str]]:
    """({role: bag topic} for the roles found in the bag, [problems]).

    `bag_topics` is {topic: msgtype} of the bag. A role given in `overrides` must exist in the
    bag with a fitting type (else a problem names it); a role not given is looked up under its
    default name. An ``rgb`` override of type CompressedImage becomes ``rgb_compressed``.
    """
    overrides = dict(overrides or {})
    by_norm = {_norm(t): t for t in bag_topics}
    found: dict[str, str] = {}
    problems: list[str] = []
    for role in ROLE_TYPES:
        wanted = overrides.get(role, DEFAULT_TOPICS[role])
        topic = by_norm.get(_norm(wanted))
        if topic is None:
            if role in overrides:
                problems.append(f'{role}: topic {wanted!r} is not in the bag')
            continue
        msgtype = bag_topics[topic]
        if msgtype not in ROLE_TYPES[role]:
            expected = ' or '.join(ROLE_TYPES[role])
            problems.append(f'{role}: topic {topic!r} has type {msgtype}, expected {expected}')
            continue
        if role == 'rgb' and msgtype == COMPRESSED:
            found['rgb_compressed'] = topic
        else:
            found[role] = topic
    return found, problems


def camera_like_topics(bag_topics: Mapping[str, str], used: Iterable[str] = ()) -> list[str]:
    """Bag topics that look like camera topics (image types, or camera words in the name),
    other than `used`, as 'topic (type)' lines."""
    used_norm = {_norm(t) for t in used}
    out = []
    for topic, msgtype in sorted(bag_topics.items()):
        if _norm(topic) in used_norm:
            continue
        if msgtype in (IMAGE, COMPRESSED, 'sensor_msgs/msg/CameraInfo') or (
            _CAMERA_WORDS.search(topic) and msgtype.startswith('sensor_msgs/')
        ):
            out.append(f'{topic} ({msgtype})')
    return out
