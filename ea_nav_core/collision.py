"""Fast footprint clearance for many candidate trajectories against one obstacle map.

:class:`FootprintChecker` answers the same question as
:func:`ea_nav_core.geometry.trajectory_clearance`, exactly, but skips most pose-obstacle pairs:

- a clearance field (distance transform of the occupancy grid) gives the distance D from any
  point to the nearest obstacle to within ``e = resolution_m * sqrt(2)``. The footprint is
  split into near-square sub-rectangles of circumradius r: a pose is certainly clear by more
  than ``cap`` when every sub-centre has ``D - e - r > cap``, and certainly collides when a
  test point q (centre or sub-centre) has ``D + e`` below its distance to the outline;
- the remaining poses are checked exactly against the obstacles a k-d tree returns within the
  radius that can hold the minimiser: first the few nearest (one hit settles a candidate as
  colliding), then all within range for candidates still undecided. Exact clearances use
  branch and bound: the SDF u of the nearest few obstacles caps the minimum, so only
  obstacles within u + R of the centre (R the half-diagonal) can beat it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial import cKDTree

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.frames import points_in_poses
from ea_nav_core.geometry import footprint_sdf
from ea_nav_core.occupancy import OccupancyGrid, as_obstacles_xy, clearance_field

__all__ = ['FootprintChecker']

_K0 = 48  # neighbours asked of the k-d tree first; x4 where a pose has more in range


class FootprintChecker:
    """Exact footprint clearance of poses against fixed (M, 2) base-frame obstacle points.

    ``bounds_xy``: (x_min, x_max, y_min, y_max) the query poses will mostly lie in (the grid
    covers it grown by ``R + cap_m + e``); poses outside are still answered exactly, only
    slower. ``resolution_m``: the clearance field's cell [m/cell]. ``cap_m``: the largest
    margin :meth:`min_clearance_capped` will be asked to resolve.
    """

    def __init__(
        self,
        obstacles_xy,
        embodiment: Embodiment,
        *,
        bounds_xy=None,
        resolution_m: float = 0.05,
        cap_m: float = 0.05,
    ) -> None:
        self.obstacles = as_obstacles_xy(obstacles_xy)
        self.embodiment = embodiment
        self.half_length_m = embodiment.length / 2.0
        self.half_width_m = embodiment.width / 2.0
        self.circum_m = math.hypot(self.half_length_m, self.half_width_m)  # R
        self.inner_m = min(self.half_length_m, self.half_width_m)  # b
        self.cap_m = float(cap_m)
        self.field_error_m = resolution_m * math.sqrt(2.0) + 1e-6  # e
        self._tree = cKDTree(self.obstacles) if len(self.obstacles) else None
        self._padded = np.vstack([self.obstacles, [[1e9, 1e9]]])  # index M: "no neighbour"
        self.grid = None
        self.field = None
        self._setup_tests()
        if self._tree is not None and bounds_xy is not None:
            x0, x1, y0, y1 = (float(v) for v in bounds_xy)
            pad = self.circum_m + self.cap_m + self.field_error_m + resolution_m
            self._inner = (x0, x1, y0, y1)
            self.grid = OccupancyGrid.from_points(
                self.obstacles, resolution_m, bounds_xy, padding_m=pad
            )
            self.field = clearance_field(self.grid)

    def _setup_tests(self) -> None:
        """Field test points in the footprint frame: its centre and the centres of an
        nx x ny split into near-square sub-rectangles (covering discs of radius r)."""
        a, b = self.half_length_m, self.half_width_m
        side = min(a, b)  # sub-rectangles about half the smaller side of the body
        nx, ny = max(1, math.ceil(a / side - 1e-9)), max(1, math.ceil(b / side - 1e-9))
        if nx == 1 and ny == 1:
            nx = ny = 2
        xs = (np.arange(nx) + 0.5) * (2 * a / nx) - a
        ys = (np.arange(ny) + 0.5) * (2 * b / ny) - b
        gx, gy = np.meshgrid(xs, ys)
        subs = np.stack([gx.ravel(), gy.ravel()], axis=1)
        self._test_xy = np.vstack([[0.0, 0.0], subs])  # (Q, 2)
        self._test_inner = np.minimum(
            a - np.abs(self._test_xy[:, 0]), b - np.abs(self._test_xy[:, 1])
        )
        self._cover = np.arange(1, len(self._test_xy))
        self._cover_r = math.hypot(a / nx, b / ny)

    # ----------------------------------------------------------------- exact local minimum
    def _local_min(self, poses: np.ndarray, radius: np.ndarray) -> np.ndarray:
        """min SDF over obstacles within ``radius`` (N,) of each pose centre; inf if none."""
        out = np.full(len(poses), np.inf)
        todo = np.arange(len(poses))
        k = _K0
        n_obs = len(self.obstacles)
        pad = self._padded
        while len(todo):
            kk = min(k, n_obs)
            r = radius[todo]
            dist, idx = self._tree.query(
                poses[todo, :2], k=kk, distance_upper_bound=float(r.max())
            )
            dist, idx = dist.reshape(len(todo), kk), idx.reshape(len(todo), kk)
            beyond = dist > r[:, None]
            dist = np.where(beyond, np.inf, dist)
            idx = np.where(beyond, n_obs, idx)
            p = poses[todo]
            o = pad[idx]  # (n, k, 2)
            local = points_in_poses(o, p)
            sdf = footprint_sdf(local, self.half_length_m, self.half_width_m)
            sdf = np.where(np.isfinite(dist), sdf, np.inf)
            out[todo] = sdf.min(axis=1)
            if kk == n_obs:
                break
            saturated = np.isfinite(dist[:, -1])  # maybe more neighbours in range
            todo = todo[saturated]
            k *= 4
        return out

    def clearance(self, poses) -> np.ndarray:
        """(N,) exact clearance in metres of (N, 3) poses (inf with no obstacles)."""
        p = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        if self._tree is None or len(p) == 0:
            return np.full(len(p), np.inf)
        # Branch and bound: the SDF u of the few nearest obstacles bounds the minimum from
        # above, and SDF >= |o - c| - R, so the minimiser lies within u + R of the centre.
        # When the farthest of the few is already beyond u + R, u is exact.
        k = min(16, len(self.obstacles))
        dist, idx = self._tree.query(p[:, :2], k=k)
        dist, idx = dist.reshape(len(p), k), idx.reshape(len(p), k)
        o = self.obstacles[idx]  # (N, k, 2)
        local = points_in_poses(o, p)
        best = footprint_sdf(local, self.half_length_m, self.half_width_m).min(axis=1)
        radius = best + self.circum_m + 1e-9
        more = dist[:, -1] < radius
        if k < len(self.obstacles) and more.any():
            best[more] = self._local_min(p[more], radius[more])
        return best

    def field_bounds(self, poses) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(lower, upper, known)`` (N,) bounds on the clearance of (N, 3) poses from the field.

        Where ``known`` (the pose inside the grid's trusted region): the clearance is <= upper,
        and, when it is >= 0, >= lower (inside the footprint the depth is not bounded).
        """
        flat = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        n = len(flat)
        if self.grid is None:
            return np.full(n, -np.inf), np.full(n, np.inf), np.zeros(n, dtype=bool)
        e = self.field_error_m
        x0, x1, y0, y1 = self._inner
        known = (flat[:, 0] >= x0) & (flat[:, 0] <= x1) & (flat[:, 1] >= y0) & (flat[:, 1] <= y1)
        c, s = np.cos(flat[:, 2])[:, None], np.sin(flat[:, 2])[:, None]
        ox, oy = self._test_xy[:, 0], self._test_xy[:, 1]  # (Q,) footprint frame
        qx = flat[:, 0, None] + c * ox - s * oy  # (N, Q) test points, base frame
        qy = flat[:, 1, None] + s * ox + c * oy
        res = self.grid.resolution_m
        ny, nx = self.field.shape
        ix = ((qx - self.grid.origin_xy[0]) / res).astype(np.int64)  # >= 0 where known
        iy = ((qy - self.grid.origin_xy[1]) / res).astype(np.int64)
        np.clip(ix, 0, nx - 1, out=ix)
        np.clip(iy, 0, ny - 1, out=iy)
        # Test points of known poses lie within R of the trusted region, inside the grid.
        D = self.field[iy, ix]  # (N, Q) metres
        # An obstacle within inner(q) of a test point q lies inside the footprint.
        upper = (D + e - self._test_inner).min(axis=1)
        # Every sub-rectangle lies within r of its centre: clearance >= D_k - e - r.
        lower = D[:, self._cover].min(axis=1) - e - self._cover_r
        return lower, upper, known

    def clearance_piecewise_min(self, poses, tags, n_pieces: int) -> np.ndarray:
        """Exact clearance of poses (B, N, 3) wherever it can be the minimum of its piece.

        ``tags`` (B, N): the piece of each pose, as :func:`ea_nav_core.geometry.densify_path`
        gives them (a piece also holds the pose just before its first one). Poses whose field
        lower bound exceeds the upper bound of every piece they belong to are skipped (+inf):
        they cannot hold a minimum. So the per-piece minima of the result equal those of
        :meth:`clearance`, at a fraction of the cost.
        """
        p = np.asarray(poses, dtype=np.float64)
        B, N = p.shape[:2]
        tags = np.broadcast_to(np.asarray(tags), (B, N))
        out = np.full((B, N), np.inf)
        if self._tree is None or N == 0:
            return out
        lower, upper, known = (a.reshape(B, N) for a in self.field_bounds(p.reshape(-1, 3)))
        upper = np.where(known, upper, np.inf)
        rows = np.repeat(np.arange(B), N).reshape(B, N)
        best = np.full((B, n_pieces + 1), np.inf)  # an upper bound of each piece's minimum
        np.minimum.at(best, (rows, tags), upper)
        opening = np.zeros((B, N), dtype=bool)
        opening[:, 1:] = tags[:, 1:] != tags[:, :-1]  # first pose of a piece
        b_idx, j_idx = np.nonzero(opening)
        np.minimum.at(best, (b_idx, tags[b_idx, j_idx]), upper[b_idx, j_idx - 1])
        nxt = np.minimum(tags + 1, n_pieces)
        bound = np.maximum(best[rows, tags], best[rows, nxt])  # conservative: both pieces
        need = ~known | (lower <= 0.0) | (lower <= bound)
        idx = np.nonzero(need)
        out[idx] = self.clearance(p[idx])
        return out

    # ----------------------------------------------------------------- screening of batches
    def min_clearance_capped(self, poses, cap_m: float | None = None) -> np.ndarray:
        """(...,) per-trajectory minimum clearance of poses (..., N, 3), resolved up to a cap.

        The value v returned for a trajectory whose true minimum clearance is m: v <= 0
        exactly when m <= 0 (then v is some clearance <= 0, not necessarily m); v == m when
        0 < m <= ``cap_m`` (default the constructor's); v > ``cap_m`` when m > ``cap_m``. So
        ``v <= 0`` is the collision verdict and ``v > cap`` certifies a clearance above cap.
        """
        cap = self.cap_m if cap_m is None else float(cap_m)
        if cap > self.cap_m + 1e-12 and self.grid is not None:
            raise ValueError(f'cap_m {cap} exceeds the cap {self.cap_m} the checker was built for')
        p = np.asarray(poses, dtype=np.float64)
        lead = p.shape[:-2]
        n = p.shape[-2]
        p = p.reshape(-1, n, 3)
        if self._tree is None:
            return np.full(lead, np.inf)
        B = p.shape[0]
        flat = p.reshape(-1, 3)
        lower, upper, known = self.field_bounds(flat)
        R = self.circum_m
        hit = known & (upper < 0.0)
        clear = known & ~hit & (lower > cap)
        value = np.where(clear, lower, np.inf)
        value = np.where(hit, upper, value)  # an upper bound, < 0
        per_traj_hit = hit.reshape(B, n).any(axis=1)
        ambiguous = ~(hit | clear) & ~np.repeat(per_traj_hit, n)
        idx = np.nonzero(ambiguous)[0]
        if len(idx):
            # Phase 1: the few nearest obstacles of every ambiguous pose. Most ambiguous poses
            # sit on colliding candidates, and one hit settles the whole candidate.
            radius = R + cap + 1e-9
            first, saturated = self._few_nearest(flat[idx], radius)
            value[idx] = first
            hit_traj = np.zeros(B, dtype=bool)
            hit_traj[idx[first <= 0.0] // n] = True
            # Phase 2: poses with more obstacles in range, on candidates not yet colliding.
            again = idx[saturated & ~hit_traj[idx // n]]
            if len(again):
                value[again] = self._local_min(flat[again], np.full(len(again), radius))
            # Beyond R + cap nothing was looked at: the clearance there is > cap.
            value[idx] = np.minimum(value[idx], cap + 1e-6)
        return value.reshape(B, n).min(axis=1).reshape(lead)

    def _few_nearest(self, poses: np.ndarray, radius: float, k: int = 6):
        """(min SDF over the k nearest obstacles within radius, saturated) per pose."""
        kk = min(k, len(self.obstacles))
        dist, idx = self._tree.query(poses[:, :2], k=kk, distance_upper_bound=radius)
        dist, idx = dist.reshape(len(poses), kk), idx.reshape(len(poses), kk)
        found = np.isfinite(dist)
        o = self._padded[np.where(found, idx, len(self.obstacles))]
        local = points_in_poses(o, poses)
        sdf = np.where(found, footprint_sdf(local, self.half_length_m, self.half_width_m), np.inf)
        saturated = found[:, -1] if kk < len(self.obstacles) else np.zeros(len(poses), bool)
        return sdf.min(axis=1), saturated
