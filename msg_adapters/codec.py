"""Guarded cv2.imdecode: the declared size is checked before OpenCV allocates anything."""

import cv2
import numpy as np

from msg_adapters.errors import AdapterError
from msg_adapters.fields import MAX_SIDE_PX
from msg_adapters.image_headers import read_size

MAX_DECODED_PIXELS = 2**26  # 67 Mpx; an 8K frame is 33 Mpx


def decode_guarded(
    data: np.ndarray,
    flags: int,
    label: str,
    codec: str | None = None,
    max_pixels: int = MAX_DECODED_PIXELS,
):
    """Decode a PNG/JPEG stream whose header declares a sane size; returns (image, codec).

    `codec`, when given, is the codec the message's ``format`` declared; the stream must match.
    ``max_pixels``: the most pixels the header may declare (checked before decoding).
    """
    found, width, height = read_size(data, label)
    if codec is not None and found != codec:
        raise AdapterError(f'{label}: format says {codec} but the bytes are a {found} stream')
    for name, side in (('width', width), ('height', height)):
        if side == 0 or side > MAX_SIDE_PX:
            raise AdapterError(
                f'{label}: {found} header declares {name} {side} px (accepted: 1..{MAX_SIDE_PX})'
            )
    if width * height > min(max_pixels, MAX_DECODED_PIXELS):
        raise AdapterError(
            f'{label}: {found} header declares {width} x {height} px, more than the '
            f'{min(max_pixels, MAX_DECODED_PIXELS)} px accepted'
        )
    try:
        image = cv2.imdecode(data, flags)
    except (cv2.error, MemoryError) as exc:
        raise AdapterError(f'{label}: {found} stream could not be decoded ({exc})') from None
    if image is None:
        raise AdapterError(f'{label}: {found} stream of {len(data)} bytes could not be decoded')
    if image.shape[:2] != (height, width):
        raise AdapterError(
            f'{label}: decoded {image.shape[1]} x {image.shape[0]} px but the {found} header '
            f'declares {width} x {height}'
        )
    return image, found
