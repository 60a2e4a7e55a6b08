"""rclpy messages <-> rosbags messages, through their common CDR bytes.

rclpy messages (sensor_msgs.msg.Image, ...) are what the node publishes and receives; rosbags
messages (dataclasses of a `rosbags` typestore) are what `msg_adapters.bags` reads and writes.
Both sides serialise to the same ROS 2 CDR bytes, so conversion is serialise on one side and
deserialise on the other; the type name ('sensor_msgs/msg/Image') links the two classes.
`bag_qos` turns an rclpy QoS profile into the offered-QoS entry a bag stores.
"""

from __future__ import annotations

import importlib
from functools import lru_cache
from typing import Any

from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

from msg_adapters.bag_jazzy import qos_profile

__all__ = [
    'CdrError',
    'bag_qos',
    'cdr_to_rclpy',
    'rclpy_message_class',
    'rclpy_to_cdr',
    'rclpy_to_rosbags',
    'rclpy_type_name',
    'rosbags_to_rclpy',
]


class CdrError(ValueError):
    """A message or type name could not be converted; the message names the type."""


@lru_cache(maxsize=1)
def _default_typestore() -> Typestore:
    return get_typestore(Stores.ROS2_JAZZY)


def rclpy_type_name(msg_or_class: Any) -> str:
    """'sensor_msgs/msg/Image' for sensor_msgs.msg.Image or an instance of it."""
    cls = msg_or_class if isinstance(msg_or_class, type) else type(msg_or_class)
    parts = cls.__module__.split('.')
    if len(parts) < 2 or parts[1] != 'msg' or not hasattr(cls, 'get_fields_and_field_types'):
        raise CdrError(
            f'{cls.__module__}.{cls.__name__} is not an rclpy message class (expected a class '
            f'from a <package>.msg module, such as sensor_msgs.msg.Image)'
        )
    return f'{parts[0]}/msg/{cls.__name__}'


@lru_cache(maxsize=256)
def rclpy_message_class(msgtype: str) -> type:
    """The rclpy class for 'pkg/msg/Name' (also accepts 'pkg/Name'), imported on demand."""
    parts = msgtype.split('/')
    if len(parts) == 2:
        parts = [parts[0], 'msg', parts[1]]
    if len(parts) != 3 or parts[1] != 'msg' or not all(parts):
        raise CdrError(f"msgtype {msgtype!r} is not of the form 'package/msg/Name'")
    package, _, name = parts
    try:
        module = importlib.import_module(f'{package}.msg')
    except ImportError as err:
        raise CdrError(
            f'msgtype {msgtype!r}: the Python package {package}.msg is not installed ({err})'
        ) from err
    cls = getattr(module, name, None)
    if not isinstance(cls, type):
        raise CdrError(f'msgtype {msgtype!r}: {package}.msg has no message {name!r}')
    return cls


def rclpy_to_cdr(msg: Any) -> tuple[str, bytes]:
    """(msgtype, CDR bytes) of an rclpy message, ready for `BagWriter.write_raw`."""
    msgtype = rclpy_type_name(msg)
    try:
        return msgtype, bytes(serialize_message(msg))
    except Exception as err:  # rclpy raises TypeError/ValueError for bad field values
        raise CdrError(f'cannot serialise rclpy {msgtype}: {type(err).__name__}: {err}') from err


def cdr_to_rclpy(msgtype: str, data: bytes) -> Any:
    """An rclpy message of type `msgtype` from CDR bytes (e.g. from `BagReader.iter_raw`)."""
    cls = rclpy_message_class(msgtype)
    try:
        return deserialize_message(bytes(data), cls)
    except Exception as err:
        raise CdrError(
            f'CDR bytes ({len(data)} B) do not deserialise as rclpy {msgtype}: '
            f'{type(err).__name__}: {err}'
        ) from err


def rclpy_to_rosbags(msg: Any, typestore: Typestore | None = None) -> Any:
    """The rosbags message (of `typestore`, default ROS 2 Jazzy) equal to rclpy `msg`."""
    store = typestore if typestore is not None else _default_typestore()
    msgtype, data = rclpy_to_cdr(msg)
    if msgtype not in store.fielddefs:
        raise CdrError(f'msgtype {msgtype!r} is not in the rosbags typestore; register it first')
    try:
        return store.deserialize_cdr(data, msgtype)
    except Exception as err:
        raise CdrError(
            f'rclpy {msgtype} does not match the typestore definition: {type(err).__name__}: {err}'
        ) from err


def rosbags_to_rclpy(msg: Any, typestore: Typestore | None = None) -> Any:
    """The rclpy message equal to rosbags `msg` (serialised with `typestore`, default Jazzy)."""
    store = typestore if typestore is not None else _default_typestore()
    msgtype = getattr(msg, '__msgtype__', None)
    if not isinstance(msgtype, str):
        raise CdrError(f'{type(msg).__name__} is not a rosbags message (no __msgtype__)')
    try:
        data = store.serialize_cdr(msg, msgtype)
    except Exception as err:
        raise CdrError(f'cannot serialise rosbags {msgtype}: {type(err).__name__}: {err}') from err
    return cdr_to_rclpy(msgtype, bytes(data))


def bag_qos(profile: Any) -> dict:
    """The offered-QoS entry rosbag2 Jazzy stores for an rclpy ``QoSProfile`` (history, depth,
    reliability, durability as Jazzy's strings; deadline, lifespan and lease as the infinite
    durations discovery reports for rclpy's defaults)."""
    return qos_profile(
        profile.reliability.name.lower(),
        profile.durability.name.lower(),
        int(profile.depth),
        profile.history.name.lower(),
    )
