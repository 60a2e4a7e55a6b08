"""sensor_msgs/CameraInfo -> 3x3 intrinsic matrix (camera optical frame, pixels)."""

import numpy as np

from msg_adapters.errors import AdapterError
from msg_adapters.fields import get_field, has_field


def camera_info_to_intrinsics(msg) -> np.ndarray:
    """(3, 3) float64 K = [[fx, 0, cx], [0, fy, cy], [0, 0, 1]] from ``k`` (row-major).

    ROS 1 CameraInfo spells the field ``K`` (and ``D``, ``R``, ``P``); it is read the same.
    Raises AdapterError on anything but 9 finite values with fx, fy > 0 (an all-zero ``k`` is
    what an uncalibrated driver publishes).
    """
    name = 'K' if has_field(msg, 'K') and not has_field(msg, 'k') else 'k'
    raw = get_field(msg, name, 'CameraInfo')
    if isinstance(raw, (str, bytes)):
        raise AdapterError(f'CameraInfo.{name}: expected 9 numbers, found a {type(raw).__name__}')
    try:
        k = np.array(raw, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError, OverflowError):
        raise AdapterError(f'CameraInfo.{name}: expected 9 numbers, found {raw!r}') from None
    if k.size != 9:
        raise AdapterError(f'CameraInfo.{name}: expected 9 values, found {k.size}')
    if not np.all(np.isfinite(k)):
        raise AdapterError(f'CameraInfo.{name}: contains non-finite values {k.tolist()}')
    K = k.reshape(3, 3)
    if not (K[0, 0] > 0 and K[1, 1] > 0):
        raise AdapterError(
            f'CameraInfo.{name}: fx = {K[0, 0]} and fy = {K[1, 1]} must be > 0 '
            '(camera uncalibrated?)'
        )
    return K
