"""Duck-typed field access shared by the adapters; every failure becomes an AdapterError.

Messages are read by attribute name only, so rclpy message classes and rosbags dataclasses
(``get_typestore(Stores.ROS2_JAZZY)``) go through the same code.
"""

import array
import math
import numbers
import operator

import numpy as np

from msg_adapters.errors import AdapterError

MAX_SIDE_PX = 16384  # largest accepted image height or width [px]
UINT32_MAX = 2**32 - 1


def get_field(msg, path: str, where: str):
    """Return ``msg.<path>`` for a dotted path; `where` names the message type in errors."""
    value = msg
    for name in path.split('.'):
        try:
            value = getattr(value, name)
        except Exception:  # any failing read means a malformed message
            raise AdapterError(
                f'{where}.{path}: field is missing (got a {type(msg).__name__})'
            ) from None
    return value


def has_field(msg, name: str) -> bool:
    try:
        getattr(msg, name)
    except Exception:  # same rule as get_field
        return False
    return True


def as_uint(value, label: str, upper: int) -> int:
    """An integer in [0, upper]; bools and floats are rejected."""
    if isinstance(value, bool) or not isinstance(value, numbers.Integral):
        raise AdapterError(
            f'{label}: expected an integer, found {value!r} ({type(value).__name__})'
        )
    number = operator.index(value)
    if number < 0:
        raise AdapterError(f'{label}: {number} is negative')
    if number > upper:
        hint = ' (a negative size wrapped to uint32?)' if number > 2**31 else ''
        raise AdapterError(f'{label}: {number} exceeds the limit {upper}{hint}')
    return number


def as_side_px(value, label: str) -> int:
    """An image height or width in [1, MAX_SIDE_PX] pixels."""
    number = as_uint(value, label, MAX_SIDE_PX)
    if number == 0:
        raise AdapterError(f'{label}: 0 (an empty image)')
    return number


def as_str(value, label: str) -> str:
    if not isinstance(value, str):
        raise AdapterError(f'{label}: expected a string, found {type(value).__name__}')
    return value


def as_finite_float(value, label: str) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise AdapterError(f'{label}: expected a number, found {value!r} ({type(value).__name__})')
    number = float(value)
    if not math.isfinite(number):
        raise AdapterError(f'{label}: {number} is not finite')
    return number


def as_bytes(value, label: str) -> np.ndarray:
    """A 1-D uint8 view of a message's ``data`` without copying where the buffer allows.

    rclpy gives ``array.array('B')``, rosbags a uint8 numpy array; bytes, bytearray, memoryview
    and lists of ints in [0, 255] are accepted too.
    """
    if isinstance(value, np.ndarray):
        if value.dtype != np.uint8:
            raise AdapterError(f'{label}: expected uint8 data, found dtype {value.dtype}')
        return value.reshape(-1)
    if isinstance(value, array.array) and value.typecode != 'B':
        raise AdapterError(f"{label}: expected array('B'), found typecode {value.typecode!r}")
    if isinstance(value, (bytes, bytearray, memoryview, array.array)):
        try:
            return np.frombuffer(value, dtype=np.uint8)
        except (TypeError, ValueError, BufferError) as exc:
            raise AdapterError(f'{label}: not a contiguous byte buffer ({exc})') from None
    if isinstance(value, (list, tuple)):
        try:
            numbers_ = np.asarray(value, dtype=np.int64).reshape(-1)
        except (TypeError, ValueError, OverflowError):
            raise AdapterError(
                f'{label}: a {type(value).__name__} that is not all integers'
            ) from None
        if numbers_.size and (numbers_.min() < 0 or numbers_.max() > 255):
            raise AdapterError(f'{label}: byte values outside [0, 255]')
        return numbers_.astype(np.uint8)
    raise AdapterError(f'{label}: expected bytes-like data, found {type(value).__name__}')
