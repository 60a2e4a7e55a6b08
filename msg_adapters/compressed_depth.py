"""compressed_depth_image_transport's wire format ('16UC1; compressedDepth png').

``data`` is a 12-byte ConfigHeader ``{int32 format; float32 depthParam[2]}`` (little-endian,
as written by x86/ARM publishers) followed by a PNG. For 16UC1 the PNG holds depth in
millimetres. For 32FC1 it holds quantised inverse depth ``v = A / depth_m + B`` with
``A = q (q + 1)`` and ``B = 1 - A / depth_max_m`` (q: depth_quantization), ``v = 0`` invalid;
the header's depthParam carries (A, B).
"""

import struct

import numpy as np

from msg_adapters.errors import AdapterError

CONFIG_HEADER = struct.Struct('<iff')  # format (0 = INV_DEPTH), depthQuantA, depthQuantB
INV_DEPTH = 0
DEFAULT_DEPTH_MAX_M = 10.0
DEFAULT_DEPTH_QUANTIZATION = 100.0


def split_header(data: np.ndarray, label: str) -> tuple[float, float, np.ndarray]:
    """(depth_quant_a, depth_quant_b, png bytes) of a compressedDepth payload."""
    if len(data) < CONFIG_HEADER.size:
        raise AdapterError(
            f'{label}: {len(data)} bytes is shorter than the {CONFIG_HEADER.size}-byte '
            'compressedDepth ConfigHeader'
        )
    _, quant_a, quant_b = CONFIG_HEADER.unpack(data[: CONFIG_HEADER.size].tobytes())
    return quant_a, quant_b, data[CONFIG_HEADER.size :]


def pack_header(quant_a: float = 0.0, quant_b: float = 0.0) -> bytes:
    return CONFIG_HEADER.pack(INV_DEPTH, quant_a, quant_b)


def quantisation(depth_max_m: float, depth_quantization: float) -> tuple[float, float]:
    """(A, B) of the inverse-depth quantisation, as the image_transport publisher sets them."""
    quant_a = depth_quantization * (depth_quantization + 1.0)
    return quant_a, 1.0 - quant_a / depth_max_m


def inverse_depth_to_m(values: np.ndarray, quant_a: float, quant_b: float) -> np.ndarray:
    """(H, W) uint16 quantised inverse depth -> float32 metres, NaN where v = 0 or invalid."""
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        depth_m = (np.float32(quant_a) / (values.astype(np.float32) - np.float32(quant_b))).astype(
            np.float32, copy=False
        )
    depth_m[(values == 0) | ~((depth_m > 0) & (depth_m < np.inf))] = np.nan
    return depth_m


def m_to_inverse_depth(depth_m: np.ndarray, quant_a: float, quant_b: float, depth_max_m: float):
    """float metres -> uint16 quantised inverse depth; 0 beyond depth_max_m or invalid."""
    depth = np.asarray(depth_m, dtype=np.float64)
    with np.errstate(divide='ignore', invalid='ignore', over='ignore'):
        values = np.rint(quant_a / depth + quant_b)
        valid = np.isfinite(depth) & (depth > 0) & (depth <= depth_max_m)
        values = np.clip(np.where(valid, values, 0), 0, 65535)
    values[valid & (values < 1)] = 1
    return values.astype(np.uint16)
