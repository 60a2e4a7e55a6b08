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

__all__ = ['PathPlanner', 'plan_path', 'path_headings', 'PurePursuit', 'Expert', 'expert_plan']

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


class PathPlanner:
    """Embodiment-aware grid planner of one (world, body, goal), reusable from many starts.

    Dijkstra runs once from the goal, so every later ``path_from`` only follows predecessors
    (the DAgger labeller asks for a plan from every state the policy visits). Where a path's
    exact footprint overlaps a box, the cells there are blocked for good and the field is
    recomputed: the blocked cells stay blocked for every later start, which only makes the
    map more conservative (each blocked cell did hold a colliding pose).
    """

    def __init__(
        self,
        world: World,
        embodiment: Embodiment,
        goal_xy=None,
        resolution_m: float = 0.05,
        margin_m: float = 0.05,
        footprint_margin_m: float = 0.02,
        centring_m: float = 0.4,
        centring_weight: float = 2.0,
        max_replans: int = 8,
    ) -> None:
        """``centring_m``: free cells within this distance of the blocked zone cost up to
        (1 + ``centring_weight``) times a plain cell."""
        self.embodiment = embodiment
        self.goal_xy = tuple(world.goal if goal_xy is None else goal_xy)
        self.boxes = relevant_obstacles(world, embodiment)
        self.packed = pack_boxes(self.boxes)
        self.resolution_m, self.max_replans = resolution_m, max_replans
        self.footprint_margin_m, self.centring_weight = footprint_margin_m, centring_weight
        xmin, xmax, ymin, ymax = world.bounds
        self._pad = 0.25
        self._origin = (xmin - self._pad, ymin - self._pad)
        self.nx = int(math.ceil((xmax - xmin + 2 * self._pad) / resolution_m))
        self.ny = int(math.ceil((ymax - ymin + 2 * self._pad) / resolution_m))
        self.xs = self._origin[0] + (np.arange(self.nx) + 0.5) * resolution_m
        self.ys = self._origin[1] + (np.arange(self.ny) + 0.5) * resolution_m
        gx, gy = np.meshgrid(self.xs, self.ys, indexing='ij')
        centres = np.stack([gx.ravel(), gy.ravel()], -1)
        dist = distance_to_boxes(self.boxes, centres).reshape(self.nx, self.ny)
        radius = min(embodiment.length, embodiment.width) / 2.0 + margin_m
        self.blocked = dist < radius
        self.penalty = np.clip((radius + centring_m - dist) / centring_m, 0.0, 1.0)
        self._idx = np.arange(self.nx * self.ny).reshape(self.nx, self.ny)
        self._goal_cell = self.cell(self.goal_xy)
        self._field_start: tuple[int, int] | None = None
        self._cost = self._pred = None

    def cell(self, p) -> tuple[int, int]:
        i = int(np.clip((p[0] - self._origin[0]) / self.resolution_m, 0, self.nx - 1))
        j = int(np.clip((p[1] - self._origin[1]) / self.resolution_m, 0, self.ny - 1))
        return i, j

    def _solve(self, start_cell: tuple[int, int]) -> None:
        """Dijkstra from the goal over the free cells (start and goal cells always free)."""
        nx, ny, idx = self.nx, self.ny, self._idx
        free = ~self.blocked
        free[start_cell] = free[self._goal_cell] = True
        rows, cols, weights = [], [], []
        for di, dj in _NEIGHBOURS:
            a = (slice(0, nx - di), slice(max(0, -dj), ny - max(0, dj)))
            b = (slice(di, nx), slice(max(0, dj), ny - max(0, -dj)))
            ok = free[a] & free[b]
            step = self.resolution_m * math.hypot(di, dj)
            w = step * (1.0 + self.centring_weight * 0.5 * (self.penalty[a] + self.penalty[b]))
            rows.append(idx[a][ok])
            cols.append(idx[b][ok])
            weights.append(w[ok])
        graph = coo_matrix(
            (np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
            shape=(nx * ny, nx * ny),
        ).tocsr()
        self._cost, self._pred = dijkstra(
            graph, directed=False, indices=idx[self._goal_cell], return_predecessors=True
        )
        self._field_start = start_cell

    def path_from(self, start_xy, free_start_m: float = 0.0) -> np.ndarray | None:
        """(N, 2) world-frame path from ``start_xy`` to the goal, or None if none exists.

        ``free_start_m``: path poses within this distance of the start are not checked for
        footprint overlap. For a start next to a wall (a state the policy reached, where the
        depth guard holds the body a few cm off it) the first poses, headed along the path
        rather than as the body stands, overlap the wall; blocking the cells around them walls
        the start in and no path is left. The tracker that follows the path checks the true
        footprint there (``PurePursuit(boxes=...)``)."""
        start_cell = self.cell(start_xy)
        ny, goal = self.ny, self._idx[self._goal_cell]
        # the start cell is forced free: a field solved for another start may not reach it
        if self._cost is None or (self.blocked[start_cell] and self._field_start != start_cell):
            self._solve(start_cell)
        for _ in range(self.max_replans + 1):
            s = self._idx[start_cell]
            if not np.isfinite(self._cost[s]):
                return None
            chain = [s]
            while chain[-1] != goal:
                chain.append(self._pred[chain[-1]])
            chain = np.array(chain)
            path = np.stack([self.xs[chain // ny], self.ys[chain % ny]], -1)
            path[0], path[-1] = start_xy, self.goal_xy
            poses = np.column_stack([path, path_headings(path)])
            grow = 2 * self.footprint_margin_m
            bad = footprint_overlaps(
                self.packed,
                poses[1:-1],
                self.embodiment.length + grow,
                self.embodiment.width + grow,
            )
            if free_start_m > 0.0:
                near = np.hypot(*(poses[1:-1, :2] - poses[0, :2]).T) < free_start_m
                bad &= ~near
            if not bad.any():
                return path
            for k in np.flatnonzero(bad) + 1:  # block cells around overlapping poses, again
                i, j = chain[k] // ny, chain[k] % ny
                self.blocked[max(0, i - 2) : i + 3, max(0, j - 2) : j + 3] = True
            self._solve(start_cell)
        return None


def plan_path(world: World, embodiment: Embodiment, start_xy, goal_xy, **kwargs):
    """(N, 2) world-frame path from start to goal for ``embodiment``, or None if none exists
    (one query of a fresh :class:`PathPlanner`; ``kwargs`` are its settings)."""
    return PathPlanner(world, embodiment, goal_xy, **kwargs).path_from(start_xy)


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
        if isinstance(boxes, tuple):  # already packed (``pack_boxes``)
            self.boxes = boxes if len(boxes[0]) else None
        else:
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
        self.planner = PathPlanner(world, body.embodiment, world.goal, **plan_kwargs)
        self.path = self.planner.path_from(start)
        self.tracker = (
            None
            if self.path is None
            else PurePursuit(self.path, body, dt_s, boxes=self.planner.packed)
        )

    def act(self, x: float, y: float, yaw: float, v: float, w: float) -> tuple[float, float]:
        """(v m/s, w rad/s) for the body at the true world pose with velocities (v, w)."""
        if self.tracker is None:
            return 0.0, 0.0
        return self.tracker.command(x, y, yaw, v, w)


def expert_plan(
    planner: PathPlanner, body: RobotProfile, pose, v: float, w: float, steps: int, dt_s: float
) -> tuple[np.ndarray, tuple[float, float]] | None:
    """What the expert would do from ``pose`` (world x, y, yaw) moving at (v m/s, w rad/s):
    a fresh plan from there, tracked for ``steps`` control steps of ``dt_s`` with the body's
    limits. Returns ((steps, 3) world-frame poses after each step, the first (v, w) command),
    or None when no path exists from ``pose`` (DAgger's label of a state the policy reached).
    Poses within half the body's diagonal of ``pose`` are exempt from the planner's footprint
    check (``PathPlanner.path_from``'s ``free_start_m``): the body may stand next to a wall."""
    e = planner.embodiment
    path = planner.path_from(pose[:2], free_start_m=0.5 * math.hypot(e.length, e.width))
    if path is None:
        return None
    tracker = PurePursuit(path, body, dt_s, boxes=planner.packed)
    x, y, yaw = (float(a) for a in pose)
    out = np.empty((steps, 3))
    first = (0.0, 0.0)
    for i in range(steps):
        v, w = tracker.command(x, y, yaw, v, w)  # already within the speed / accel limits
        if i == 0:
            first = (float(v), float(w))
        x, y, yaw = integrate_unicycle(x, y, yaw, v, w, dt_s)
        out[i] = x, y, yaw
    return out, first
