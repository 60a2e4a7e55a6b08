"""The privileged expert: a grid planner on the true, embodiment-aware map and a pure-pursuit
tracker that produces the demonstration (v, w).

Map: only the boxes this body can hit (``worlds.relevant_obstacles``: neither stepped over,
top <= P_max, nor passed under, bottom >= H). Cells of ``resolution_m`` (5 cm) whose centre is
closer than the body's inscribed radius (min(L, W) / 2) plus ``margin_m`` to such a box are
blocked; free cells near obstacles cost extra so the path keeps to the middle of passages.
Dijkstra (``scipy.sparse.csgraph``, 8-connected) runs from the goal. The path is then checked
with the exact rectangular footprint (L x W grown by ``footprint_margin_m``, heading along the
path) against the same boxes; where it overlaps, cells there are blocked and the planner runs
again (at most ``max_replans`` times). Inscribed radius + footprint check, never the
circumscribed radius: a long narrow body (Go2) passes a gap lengthwise.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from ea_nav_core.embodiment import Embodiment, RobotProfile
from ea_nav_core.sim.body import integrate_unicycle, limit_command
from ea_nav_core.sim.footprint import distance_to_boxes, footprint_overlaps, pack_boxes
from ea_nav_core.sim.worlds import World, relevant_obstacles

__all__ = ['plan_path', 'path_headings', 'PurePursuit', 'Expert']

_NEIGHBOURS = ((0, 1), (1, 0), (1, 1), (1, -1))  # half of the 8-neighbourhood (undirected)


def path_headings(path_xy: np.ndarray, window: int = 3) -> np.ndarray:
    """(N,) heading in radians of the path at each point (central difference over a window)."""
    n = len(path_xy)
    if n < 2:
        return np.zeros(n)
    ahead = path_xy[np.minimum(np.arange(n) + window, n - 1)]
    behind = path_xy[np.maximum(np.arange(n) - window, 0)]
    d = ahead - behind
    return np.arctan2(d[:, 1], d[:, 0])


def plan_path(
    world: World,
    embodiment: Embodiment,
    start_xy,
    goal_xy,
    resolution_m: float = 0.05,
    margin_m: float = 0.05,
    footprint_margin_m: float = 0.02,
    centring_m: float = 0.4,
    centring_weight: float = 2.0,
    max_replans: int = 8,
) -> np.ndarray | None:
    """(N, 2) world-frame path from start to goal for ``embodiment``, or None if none exists.

    ``centring_m``: free cells within this distance of the blocked zone cost up to
    (1 + ``centring_weight``) times a plain cell.
    """
    boxes = relevant_obstacles(world, embodiment)
    xmin, xmax, ymin, ymax = world.bounds
    pad = 0.25
    nx = int(math.ceil((xmax - xmin + 2 * pad) / resolution_m))
    ny = int(math.ceil((ymax - ymin + 2 * pad) / resolution_m))
    xs = xmin - pad + (np.arange(nx) + 0.5) * resolution_m
    ys = ymin - pad + (np.arange(ny) + 0.5) * resolution_m
    gx, gy = np.meshgrid(xs, ys, indexing='ij')
    centres = np.stack([gx.ravel(), gy.ravel()], -1)
    dist = distance_to_boxes(boxes, centres).reshape(nx, ny)
    radius = min(embodiment.length, embodiment.width) / 2.0 + margin_m
    blocked = dist < radius
    penalty = np.clip((radius + centring_m - dist) / centring_m, 0.0, 1.0)

    def cell(p):
        i = int(np.clip((p[0] - xmin + pad) / resolution_m, 0, nx - 1))
        j = int(np.clip((p[1] - ymin + pad) / resolution_m, 0, ny - 1))
        return i, j

    si, sj = cell(start_xy)
    ti, tj = cell(goal_xy)
    idx = np.arange(nx * ny).reshape(nx, ny)
    for _ in range(max_replans + 1):
        free = ~blocked
        free[si, sj] = free[ti, tj] = True  # start and goal cells themselves are given
        rows, cols, weights = [], [], []
        for di, dj in _NEIGHBOURS:
            a = (slice(0, nx - di), slice(max(0, -dj), ny - max(0, dj)))
            b = (slice(di, nx), slice(max(0, dj), ny - max(0, -dj)))
            ok = free[a] & free[b]
            step = resolution_m * math.hypot(di, dj)
            w = step * (1.0 + centring_weight * 0.5 * (penalty[a] + penalty[b]))
            rows.append(idx[a][ok])
            cols.append(idx[b][ok])
            weights.append(w[ok])
        graph = coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
            shape=(nx * ny, nx * ny),
        ).tocsr()
        cost, pred = dijkstra(graph, directed=False, indices=idx[ti, tj], return_predecessors=True)
        s = idx[si, sj]
        if not np.isfinite(cost[s]):
            return None
        chain = [s]
        while chain[-1] != idx[ti, tj]:
            chain.append(pred[chain[-1]])
        chain = np.array(chain)
        path = np.stack([xs[chain // ny], ys[chain % ny]], -1)
        path[0], path[-1] = start_xy, goal_xy
        poses = np.column_stack([path, path_headings(path)])
        bad = footprint_overlaps(
            boxes,
            poses[1:-1],
            embodiment.length + 2 * footprint_margin_m,
            embodiment.width + 2 * footprint_margin_m,
        )
        if not bad.any():
            return path
        for k in np.flatnonzero(bad) + 1:  # block cells around overlapping poses, plan again
            i, j = chain[k] // ny, chain[k] % ny
            blocked[max(0, i - 2) : i + 3, max(0, j - 2) : j + 3] = True
    return None


class PurePursuit:
    """Pure pursuit on a path, with rotation in place for large heading errors.

    Commands respect the body's speed limits and, given the current (v, w), its acceleration
    limits (so the recorded action is what the body executes). Slows to stop at the goal.
    With ``boxes`` given, each command is first rolled out for ``horizon_steps`` with the exact
    footprint (grown by ``safety_margin_m``); if that would touch a box, slower and turning
    alternatives are tried, and the body brakes when none is free (corner cutting of long
    bodies in doorways is what this catches).
    """

    def __init__(
        self,
        path_xy: np.ndarray,
        limits: RobotProfile,
        dt_s: float = 0.1,
        lookahead_m: float | None = None,
        rotate_above_rad: float = 0.7,
        boxes=None,
        horizon_steps: int = 6,
        safety_margin_m: float = 0.01,
    ):
        self.boxes = pack_boxes(list(boxes)) if boxes else None
        self.horizon_steps, self.safety_margin_m = horizon_steps, safety_margin_m
        self.path = np.asarray(path_xy, np.float64)
        self.limits, self.dt_s = limits, dt_s
        self.lookahead_m = (
            0.35 + 0.4 * limits.max_linear_speed if lookahead_m is None else lookahead_m
        )
        self.rotate_above_rad = rotate_above_rad
        self._seg = np.linalg.norm(np.diff(self.path, axis=0), axis=1)
        self._remaining = np.concatenate([np.cumsum(self._seg[::-1])[::-1], [0.0]])
        self.index = 0

    def _collision_free(self, x, y, yaw, v, w, v_cmd, w_cmd) -> bool:
        poses = []
        for _ in range(self.horizon_steps):
            v, w = limit_command(v_cmd, w_cmd, v, w, self.limits, self.dt_s)
            x, y, yaw = integrate_unicycle(x, y, yaw, v, w, self.dt_s)
            poses.append((x, y, yaw))
        e = self.limits.embodiment
        grow = 2.0 * self.safety_margin_m
        return not footprint_overlaps(
            self.boxes, np.array(poses), e.length + grow, e.width + grow
        ).any()

    def command(self, x: float, y: float, yaw: float, v: float, w: float) -> tuple[float, float]:
        v_cmd, w_cmd, alpha = self._pursue(x, y, yaw)
        if self.boxes is not None:
            w_turn = math.copysign(min(self.limits.max_angular_speed, 2.0 * abs(alpha)), alpha)
            for cand in (
                (v_cmd, w_cmd),
                (0.5 * v_cmd, w_cmd),
                (0.25 * v_cmd, w_cmd),
                (0.25 * v_cmd, w_turn),
                (0.0, w_turn),
                (0.0, -w_turn),
                (0.0, 0.0),
            ):
                if self._collision_free(x, y, yaw, v, w, *cand):
                    v_cmd, w_cmd = cand
                    break
            else:
                v_cmd, w_cmd = 0.0, 0.0
        return limit_command(v_cmd, w_cmd, v, w, self.limits, self.dt_s)

    def _pursue(self, x: float, y: float, yaw: float) -> tuple[float, float, float]:
        """Unlimited pure-pursuit command (v, w) and the heading error alpha to the target."""
        p = np.array([x, y])
        window = self.path[self.index : self.index + 40]
        self.index += int(np.argmin(np.linalg.norm(window - p, axis=1)))
        d_goal = float(np.linalg.norm(self.path[-1] - p))
        ahead = np.linalg.norm(self.path[self.index :] - p, axis=1)
        far = np.flatnonzero(ahead >= self.lookahead_m)
        target = self.path[self.index + far[0]] if len(far) else self.path[-1]
        dx, dy = target - p
        alpha = math.atan2(dy, dx) - yaw
        alpha = (alpha + math.pi) % (2 * math.pi) - math.pi
        lim = self.limits
        if d_goal < 0.05:
            v_cmd, w_cmd = 0.0, 0.0
        elif abs(alpha) > self.rotate_above_rad:
            v_cmd = 0.0
            w_cmd = math.copysign(min(lim.max_angular_speed, 2.0 * abs(alpha)), alpha)
        else:
            remaining = d_goal if not len(far) else self._remaining[self.index]
            v_stop = math.sqrt(2.0 * 0.5 * lim.max_linear_accel * max(remaining, 0.0))
            v_cmd = min(
                lim.max_linear_speed * (1.0 - 0.5 * abs(alpha) / self.rotate_above_rad), v_stop
            )
            ld = max(math.hypot(dx, dy), 1e-6)
            kappa = 2.0 * math.sin(alpha) / ld
            w_cmd = v_cmd * kappa
            if abs(w_cmd) > lim.max_angular_speed:
                v_cmd *= lim.max_angular_speed / abs(w_cmd)
                w_cmd = math.copysign(lim.max_angular_speed, w_cmd)
        return v_cmd, w_cmd, alpha


class Expert:
    """Plans once on construction (``path`` is None when no path exists), then tracks it."""

    def __init__(
        self, world: World, body: RobotProfile, start_xy=None, dt_s: float = 0.1, **plan_kwargs
    ):
        start = world.start[:2] if start_xy is None else start_xy
        self.path = plan_path(world, body.embodiment, start, world.goal, **plan_kwargs)
        boxes = relevant_obstacles(world, body.embodiment)
        self.tracker = (
            None if self.path is None else PurePursuit(self.path, body, dt_s, boxes=boxes)
        )

    def act(self, x: float, y: float, yaw: float, v: float, w: float) -> tuple[float, float]:
        """(v m/s, w rad/s) for the body at the true world pose with velocities (v, w)."""
        if self.tracker is None:
            return 0.0, 0.0
        return self.tracker.command(x, y, yaw, v, w)
