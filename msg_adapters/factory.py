"""One place that builds either rclpy or rosbags messages from the same field values.

``types=None`` selects the rclpy message classes (``sensor_msgs.msg.Image`` ...; importing them
does not import rclpy). Otherwise `types` is a rosbags Typestore, e.g.
``get_typestore(Stores.ROS2_JAZZY)``; its dataclasses need every field, so the ones a builder
leaves out are filled with ROS defaults from the typestore's field definitions.
"""

import array
import importlib

import numpy as np

# rosbags Nodetype values (an IntEnum); compared as ints so this module needs no rosbags import
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4
_NUMPY_NAMES = {'byte': 'uint8', 'octet': 'uint8', 'char': 'uint8', 'bool': 'bool'}


def message_class(types, msgtype: str):
    """The class of 'pkg/msg/Name' in rclpy (types None) or in the rosbags typestore."""
    if types is None:
        package, _, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.msg'), name)
    return types.types[msgtype]


def new_message(types, msgtype: str, **fields):
    """An instance of `msgtype` with `fields` set and every other field at its default."""
    cls = message_class(types, msgtype)
    if types is not None:
        for name, node in types.fielddefs[msgtype][1]:
            if name not in fields:
                fields[name] = _rosbags_default(types, node)
    return cls(**fields)


def byte_sequence(types, data: np.ndarray):
    """A uint8[] field value: array('B') for rclpy, a uint8 numpy array for rosbags."""
    return _sequence(types, data, np.uint8, 'B')


def float64_sequence(types, values) -> object:
    """A float64[] (unbounded) field value: array('d') for rclpy, a numpy array for rosbags."""
    return _sequence(types, values, np.float64, 'd')


def _sequence(types, values, dtype, typecode: str):
    flat = np.ascontiguousarray(values, dtype=dtype).reshape(-1)
    if types is not None:
        return flat
    out = array.array(typecode)
    out.frombytes(memoryview(flat).cast('B'))
    return out


def _rosbags_default(types, node):
    kind, detail = node
    if kind == _BASE:
        return _base_default(detail[0])
    if kind == _NAME:
        return new_message(types, detail)
    sub_node, length = detail
    count = length if kind == _ARRAY else 0
    if sub_node[0] == _BASE and sub_node[1][0] not in ('string', 'wstring'):
        dtype = _NUMPY_NAMES.get(sub_node[1][0], sub_node[1][0])
        return np.zeros(count, dtype=dtype)
    return [_rosbags_default(types, sub_node) for _ in range(count)]


def _base_default(type_name: str):
    if type_name in ('string', 'wstring'):
        return ''
    if type_name == 'bool':
        return False
    if type_name.startswith('float'):
        return 0.0
    return 0
