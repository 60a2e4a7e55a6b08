"""builtin_interfaces/Time <-> integer nanoseconds."""

import numbers
import operator

from msg_adapters.errors import AdapterError
from msg_adapters.factory import new_message
from msg_adapters.fields import get_field, has_field

NS_PER_S = 1_000_000_000
_INT32_MIN, _INT32_MAX = -(2**31), 2**31 - 1


def stamp_to_ns(stamp) -> int:
    """Nanoseconds of a Time (or of anything with a ``stamp``, such as a Header).

    ROS 2 and rosbags (ROS 1 bags too) name the fields ``sec``/``nanosec``; ROS 1's genpy
    messages ``secs``/``nsecs``: both are read. A ROS 1 header's ``seq`` is ignored."""
    if has_field(stamp, 'stamp') and not (has_field(stamp, 'sec') or has_field(stamp, 'secs')):
        stamp = get_field(stamp, 'stamp', 'Header')
    if has_field(stamp, 'secs') and not has_field(stamp, 'sec'):
        sec = get_field(stamp, 'secs', 'Time')
        nanosec = get_field(stamp, 'nsecs', 'Time')
    else:
        sec = get_field(stamp, 'sec', 'Time')
        nanosec = get_field(stamp, 'nanosec', 'Time')
    for name, value in (('sec', sec), ('nanosec', nanosec)):
        if isinstance(value, bool) or not isinstance(value, numbers.Integral):
            raise AdapterError(f'Time.{name}: expected an integer, found {value!r}')
    if not 0 <= nanosec < NS_PER_S:
        raise AdapterError(f'Time.nanosec: {nanosec} is outside [0, {NS_PER_S})')
    return int(sec) * NS_PER_S + int(nanosec)


def ns_to_stamp(ns: int, types=None):
    """builtin_interfaces/Time for `ns` nanoseconds (rclpy class, or rosbags when `types`)."""
    if isinstance(ns, bool) or not isinstance(ns, numbers.Integral):
        raise AdapterError(f'stamp_ns: expected an integer number of nanoseconds, found {ns!r}')
    sec, nanosec = divmod(operator.index(ns), NS_PER_S)
    if not _INT32_MIN <= sec <= _INT32_MAX:
        raise AdapterError(f'stamp_ns: {ns} does not fit a Time (sec {sec} outside int32)')
    return new_message(types, 'builtin_interfaces/msg/Time', sec=sec, nanosec=nanosec)
