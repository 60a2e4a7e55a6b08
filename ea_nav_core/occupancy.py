"""2-D occupancy grid of obstacle points and its clearance field (distance transform).

Grid convention: ``occupied[iy, ix]`` is the cell covering
``[x0 + ix * r, x0 + (ix + 1) * r) x [y0 + iy * r, y0 + (iy + 1) * r)`` with
``(x0, y0) = origin_xy`` and ``r = resolution_m``, in the frame the points are given in (base).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ['OccupancyGrid', 'as_obstacles_xy', 'clearance_field', 'dedupe_points']


def as_obstacles_xy(points, name: str = 'obstacles_xy') -> np.ndarray:
    """(M, 2) float64 obstacle points, checked (``ValueError`` naming ``name``); empty: (0, 2)."""
    p = np.asarray(points, dtype=np.float64)
    if p.size == 0:
        return np.zeros((0, 2))
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f'{name} must be (M, 2) metres, got {p.shape}')
    if not np.all(np.isfinite(p)):
        raise ValueError(f'{name} holds non-finite coordinates')
    return p


@dataclass(frozen=True)
class OccupancyGrid:
    """Occupied cells of a planar obstacle map; ``resolution_m`` [m/cell]."""

    resolution_m: float
    origin_xy: tuple[float, float]  # m, lower corner of cell (0, 0)
    occupied: np.ndarray  # (ny, nx) bool

    def __post_init__(self) -> None:
        if not (math.isfinite(self.resolution_m) and self.resolution_m > 0.0):
            raise ValueError(f'resolution_m must be > 0, got {self.resolution_m!r}')
        occ = np.asarray(self.occupied, dtype=bool)
        if occ.ndim != 2 or occ.size == 0:
            raise ValueError(f'occupied must be a non-empty (ny, nx) grid, got {occ.shape}')
        object.__setattr__(self, 'occupied', occ)
        object.__setattr__(self, 'origin_xy', (float(self.origin_xy[0]), float(self.origin_xy[1])))

    @classmethod
    def from_points(
        cls, obstacles_xy, resolution_m: float = 0.05, bounds_xy=None, padding_m: float = 0.0
    ) -> OccupancyGrid:
        """Grid over ``bounds_xy = (x_min, x_max, y_min, y_max)`` (default: the points' box)
        grown by ``padding_m``; points outside the grid are left out."""
        p = as_obstacles_xy(obstacles_xy)
        if bounds_xy is None:
            if len(p) == 0:
                raise ValueError('bounds_xy is required when there are no obstacle points')
            bounds_xy = (p[:, 0].min(), p[:, 0].max(), p[:, 1].min(), p[:, 1].max())
        x0, x1, y0, y1 = (float(v) for v in bounds_xy)
        if not (x1 >= x0 and y1 >= y0) or not all(map(math.isfinite, (x0, x1, y0, y1))):
            raise ValueError(
                f'bounds_xy must be finite (x_min, x_max, y_min, y_max), got {bounds_xy!r}'
            )
        x0, y0 = x0 - padding_m, y0 - padding_m
        nx = int(math.floor((x1 + padding_m - x0) / resolution_m)) + 1
        ny = int(math.floor((y1 + padding_m - y0) / resolution_m)) + 1
        occ = np.zeros((ny, nx), dtype=bool)
        ix = np.floor((p[:, 0] - x0) / resolution_m).astype(np.int64)
        iy = np.floor((p[:, 1] - y0) / resolution_m).astype(np.int64)
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        occ[iy[inside], ix[inside]] = True
        return cls(resolution_m, (x0, y0), occ)

    @property
    def shape(self) -> tuple[int, int]:
        return self.occupied.shape

    def cell_index(self, xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(iy, ix, inside) of the cells holding (N, 2) points; indices clipped into the grid."""
        p = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        ix = np.floor((p[:, 0] - self.origin_xy[0]) / self.resolution_m).astype(np.int64)
        iy = np.floor((p[:, 1] - self.origin_xy[1]) / self.resolution_m).astype(np.int64)
        ny, nx = self.shape
        inside = (ix >= 0) & (ix < nx) & (iy >= 0) & (iy < ny)
        return np.clip(iy, 0, ny - 1), np.clip(ix, 0, nx - 1), inside

    def cell_centres(self) -> np.ndarray:
        """(ny, nx, 2) metres, the centre of every cell."""
        ny, nx = self.shape
        xs = self.origin_xy[0] + (np.arange(nx) + 0.5) * self.resolution_m
        ys = self.origin_xy[1] + (np.arange(ny) + 0.5) * self.resolution_m
        gx, gy = np.meshgrid(xs, ys)
        return np.stack([gx, gy], axis=-1)

    def lookup(self, values: np.ndarray, xy, outside=np.nan) -> np.ndarray:
        """``values[cell of xy]`` for (N, 2) points (nearest cell); ``outside`` off the grid."""
        iy, ix, inside = self.cell_index(xy)
        return np.where(inside, values[iy, ix], outside)

    def inflated(self, radius_m: float) -> OccupancyGrid:
        """Cells whose centre lies within ``radius_m`` of an occupied cell's centre (the
        paper's embodiment-inflated grid for a disc of that radius)."""
        return OccupancyGrid(self.resolution_m, self.origin_xy, clearance_field(self) <= radius_m)


def clearance_field(grid: OccupancyGrid) -> np.ndarray:
    """(ny, nx) float64 metres: Euclidean distance from each cell centre to the centre of the
    nearest occupied cell (0 on occupied cells, inf everywhere when none is occupied).

    Exact Euclidean distance transform (OpenCV ``DIST_L2`` with ``DIST_MASK_PRECISE``). A point
    query through :meth:`OccupancyGrid.lookup` is within ``resolution_m * sqrt(2)`` of the true
    distance to the nearest obstacle point (half a cell diagonal for the query, half for the
    obstacle).
    """
    if not grid.occupied.any():
        return np.full(grid.shape, np.inf)
    free = np.where(grid.occupied, 0, 255).astype(np.uint8)
    dist = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    return dist.astype(np.float64) * grid.resolution_m


def dedupe_points(obstacles_xy, resolution_m: float) -> np.ndarray:
    """One real point per ``resolution_m`` cell (the first in input order), (K, 2).

    Every input point lies within one cell diagonal (``resolution_m * sqrt(2)``) of a kept
    point, and the kept points are a subset of the input (nothing is moved).
    """
    p = as_obstacles_xy(obstacles_xy)
    if len(p) == 0:
        return p
    cells = np.floor(p / resolution_m).astype(np.int64)
    cells -= cells.min(axis=0)
    key = cells[:, 0] * (int(cells[:, 1].max()) + 1) + cells[:, 1]
    _, first = np.unique(key, return_index=True)
    return p[np.sort(first)]
