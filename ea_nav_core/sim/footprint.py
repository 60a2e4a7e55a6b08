"""Exact 2.5-D footprint geometry against boxes: overlap tests and clearance on the floor plan.

The MuJoCo contact check (``collision.py``) is the collision authority of the simulator; these
closed-form tests serve the expert's planner, which needs thousands of checks per plan.
Frames: world, x/y metres, yaw radians.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.sim.worlds import Box

__all__ = ['pack_boxes', 'footprint_overlaps', 'distance_to_boxes']


def pack_boxes(boxes: list[Box]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Floor-plan arrays of boxes: centres (M, 2), unit axes (M, 2, 2) and half sizes (M, 2)."""
    if not boxes:
        return np.zeros((0, 2)), np.zeros((0, 2, 2)), np.zeros((0, 2))
    centres = np.array([b.centre[:2] for b in boxes], np.float64)
    yaw = np.array([b.yaw for b in boxes])
    c, s = np.cos(yaw), np.sin(yaw)
    axes = np.stack([np.stack([c, s], -1), np.stack([-s, c], -1)], 1)
    halves = np.array([b.half_size[:2] for b in boxes], np.float64)
    return centres, axes, halves


def footprint_overlaps(boxes, poses: np.ndarray, length_m: float, width_m: float) -> np.ndarray:
    """(N,) bool: does a ``length_m`` x ``width_m`` rectangle at each (x, y, yaw) overlap a box?

    Separating-axis test of two oriented rectangles on the floor plan, all N poses against all
    M boxes at once; heights are not looked at (pass only the boxes relevant for the body).
    ``boxes`` is a list of ``Box`` or the output of ``pack_boxes``. Touching counts as overlap.
    """
    poses = np.atleast_2d(np.asarray(poses, np.float64))
    centres, b_axes, hb = boxes if isinstance(boxes, tuple) else pack_boxes(boxes)
    if len(centres) == 0 or len(poses) == 0:
        return np.zeros(len(poses), bool)
    ca, sa = np.cos(poses[:, 2]), np.sin(poses[:, 2])
    a_axes = np.stack([np.stack([ca, sa], -1), np.stack([-sa, ca], -1)], 1)  # (N, 2, 2)
    ha = np.array([length_m / 2.0, width_m / 2.0])
    d = centres[None, :, :] - poses[:, None, :2]  # (N, M, 2)
    # |a_i . b_j| for every pose / box pair: (N, M, 2, 2)
    cross = np.abs(np.einsum('nik,mjk->nmij', a_axes, b_axes))
    # on pose axis a_i: pose radius ha_i, box radius sum_j hb_j |a_i . b_j|
    ra_on_a = ha[None, None, :]
    rb_on_a = np.einsum('nmij,mj->nmi', cross, hb)
    da = np.abs(np.einsum('nmk,nik->nmi', d, a_axes))
    sep = np.any(da > ra_on_a + rb_on_a, axis=-1)
    # on box axis b_j: box radius hb_j, pose radius sum_i ha_i |a_i . b_j|
    ra_on_b = np.einsum('nmij,i->nmj', cross, ha)
    db = np.abs(np.einsum('nmk,mjk->nmj', d, b_axes))
    sep |= np.any(db > ra_on_b + hb[None, :, :], axis=-1)
    return ~np.all(sep, axis=1)


def distance_to_boxes(boxes: list[Box], points_xy: np.ndarray) -> np.ndarray:
    """(N,) distance in metres from each floor point to the nearest box footprint (0 inside).

    Points far from every box (or no boxes at all) get ``inf``.
    """
    p = np.atleast_2d(np.asarray(points_xy, np.float64))
    best = np.full(len(p), np.inf)
    for box in boxes:
        c, s = math.cos(box.yaw), math.sin(box.yaw)
        d = p - np.array(box.centre[:2])
        lx = np.abs(c * d[:, 0] + s * d[:, 1]) - box.half_size[0]
        ly = np.abs(-s * d[:, 0] + c * d[:, 1]) - box.half_size[1]
        out = np.hypot(np.maximum(lx, 0.0), np.maximum(ly, 0.0))
        np.minimum(best, out, out=best)
    return best
