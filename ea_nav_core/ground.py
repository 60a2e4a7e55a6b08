"""Ground plane by RANSAC and heights above it (base frame, metres).

A plane is the pair ``(normal (3,), d)`` with ``normal . p + d = 0``, ``normal`` a unit vector
pointing up (``normal[2] > 0``), so ``normal . p + d`` is the signed height of ``p`` above the
ground.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ['as_generator', 'fit_ground_ransac', 'ground_height', 'height_above_ground']


def as_generator(rng) -> np.random.Generator:
    """A numpy Generator from a Generator, an int seed, or None (seed 0: deterministic)."""
    if isinstance(rng, np.random.Generator):
        return rng
    if rng is None:
        return np.random.default_rng(0)
    if isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
        return np.random.default_rng(int(rng))
    raise ValueError(f'rng must be a numpy Generator, an int seed or None, got {rng!r}')


def _refine(points: np.ndarray, normal: np.ndarray, d: float, threshold_m: float):
    """Least-squares plane (SVD) through the points within ``threshold_m`` of a plane."""
    inliers = np.abs(points @ normal + d) <= threshold_m
    if inliers.sum() < 3:
        return normal, d, inliers
    p = points[inliers]
    centre = p.mean(axis=0)
    q = p - centre
    _, vecs = np.linalg.eigh(q.T @ q)  # ascending eigenvalues: the first is the normal
    n = vecs[:, 0]
    if n[2] < 0.0:
        n = -n
    return n, float(-n @ centre), inliers


def fit_ground_ransac(
    points,
    rng=None,
    *,
    n_iterations: int = 64,
    threshold_m: float = 0.03,
    max_tilt_rad: float = math.radians(30.0),
    max_offset_m: float | None = None,
    max_points: int = 1024,
):
    """Dominant ground plane of an (N, 3) base-frame cloud: ``(normal (3,), d)``, normal up.

    RANSAC over ``n_iterations`` random point triplets (drawn from ``rng``: a Generator, a seed,
    or None for seed 0), scored on at most ``max_points`` points sampled from the cloud. Only
    planes tilted less than ``max_tilt_rad`` from horizontal are candidates (walls are never
    the ground), and, when ``max_offset_m`` is given, only planes passing within that height of
    the base origin (a table top is never the ground). The winner is refined twice by least
    squares over the points within ``threshold_m`` of it (the sample, then up to
    ``8 * max_points`` points). Raises ``ValueError`` when fewer than 3 finite points are
    given or no candidate plane passes the limits.
    """
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'points must be (N, 3), got {p.shape}')
    if n_iterations < 1 or threshold_m <= 0.0 or max_points < 3:
        raise ValueError(
            'ground fit: n_iterations >= 1, threshold_m > 0 and max_points >= 3 '
            f'required, got {n_iterations}, {threshold_m}, {max_points}'
        )
    gen = as_generator(rng)
    # At most 8 x max_points points (drawn with replacement) enter the fit at all: the
    # least-squares error on them is far below the inlier band, and a fused cloud holds
    # tens of thousands. Their first max_points score the hypotheses.
    big = p if len(p) <= 8 * max_points else p[gen.integers(0, len(p), 8 * max_points)]
    big = big[np.all(np.isfinite(big), axis=1)]
    if len(big) < 3 and len(big) < len(p):
        big = p[np.all(np.isfinite(p), axis=1)]
    if len(big) < 3:
        raise ValueError(f'ground fit needs at least 3 finite points, got {len(big)}')
    if len(big) <= max_points:
        sample = big
    elif len(big) < len(p):
        sample = big[:max_points]
    else:
        sample = big[gen.integers(0, len(big), max_points)]
    idx = gen.integers(0, len(sample), size=(n_iterations, 3))
    a, b, c = sample[idx[:, 0]], sample[idx[:, 1]], sample[idx[:, 2]]
    normals = np.cross(b - a, c - a)  # (I, 3)
    norm = np.linalg.norm(normals, axis=1)
    ok = norm > 1e-9
    normals = normals / np.where(ok, norm, 1.0)[:, None]
    normals *= np.where(normals[:, 2] < 0.0, -1.0, 1.0)[:, None]
    d = -np.einsum('ij,ij->i', normals, a)
    ok &= normals[:, 2] >= math.cos(max_tilt_rad)
    if max_offset_m is not None:
        ok &= np.abs(d) <= max_offset_m
    if not ok.any():
        raise ValueError(
            'ground fit: no plane within max_tilt_rad '
            f'{max_tilt_rad:.3f} rad (and max_offset_m {max_offset_m}) of the '
            'expected floor; check the camera mount (height, pitch)'
        )
    # Scored in float32: 1 mm resolution is plenty for a 3 cm band, and it is 4x faster.
    residual = np.abs(
        sample.astype(np.float32) @ normals.astype(np.float32).T + d.astype(np.float32)
    )  # (S, I)
    score = np.where(ok, np.count_nonzero(residual <= threshold_m, axis=0), -1)
    best = int(np.argmax(score))
    normal, offset, _ = _refine(sample, normals[best], float(d[best]), threshold_m)
    normal, offset, _ = _refine(big, normal, offset, threshold_m)
    return normal, offset


def _plane(plane) -> tuple[np.ndarray, float]:
    try:
        normal, d = plane
    except (TypeError, ValueError):
        raise ValueError(f'ground plane must be (normal (3,), d), got {plane!r}') from None
    normal = np.asarray(normal, dtype=np.float64).reshape(-1)
    if normal.shape != (3,) or not np.all(np.isfinite(normal)) or not math.isfinite(float(d)):
        raise ValueError(f'ground plane normal must be a finite 3-vector, got {normal}')
    length = float(np.linalg.norm(normal))
    if length < 1e-9:
        raise ValueError('ground plane normal has zero length')
    return normal / length, float(d) / length


def height_above_ground(points, plane) -> np.ndarray:
    """(N,) signed height in metres of base-frame points above ``plane = (normal, d)``."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'points must be (N, 3), got {p.shape}')
    normal, d = _plane(plane)
    if normal[2] < 0.0:
        normal, d = -normal, -d
    return p @ normal + d


def ground_height(points, ground=None) -> np.ndarray:
    """(N,) height above the ground, where ``ground`` is None (the base frame's z = 0), a
    float (the floor's z in the base frame, metres) or a plane ``(normal, d)``."""
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f'points must be (N, 3), got {p.shape}')
    if ground is None:
        return p[:, 2].copy()
    if isinstance(ground, (int, float, np.floating, np.integer)) and not isinstance(ground, bool):
        if not math.isfinite(float(ground)):
            raise ValueError(f'ground height must be finite, got {ground!r}')
        return p[:, 2] - float(ground)
    return height_above_ground(p, ground)
