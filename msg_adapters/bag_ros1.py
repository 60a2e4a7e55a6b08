"""ROS 1 messages (as rosbags deserialises them from a .bag) -> the ROS 2 Jazzy equivalents.

rosbags names ROS 1 types the ROS 2 way ('sensor_msgs/msg/CameraInfo') and gives ROS 1 time as
builtin_interfaces/msg/Time (sec, nanosec), so most types differ from Jazzy only in details:
``std_msgs/Header`` has ``seq``, ``sensor_msgs/CameraInfo`` spells ``D K R P`` in capitals.
`to_jazzy` copies a message field by field into the Jazzy type of the same name: a field is
taken from the ROS 1 field of the same name, else of the same name in another case
(``K`` -> ``k``); ROS 1 fields Jazzy lacks (``seq``) are dropped; Jazzy fields the ROS 1 type
lacks get their zero value. Used by the replay, which publishes ROS 1 bags to a ROS 2 node.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from rosbags.interfaces import Nodetype
from rosbags.typesys.store import Typestore

from msg_adapters.bag_common import BagError

__all__ = ['convert_message', 'to_jazzy']

_NUMPY = {
    'bool': np.bool_,
    'byte': np.uint8,
    'char': np.uint8,
    'int8': np.int8,
    'uint8': np.uint8,
    'int16': np.int16,
    'uint16': np.uint16,
    'int32': np.int32,
    'uint32': np.uint32,
    'int64': np.int64,
    'uint64': np.uint64,
    'float32': np.float32,
    'float64': np.float64,
}


def to_jazzy(msg: Any, store: Typestore) -> Any:
    """The message of `store` (a Jazzy typestore) with the content of ROS 1 message `msg`."""
    return convert_message(msg, store)


def convert_message(msg: Any, store: Typestore) -> Any:
    """`msg` copied into the type of the same name in `store`, by the rules above; works the
    other way too (Jazzy -> a ROS 1 store: ``seq`` becomes 0, ``k`` fills ``K``)."""
    msgtype = getattr(msg, '__msgtype__', None)
    if not isinstance(msgtype, str):
        raise BagError(f'{type(msg).__name__} is not a rosbags message (no __msgtype__)')
    if msgtype not in store.fielddefs:
        raise BagError(f'type {msgtype!r} has no equivalent of that name in the target typestore')
    return _convert(msg, msgtype, store)


def _convert(msg: Any, msgtype: str, store: Typestore) -> Any:
    _, fields = store.fielddefs[msgtype]
    have = {name.lower(): name for name in getattr(msg, '__dataclass_fields__', {})}
    values = {}
    for name, desc in fields:
        source = name if hasattr(msg, name) else have.get(name.lower())
        if source is None or not hasattr(msg, source):
            values[name] = _zero(desc, store)
        else:
            values[name] = _value(getattr(msg, source), desc, store, f'{msgtype}.{name}')
    return store.types[msgtype](**values)


def _value(value: Any, desc: tuple, store: Typestore, where: str) -> Any:
    kind, spec = desc
    if kind == Nodetype.BASE:
        base = spec[0]
        if base == 'string':
            return str(value)
        if base == 'bool':
            return bool(value)
        return float(value) if base.startswith('float') else int(value)
    if kind == Nodetype.NAME:
        return _convert(value, spec, store)
    sub, _ = spec  # ARRAY or SEQUENCE
    if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY:
        return np.asarray(value, dtype=_NUMPY[sub[1][0]])
    return [_value(item, sub, store, where) for item in value]


def _zero(desc: tuple, store: Typestore) -> Any:
    kind, spec = desc
    if kind == Nodetype.BASE:
        base = spec[0]
        if base == 'string':
            return ''
        if base == 'bool':
            return False
        return 0.0 if base.startswith('float') else 0
    if kind == Nodetype.NAME:
        _, fields = store.fielddefs[spec]
        return store.types[spec](**{name: _zero(d, store) for name, d in fields})
    sub, length = spec
    if kind == Nodetype.ARRAY:
        if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY:
            return np.zeros(length, dtype=_NUMPY[sub[1][0]])
        return [_zero(sub, store) for _ in range(length)]
    if sub[0] == Nodetype.BASE and sub[1][0] in _NUMPY:
        return np.zeros(0, dtype=_NUMPY[sub[1][0]])
    return []
