"""Procedural worlds: boxes on a checkered floor, a start pose, a goal and labelled routes.

Frame: world (= odom at the start of an episode, see ``simulator.py``), x/y on the floor, z up,
metres and radians. A world is embodiment independent; which boxes matter for a body is decided
by their height range (``height_class``).

Kinds (``WORLD_KINDS``):
- ``easy``: sparse tall boxes in a walled 10 m x 10 m arena.
- ``hard``: dense clutter of mixed sizes, some of them low enough to step over.
- ``indoor``: four rooms joined by doorways, a little furniture.
- ``gap``: a wall across the way with a narrow gap (0.45-0.60 m) and a wide detour at one end.
- ``overhang``: the same wall with a wide opening under a bar whose underside is 0.26-0.32 m up.
- ``curb``: the same wall with a wide opening blocked by a curb 0.06-0.12 m high.
The last three carry ``routes``: named floor polygons ('narrow' / 'under' / 'over' and
'detour') that tell which way a trajectory went (``route_taken``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.frames import wrap_angle

__all__ = [
    'WORLD_KINDS',
    'PATTERNS',
    'Box',
    'World',
    'make_world',
    'height_class',
    'steps_over',
    'passes_under',
    'relevant_obstacles',
    'route_taken',
    'point_in_polygon',
]

WORLD_KINDS = ('easy', 'hard', 'indoor', 'gap', 'overhang', 'curb')
# Surface patterns a box may carry; the ray-cast camera computes them from the hit point.
PATTERNS = {'solid': 0, 'stripes': 1, 'checker': 2}

WALL_HEIGHT_M = 1.0
WALL_THICKNESS_M = 0.2
HEIGHT_TOLERANCE_M = 1e-6
CLEAR_RADIUS_M = 0.9  # no obstacle closer than this to the start or the goal (easy/hard/indoor)

_PALETTE = np.array(
    [
        [0.80, 0.25, 0.20],
        [0.20, 0.45, 0.80],
        [0.25, 0.65, 0.30],
        [0.85, 0.70, 0.20],
        [0.55, 0.30, 0.65],
        [0.90, 0.50, 0.15],
        [0.30, 0.70, 0.70],
        [0.55, 0.40, 0.25],
    ]
)
_WALL_RGBA = (0.78, 0.76, 0.72, 1.0)
_LOW_RGBA = (0.95, 0.85, 0.10, 1.0)  # curbs and low boxes: yellow, like painted kerbs
_BAR_RGBA = (0.85, 0.15, 0.15, 1.0)


@dataclass(frozen=True)
class Box:
    """A (possibly yawed) box obstacle resting on or floating above the floor.

    ``centre`` (x, y, z) and ``half_size`` (along the box's own x, y, z) in metres, world frame;
    ``yaw`` in radians about z; ``rgba`` in [0, 1]; ``pattern`` one of ``PATTERNS``' values.
    """

    centre: tuple[float, float, float]
    half_size: tuple[float, float, float]
    yaw: float = 0.0
    rgba: tuple[float, float, float, float] = (0.5, 0.5, 0.5, 1.0)
    pattern: int = 0

    @property
    def z_bottom(self) -> float:
        return self.centre[2] - self.half_size[2]

    @property
    def z_top(self) -> float:
        return self.centre[2] + self.half_size[2]

    def as_row(self) -> np.ndarray:
        """The episode-file parametrisation: [cx, cy, cz, hx, hy, hz, yaw_rad, pattern]."""
        return np.array([*self.centre, *self.half_size, self.yaw, self.pattern], np.float32)

    def corners_xy(self) -> np.ndarray:
        """(4, 2) floor-plan corners, counter-clockwise, world frame."""
        hx, hy = self.half_size[0], self.half_size[1]
        local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]])
        c, s = math.cos(self.yaw), math.sin(self.yaw)
        return local @ np.array([[c, s], [-s, c]]) + np.array(self.centre[:2])

    def transformed(self, yaw_rad: float, offset_xy=(0.0, 0.0)) -> Box:
        """The box rotated by ``yaw_rad`` about the world origin, then shifted."""
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        x, y, z = self.centre
        centre = (c * x - s * y + offset_xy[0], s * x + c * y + offset_xy[1], z)
        return Box(centre, self.half_size, wrap_angle(self.yaw + yaw_rad), self.rgba, self.pattern)


@dataclass(frozen=True)
class World:
    """One procedural world. Poses are world frame (x, y, yaw) in metres / radians."""

    kind: str
    seed: int
    obstacles: tuple[Box, ...]
    start: tuple[float, float, float]  # x_m, y_m, yaw_rad
    goal: tuple[float, float]  # x_m, y_m
    bounds: tuple[float, float, float, float]  # xmin, xmax, ymin, ymax of the walled area, m
    routes: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (K, 2) polygon
    floor_rgb: tuple[tuple[float, float, float], tuple[float, float, float]] = (
        (0.62, 0.62, 0.60),
        (0.42, 0.42, 0.44),
    )
    floor_checker_m: float = 0.5  # side of one floor checker square

    def __post_init__(self) -> None:
        if self.kind not in (*WORLD_KINDS, 'custom'):
            raise ValueError(
                f'world.kind {self.kind!r} is unknown; choose one of '
                f'{WORLD_KINDS} or custom (hand-built worlds)'
            )
        object.__setattr__(self, 'start', tuple(float(v) for v in self.start))
        object.__setattr__(self, 'goal', tuple(float(v) for v in self.goal))
        object.__setattr__(self, 'bounds', tuple(float(v) for v in self.bounds))
        if len(self.start) != 3 or len(self.goal) != 2 or len(self.bounds) != 4:
            raise ValueError(
                'world.start must be (x, y, yaw), world.goal (x, y) and '
                'world.bounds (xmin, xmax, ymin, ymax)'
            )

    def obstacle_array(self) -> np.ndarray:
        """(M, 8) float32 rows of ``Box.as_row``: [cx, cy, cz, hx, hy, hz, yaw_rad, pattern]."""
        if not self.obstacles:
            return np.zeros((0, 8), np.float32)
        return np.stack([b.as_row() for b in self.obstacles])


def steps_over(top_m, embodiment: Embodiment):
    """True where a box whose top is at ``top_m`` (scalar or array) is driven over (<= P_max)."""
    return np.asarray(top_m) <= embodiment.max_traversable_height + HEIGHT_TOLERANCE_M


def passes_under(bottom_m, embodiment: Embodiment):
    """True where a box whose bottom is at ``bottom_m`` is passed under (>= body height)."""
    return np.asarray(bottom_m) >= embodiment.height - HEIGHT_TOLERANCE_M


def height_class(box: Box, embodiment: Embodiment) -> str:
    """'traversable' (top <= P_max), 'overhead' (bottom >= body height) or 'obstacle'.

    Comparisons allow ``HEIGHT_TOLERANCE_M`` so that a box built as 0.6 - 0.2 counts as 0.4.
    """
    if steps_over(box.z_top, embodiment):
        return 'traversable'
    if passes_under(box.z_bottom, embodiment):
        return 'overhead'
    return 'obstacle'


def relevant_obstacles(world: World, embodiment: Embodiment) -> list[Box]:
    """The boxes this body can hit: neither stepped over nor passed under."""
    return [b for b in world.obstacles if height_class(b, embodiment) == 'obstacle']


def point_in_polygon(points_xy: np.ndarray, polygon: np.ndarray) -> np.ndarray:
    """(N,) bool, even-odd rule, for (N, 2) points against a (K, 2) polygon."""
    p = np.atleast_2d(np.asarray(points_xy, np.float64))
    poly = np.asarray(polygon, np.float64)
    x, y = p[:, 0:1], p[:, 1:2]
    x0, y0 = poly[:, 0], poly[:, 1]
    x1, y1 = np.roll(x0, -1), np.roll(y0, -1)
    crosses = (y0 > y) != (y1 > y)
    with np.errstate(divide='ignore', invalid='ignore'):
        x_at = x0 + (y - y0) * (x1 - x0) / (y1 - y0)
    return np.sum(crosses & (x < x_at), axis=1) % 2 == 1


def route_taken(world: World, trajectory_xy: np.ndarray) -> str | None:
    """Name of the route region the trajectory spends most points in, None if it visits none."""
    best, best_count = None, 0
    for name, polygon in world.routes.items():
        count = int(point_in_polygon(trajectory_xy, polygon).sum())
        if count > best_count:
            best, best_count = name, count
    return best


def make_world(kind: str, seed: int) -> World:
    """A world of ``kind`` (one of ``WORLD_KINDS``), the same for the same ``seed``."""
    if kind not in _BUILDERS:
        raise ValueError(f'world kind {kind!r} is unknown; choose one of {list(WORLD_KINDS)}')
    rng = np.random.default_rng([int(seed), WORLD_KINDS.index(kind)])
    return _BUILDERS[kind](rng, int(seed))


# --------------------------------------------------------------------------------- builders


def _colour(rng: np.random.Generator) -> tuple[float, float, float, float]:
    rgb = _PALETTE[rng.integers(len(_PALETTE))] * rng.uniform(0.85, 1.1)
    return (*np.clip(rgb, 0.0, 1.0).tolist(), 1.0)


def _wall(x0: float, y0: float, x1: float, y1: float, height=WALL_HEIGHT_M, rgba=_WALL_RGBA):
    """An axis-aligned wall from (x0, y0) to (x1, y1), thickness ``WALL_THICKNESS_M``."""
    t = WALL_THICKNESS_M / 2.0
    cx, cy = (x0 + x1) / 2.0, (y0 + y1) / 2.0
    hx, hy = max(abs(x1 - x0) / 2.0, t), max(abs(y1 - y0) / 2.0, t)
    return Box((cx, cy, height / 2.0), (hx, hy, height / 2.0), 0.0, rgba, PATTERNS['stripes'])


def _arena(half_x: float, half_y: float) -> list[Box]:
    t = WALL_THICKNESS_M / 2.0
    return [
        _wall(-half_x - t, -half_y - t, half_x + t, -half_y - t),
        _wall(-half_x - t, half_y + t, half_x + t, half_y + t),
        _wall(-half_x - t, -half_y, -half_x - t, half_y),
        _wall(half_x + t, -half_y, half_x + t, half_y),
    ]


def _start_goal(rng, half: float, d_min=3.0, d_max=8.0):
    for _ in range(1000):
        s = rng.uniform(-half + 1.0, half - 1.0, 2)
        g = rng.uniform(-half + 1.0, half - 1.0, 2)
        if d_min <= np.linalg.norm(g - s) <= d_max:
            return s, g
    raise RuntimeError('could not place a start and a goal 3-8 m apart')  # pragma: no cover


def _box_clear_of(box: Box, points: list[np.ndarray], radius: float) -> bool:
    c, s = math.cos(box.yaw), math.sin(box.yaw)
    for p in points:  # distance from p to the box footprint, in the box frame
        d = np.array(p) - np.array(box.centre[:2])
        local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
        out = np.maximum(np.abs(local) - np.array(box.half_size[:2]), 0.0)
        if np.linalg.norm(out) < radius:
            return False
    return True


def _clutter(rng, n: int, half: float, keep_clear: list[np.ndarray], low_fraction: float):
    boxes: list[Box] = []
    for _ in range(n * 20):
        if len(boxes) >= n:
            break
        hx, hy = rng.uniform(0.15, 0.6, 2)
        if rng.random() < low_fraction:
            h = rng.uniform(0.05, 0.12)
            rgba, pattern = _LOW_RGBA, PATTERNS['solid']
        else:
            h = rng.uniform(0.4, 1.4)
            rgba, pattern = _colour(rng), int(rng.integers(3))
        c = rng.uniform(-half + 0.3, half - 0.3, 2)
        box = Box(
            (c[0], c[1], h / 2.0), (hx, hy, h / 2.0), rng.uniform(-math.pi, math.pi), rgba, pattern
        )
        if _box_clear_of(box, keep_clear, CLEAR_RADIUS_M):
            boxes.append(box)
    return boxes


def _facing(s: np.ndarray, g: np.ndarray, rng) -> float:
    return wrap_angle(math.atan2(g[1] - s[1], g[0] - s[0]) + rng.uniform(-0.6, 0.6))


def _scattered(rng, seed: int, kind: str, n_range, low_fraction: float) -> World:
    half = 5.0
    s, g = _start_goal(rng, half)
    n = int(rng.integers(*n_range))
    boxes = _arena(half, half) + _clutter(rng, n, half, [s, g], low_fraction)
    return World(
        kind,
        seed,
        tuple(boxes),
        (s[0], s[1], _facing(s, g, rng)),
        (g[0], g[1]),
        (-half, half, -half, half),
    )


def _easy(rng, seed):
    return _scattered(rng, seed, 'easy', (5, 9), 0.0)


def _hard(rng, seed):
    return _scattered(rng, seed, 'hard', (18, 26), 0.15)


def _indoor(rng, seed):
    hx, hy = 5.0, 4.0
    wx = rng.uniform(-1.0, 1.0)  # x of the wall between left and right rooms
    wy = rng.uniform(-0.8, 0.8)  # y of the wall between bottom and top rooms
    boxes = _arena(hx, hy)
    doors = []

    def split(a0, a1, lo, hi):  # wall from a0 to a1 with a door somewhere inside (lo, hi)
        width = rng.uniform(0.9, 1.3)
        centre = rng.uniform(lo + width / 2 + 0.3, hi - width / 2 - 0.3)
        return (a0, centre - width / 2), (centre + width / 2, a1), centre

    # vertical wall at x = wx, split in two halves by wy, each with a door
    for y0, y1 in ((-hy, wy), (wy, hy)):
        (a, b), (c, d), yc = split(y0, y1, y0, y1)
        boxes += [_wall(wx, a, wx, b), _wall(wx, c, wx, d)]
        doors.append(np.array([wx, yc]))
    # horizontal wall at y = wy, in two halves with a door each
    for x0, x1 in ((-hx, wx), (wx, hx)):
        (a, b), (c, d), xc = split(x0, x1, x0, x1)
        boxes += [_wall(a, wy, b, wy), _wall(c, wy, d, wy)]
        doors.append(np.array([xc, wy]))
    rooms = [(-hx, wx, -hy, wy), (wx, hx, -hy, wy), (-hx, wx, wy, hy), (wx, hx, wy, hy)]
    for _ in range(1000):
        i, j = rng.choice(4, 2, replace=False)
        s = np.array(
            [
                rng.uniform(rooms[i][0] + 0.8, rooms[i][1] - 0.8),
                rng.uniform(rooms[i][2] + 0.8, rooms[i][3] - 0.8),
            ]
        )
        g = np.array(
            [
                rng.uniform(rooms[j][0] + 0.8, rooms[j][1] - 0.8),
                rng.uniform(rooms[j][2] + 0.8, rooms[j][3] - 0.8),
            ]
        )
        if 3.0 <= np.linalg.norm(g - s) <= 8.0:
            break
    keep = [s, g, *doors]
    furniture: list[Box] = []
    for room in rooms:
        for _ in range(int(rng.integers(1, 3))):
            for _ in range(30):
                w, d = rng.uniform(0.25, 0.6, 2)
                h = rng.uniform(0.45, 0.9)
                cx = rng.uniform(room[0] + 0.4, room[1] - 0.4)
                cy = rng.uniform(room[2] + 0.4, room[3] - 0.4)
                box = Box((cx, cy, h / 2), (w, d, h / 2), 0.0, _colour(rng), int(rng.integers(3)))
                if _box_clear_of(box, keep, CLEAR_RADIUS_M):
                    furniture.append(box)
                    break
    return World(
        'indoor',
        seed,
        tuple(boxes + furniture),
        (s[0], s[1], _facing(s, g, rng)),
        (g[0], g[1]),
        (-hx, hx, -hy, hy),
    )


def _rect(x0, x1, y0, y1) -> np.ndarray:
    return np.array([[x0, y0], [x1, y0], [x1, y1], [x0, y1]], np.float64)


def _crossing(rng, seed: int, kind: str) -> World:
    """A wall at x = 0 between start (x < 0) and goal (x > 0) with a way through and a detour.

    Canonical layout (then rotated about the origin by a random yaw): arena 9 m x 9 m, the wall
    runs from y = -4.5 to y = 2.5 and leaves a 2 m detour opening at the +y end (mirrored for
    half the seeds). The middle holds the kind's crossing: a narrow gap, an opening under a bar
    or an opening blocked by a curb.
    """
    half = 4.5
    detour_lo = 2.5
    centre = rng.uniform(-0.3, 0.3)
    if kind == 'gap':
        opening = rng.uniform(0.45, 0.60)
    else:
        opening = rng.uniform(1.0, 1.4)
    lo, hi = centre - opening / 2.0, centre + opening / 2.0
    wall_rgba = _colour(rng)
    boxes = [
        _wall(0.0, -half, 0.0, lo, rgba=wall_rgba),
        _wall(0.0, hi, 0.0, detour_lo, rgba=wall_rgba),
        *_crossing_obstacle(rng, kind, centre, opening),
    ]
    route = {'gap': 'narrow', 'overhang': 'under', 'curb': 'over'}[kind]
    routes = {
        route: _rect(-0.6, 0.6, lo - 0.05, hi + 0.05),
        'detour': _rect(-0.6, 0.6, detour_lo, half),
    }
    sy = rng.uniform(-0.5, 0.5) + centre
    gy = rng.uniform(-0.5, 0.5) + centre
    sx, gx = -rng.uniform(2.5, 3.2), rng.uniform(2.5, 3.2)
    boxes += _arena(half, half)
    boxes += _corner_distractors(rng)
    mirror = rng.random() < 0.5
    if mirror:  # detour at the -y end instead
        boxes = [_mirrored_y(b) for b in boxes]
        routes = {k: v * np.array([1.0, -1.0]) for k, v in routes.items()}
        sy, gy = -sy, -gy
    yaw = rng.uniform(-math.pi, math.pi)
    boxes, routes, start, goal = _rotated_layout(yaw, boxes, routes, (sx, sy), (gx, gy))
    heading = wrap_angle(yaw + rng.uniform(-0.5, 0.5))
    return World(
        kind,
        seed,
        tuple(boxes),
        (start[0], start[1], heading),
        (goal[0], goal[1]),
        _bounds_of(boxes),
        routes,
    )


def _crossing_obstacle(rng, kind: str, centre: float, opening: float) -> list[Box]:
    """What stands in the opening: a bar to pass under (overhang), a curb (curb), or nothing."""
    t = WALL_THICKNESS_M / 2.0
    if kind == 'overhang':
        bottom = rng.uniform(0.26, 0.32)
        thick = 0.1
        return [
            Box(
                (0.0, centre, bottom + thick / 2),
                (t, opening / 2 + 0.05, thick / 2),
                0.0,
                _BAR_RGBA,
                PATTERNS['stripes'],
            )
        ]
    if kind == 'curb':
        height = rng.uniform(0.06, 0.12)
        return [
            Box(
                (0.0, centre, height / 2),
                (0.15, opening / 2, height / 2),
                0.0,
                _LOW_RGBA,
                PATTERNS['stripes'],
            )
        ]
    return []


def _corner_distractors(rng) -> list[Box]:
    """Two boxes in the far corners of the canonical crossing layout, away from both routes."""
    boxes = []
    for cx, cy in ((-3.4, -3.6), (3.4, -3.6)):
        h = rng.uniform(0.5, 1.0)
        boxes.append(
            Box(
                (cx + rng.uniform(-0.3, 0.3), cy, h / 2),
                (0.3, 0.3, h / 2),
                rng.uniform(-1, 1),
                _colour(rng),
                int(rng.integers(3)),
            )
        )
    return boxes


def _mirrored_y(box: Box) -> Box:
    """The box mirrored in the x axis (y -> -y)."""
    x, y, z = box.centre
    return Box((x, -y, z), box.half_size, -box.yaw, box.rgba, box.pattern)


def _rotated_layout(yaw: float, boxes: list[Box], routes: dict, start_xy, goal_xy):
    """Boxes, route polygons, start and goal rotated by ``yaw`` about the world origin."""
    c, s = math.cos(yaw), math.sin(yaw)
    rot = np.array([[c, -s], [s, c]])
    boxes = [b.transformed(yaw) for b in boxes]
    routes = {k: v @ rot.T for k, v in routes.items()}
    return boxes, routes, rot @ np.array(start_xy), rot @ np.array(goal_xy)


def _bounds_of(boxes: list[Box]) -> tuple[float, float, float, float]:
    """(xmin, xmax, ymin, ymax) of the boxes' floor-plan corners."""
    corners = np.concatenate([b.corners_xy() for b in boxes])
    bounds = (corners[:, 0].min(), corners[:, 0].max(), corners[:, 1].min(), corners[:, 1].max())
    return tuple(float(v) for v in bounds)


_BUILDERS = {
    'easy': _easy,
    'hard': _hard,
    'indoor': _indoor,
    'gap': lambda rng, seed: _crossing(rng, seed, 'gap'),
    'overhang': lambda rng, seed: _crossing(rng, seed, 'overhang'),
    'curb': lambda rng, seed: _crossing(rng, seed, 'curb'),
}
