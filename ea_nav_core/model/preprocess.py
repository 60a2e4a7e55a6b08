"""Camera images -> model tensors; training and the policy share these so both see the same."""

from __future__ import annotations

import cv2
import numpy as np

__all__ = ['preprocess_rgb', 'preprocess_depth']


def preprocess_rgb(rgb: np.ndarray, size: int) -> np.ndarray:
    """(h, w, 3) uint8 RGB -> (3, size, size) float32 in [0, 1] (area resize, no crop)."""
    rgb = np.asarray(rgb)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise ValueError(f'rgb must be (h, w, 3) uint8, got {rgb.shape} {rgb.dtype}')
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise ValueError(f'rgb is empty: {rgb.shape}')
    if rgb.shape[:2] != (size, size):
        rgb = cv2.resize(rgb, (size, size), interpolation=cv2.INTER_AREA)
    return np.ascontiguousarray(rgb.transpose(2, 0, 1), dtype=np.float32) / 255.0


def preprocess_depth(depth_m: np.ndarray, size: int) -> np.ndarray:
    """(h, w) float metres, NaN / inf / <= 0 invalid -> (1, size, size) float32, NaN invalid.

    Nearest-neighbour resize, so valid and invalid pixels are never blended.
    """
    depth = np.asarray(depth_m, dtype=np.float32)
    if depth.ndim != 2 or depth.shape[0] == 0 or depth.shape[1] == 0:
        raise ValueError(f'depth_m must be a non-empty (h, w) array in metres, got {depth.shape}')
    depth = np.where(np.isfinite(depth) & (depth > 0), depth, np.nan).astype(np.float32)
    if depth.shape != (size, size):
        depth = cv2.resize(depth, (size, size), interpolation=cv2.INTER_NEAREST)
    return depth[None]
