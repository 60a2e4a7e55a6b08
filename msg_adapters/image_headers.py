"""Image size read from PNG (IHDR) and JPEG (SOF) headers, before anything is decoded.

Reading the declared size first lets the decoders refuse decompression bombs (a few kB of
PNG that would inflate to gigabytes) without handing them to OpenCV.
"""

import struct

import numpy as np

from msg_adapters.errors import AdapterError

PNG_SIGNATURE = b'\x89PNG\r\n\x1a\n'
JPEG_SOI = b'\xff\xd8'
# SOF0..SOF15 carry the frame size; 0xC4 (DHT), 0xC8 (JPG) and 0xCC (DAC) share the range.
_JPEG_SOF = frozenset(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}
_JPEG_STANDALONE = frozenset([0x01, *range(0xD0, 0xD8)])  # TEM, RST0..7: no length field
_JPEG_MAX_SEGMENTS = 512  # real files carry a few dozen segments before the frame header


def sniff_codec(data: np.ndarray) -> str | None:
    """'png', 'jpeg' or None from the magic bytes."""
    head = data[:8].tobytes()
    if head == PNG_SIGNATURE:
        return 'png'
    if head[:2] == JPEG_SOI:
        return 'jpeg'
    return None


def read_size(data: np.ndarray, label: str) -> tuple[str, int, int]:
    """(codec, width_px, height_px) from a PNG or JPEG byte stream; AdapterError otherwise."""
    codec = sniff_codec(data)
    if codec == 'png':
        return codec, *_png_size(data, label)
    if codec == 'jpeg':
        return codec, *_jpeg_size(memoryview(data), label)
    found = data[:8].tobytes().hex(' ') if len(data) else 'no bytes'
    raise AdapterError(f'{label}: neither a PNG nor a JPEG stream (starts with {found})')


def _png_size(data: np.ndarray, label: str) -> tuple[int, int]:
    if len(data) < 24 or data[12:16].tobytes() != b'IHDR':
        raise AdapterError(f'{label}: PNG stream of {len(data)} bytes has no IHDR header')
    width, height = struct.unpack('>II', data[16:24].tobytes())
    return width, height


def _jpeg_size(view: memoryview, label: str) -> tuple[int, int]:
    size = len(view)
    pos = 2
    for _ in range(_JPEG_MAX_SEGMENTS):
        while pos < size and view[pos] == 0xFF and pos + 1 < size and view[pos + 1] == 0xFF:
            pos += 1  # fill bytes before a marker
        if pos + 4 > size:
            break
        if view[pos] != 0xFF:
            raise AdapterError(f'{label}: corrupt JPEG, no marker at byte {pos}')
        marker = view[pos + 1]
        if marker in _JPEG_STANDALONE:
            pos += 2
            continue
        if marker in (0xD9, 0xDA):
            raise AdapterError(f'{label}: JPEG reaches image data without a frame (SOF) header')
        (length,) = struct.unpack_from('>H', view, pos + 2)
        if length < 2:
            raise AdapterError(f'{label}: corrupt JPEG segment length {length} at byte {pos}')
        if marker in _JPEG_SOF:
            if pos + 9 > size:
                break
            height, width = struct.unpack_from('>HH', view, pos + 5)
            return width, height
        pos += 2 + length
    raise AdapterError(f'{label}: JPEG stream of {size} bytes has no frame (SOF) header')
