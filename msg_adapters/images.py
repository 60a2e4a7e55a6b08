"""sensor_msgs/Image and CompressedImage -> numpy (RGB uint8, depth float32 metres).

A message with a ``format`` field is taken as a CompressedImage, one with ``encoding`` as an
Image. Raw images are read as strided views of ``data`` (``step`` padding and ``is_bigendian``
honoured) and copied once into the result; sizes are checked against ``len(data)`` before
anything is allocated: ``data`` must hold exactly ``height x step`` bytes (more is as
malformed as fewer: the header and the buffer disagree about the image).

``max_pixels`` bounds the work per message: an image whose header (raw fields, or the PNG IHDR /
JPEG SOF of a compressed stream) declares more pixels is refused before anything is decoded, so
a few kB of PNG cannot cost seconds of decoding. The default is the adapters' own sanity limit
(``codec.MAX_DECODED_PIXELS``); the node passes a tighter one.
"""

import numbers

import cv2
import numpy as np

from msg_adapters import compressed_depth
from msg_adapters.codec import MAX_DECODED_PIXELS, decode_guarded
from msg_adapters.errors import AdapterError
from msg_adapters.fields import (
    UINT32_MAX,
    as_bytes,
    as_side_px,
    as_str,
    as_uint,
    get_field,
    has_field,
)

# encoding -> (bytes per pixel, cv2 conversion to RGB or None)
_RGB_ENCODINGS = {
    'rgb8': (3, None),
    'bgr8': (3, cv2.COLOR_BGR2RGB),
    'rgba8': (4, cv2.COLOR_RGBA2RGB),
    'bgra8': (4, cv2.COLOR_BGRA2RGB),
    'mono8': (1, cv2.COLOR_GRAY2RGB),
}
# encoding -> (bytes per pixel, little-endian dtype); 16-bit encodings are millimetres
_DEPTH_ENCODINGS = {'16uc1': (2, '<u2'), 'mono16': (2, '<u2'), '32fc1': (4, '<f4')}
_DISPLAY_NAMES = {'16uc1': '16UC1', '32fc1': '32FC1'}
_MM_PER_M = np.float32(1000.0)
_CODECS = {'jpeg': 'jpeg', 'jpg': 'jpeg', 'png': 'png'}


def is_compressed(msg) -> bool:
    return has_field(msg, 'format') and not has_field(msg, 'encoding')


def image_to_rgb(msg, max_pixels: int = MAX_DECODED_PIXELS) -> np.ndarray:
    """(H, W, 3) uint8 RGB from an Image (rgb8, bgr8, rgba8, bgra8, mono8) or a
    CompressedImage (jpeg, png). Raises AdapterError naming the field on malformed input or
    on more than ``max_pixels`` pixels."""
    if is_compressed(msg):
        return _compressed_to_rgb(msg, max_pixels)
    rows, height, width, key, _ = _raw_rows(msg, _RGB_ENCODINGS, 'image_to_depth', max_pixels)
    channels, conversion = _RGB_ENCODINGS[key]
    pixels = rows.reshape(height, width, channels) if channels > 1 else rows
    if conversion is None:
        return np.array(pixels, dtype=np.uint8, order='C')
    return cv2.cvtColor(pixels, conversion)


def image_to_depth(msg, max_pixels: int = MAX_DECODED_PIXELS) -> np.ndarray:
    """(H, W) float32 depth in metres, NaN where invalid (0, NaN, inf, negative).

    Image: 16UC1 / mono16 in millimetres, 32FC1 in metres. CompressedImage: compressedDepth
    ('16UC1; compressedDepth png', '32FC1; compressedDepth') or a plain 16-bit PNG in mm.
    More than ``max_pixels`` pixels: AdapterError, before decoding.
    """
    if is_compressed(msg):
        return _compressed_to_depth(msg, max_pixels)
    rows, height, width, key, big_endian = _raw_rows(
        msg, _DEPTH_ENCODINGS, 'image_to_rgb', max_pixels
    )
    dtype = np.dtype(_DEPTH_ENCODINGS[key][1])
    if big_endian:
        dtype = dtype.newbyteorder('>')
    values = rows.view(dtype)  # (H, W), strided over the padded rows
    if dtype.kind == 'u':
        return _mm_to_m(values)
    depth_m = values.astype(np.float32)
    depth_m[~((depth_m > 0) & (depth_m < np.inf))] = np.nan
    return depth_m


def _mm_to_m(values_mm: np.ndarray) -> np.ndarray:
    depth_m = values_mm.astype(np.float32)
    depth_m /= _MM_PER_M  # division, not * 0.001: 1234 mm gives exactly float32(1.234)
    np.copyto(depth_m, np.nan, where=values_mm == 0)
    return depth_m


def _raw_rows(msg, encodings: dict, other_function: str, max_pixels: int):
    """((H, W * bpp) uint8 view of data, H, W, encoding key, big_endian) after every check."""
    encoding = as_str(get_field(msg, 'encoding', 'Image'), 'Image.encoding')
    key = encoding.strip().lower()
    if key not in encodings:
        hint = ''
        if key in _RGB_ENCODINGS or key in _DEPTH_ENCODINGS:
            hint = f'; use {other_function} for it'
        raise AdapterError(
            f'Image.encoding: {encoding!r} is not supported here '
            f'(supported: {", ".join(_DISPLAY_NAMES.get(k, k) for k in encodings)}){hint}'
        )
    bytes_per_px = encodings[key][0]
    height = as_side_px(get_field(msg, 'height', 'Image'), 'Image.height')
    width = as_side_px(get_field(msg, 'width', 'Image'), 'Image.width')
    step = as_uint(get_field(msg, 'step', 'Image'), 'Image.step', UINT32_MAX)
    row_bytes = width * bytes_per_px
    if step < row_bytes:
        raise AdapterError(
            f'Image.step: {step} is shorter than one row (width {width} x {bytes_per_px} '
            f'bytes = {row_bytes}) for encoding {encoding!r}'
        )
    big_endian = get_field(msg, 'is_bigendian', 'Image')
    if not isinstance(big_endian, numbers.Integral) or int(big_endian) not in (0, 1):
        raise AdapterError(f'Image.is_bigendian: expected 0 or 1, found {big_endian!r}')
    data = as_bytes(get_field(msg, 'data', 'Image'), 'Image.data')
    needed = height * step
    if len(data) != needed:
        word = 'less' if len(data) < needed else 'more'
        raise AdapterError(
            f'Image.data: {len(data)} bytes is {word} than height x step = {height} x {step} '
            f'= {needed}'
        )
    if height * width > max_pixels:
        raise AdapterError(
            f'Image.height x width: {width} x {height} = {width * height} px, more than the '
            f'{max_pixels} px accepted'
        )
    rows = data[:needed].reshape(height, step)[:, :row_bytes]
    return rows, height, width, key, bool(big_endian)


def _format_tokens(msg) -> tuple[str, list[str]]:
    fmt = as_str(get_field(msg, 'format', 'CompressedImage'), 'CompressedImage.format')
    return fmt, fmt.replace(';', ' ').lower().split()


def _compressed_to_rgb(msg, max_pixels: int) -> np.ndarray:
    fmt, tokens = _format_tokens(msg)
    if 'compresseddepth' in tokens:
        raise AdapterError(
            f'CompressedImage.format: {fmt!r} is a depth image; use image_to_depth for it'
        )
    codec = next((_CODECS[t] for t in tokens if t in _CODECS), None)
    if codec is None:
        raise AdapterError(f'CompressedImage.format: {fmt!r} names no supported codec (jpeg, png)')
    data = as_bytes(get_field(msg, 'data', 'CompressedImage'), 'CompressedImage.data')
    image, _ = decode_guarded(data, cv2.IMREAD_COLOR, 'CompressedImage.data', codec, max_pixels)
    # image_transport writes '<orig>; jpeg compressed bgr8': the stream was encoded from BGR,
    # so OpenCV gives BGR back. A stream encoded from RGB ('... compressed rgb8') needs no swap.
    payload = tokens[tokens.index('compressed') + 1] if 'compressed' in tokens[:-1] else 'bgr8'
    if payload.startswith('rgb'):
        return np.ascontiguousarray(image)
    return cv2.cvtColor(image, cv2.COLOR_BGR2RGB)


def _compressed_to_depth(msg, max_pixels: int) -> np.ndarray:
    fmt, tokens = _format_tokens(msg)
    label = 'CompressedImage.data'
    encoding = tokens[0] if tokens else ''
    if encoding not in _DEPTH_ENCODINGS:
        raise AdapterError(
            f'CompressedImage.format: {fmt!r} does not start with a depth encoding '
            f'(16UC1, mono16, 32FC1)'
        )
    if 'rvl' in tokens:
        raise AdapterError(f'CompressedImage.format: {fmt!r}: RVL depth is not supported, use png')
    data = as_bytes(get_field(msg, 'data', 'CompressedImage'), label)
    if 'compresseddepth' in tokens:
        quant_a, quant_b, data = compressed_depth.split_header(data, label)
    elif encoding != '32fc1' and 'png' in tokens:
        quant_a = quant_b = 0.0  # a plain 16-bit PNG from compressed_image_transport
    else:
        raise AdapterError(
            f'CompressedImage.format: {fmt!r} is neither compressedDepth nor a 16-bit png'
        )
    values, _ = decode_guarded(data, cv2.IMREAD_UNCHANGED, label, 'png', max_pixels)
    if values.dtype != np.uint16 or values.ndim != 2:
        raise AdapterError(
            f'{label}: depth PNG must be 16-bit single-channel, found {values.dtype} with '
            f'shape {values.shape}'
        )
    if encoding != '32fc1':
        return _mm_to_m(values)
    if not (np.isfinite(quant_a) and np.isfinite(quant_b)) or quant_a <= 0:
        raise AdapterError(
            f'{label}: compressedDepth header has invalid depthParam ({quant_a}, {quant_b})'
        )
    return compressed_depth.inverse_depth_to_m(values, quant_a, quant_b)
