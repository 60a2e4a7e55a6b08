"""Route match split by whether the size-appropriate route was in the camera's view at the start.

The policy has no map and no memory beyond its k = 4 frames (0.6 s): it can head for a route
it sees, but it has to find one it does not. The expert that labels its data plans on the true
map, so from a start facing away from the detour the expert turns towards it at once and the
policy cannot tell which way. This module measures how much of Table 5's route match that
explains: an episode's expected route counts as **in view** when the centre of its route region
lies within half the camera's horizontal field of view of the start heading (the simulator's
camera: 87 deg, a RealSense D435's depth field) and within its depth range (10 m) of the start.
It is a geometric test: walls between the camera and the region are not checked, so "in view"
is an upper bound on what the camera saw.

Rows are Table 5's episode rows (``table5_embodiment_episodes.csv`` or the evaluation's own):
``method``, ``world``, ``seed``, ``expected_route`` and ``route_match`` (a bool or its text).
``ea-nav route-view CSV`` prints the split for a finished evaluation.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np

from ea_nav_core.frames import wrap_angle
from ea_nav_core.metrics import wilson_interval
from ea_nav_core.sim.camera import CameraConfig

__all__ = ['route_bearing', 'route_in_view', 'route_view_summary', 'route_view_markdown']

DEFAULT_HFOV_DEG = CameraConfig.hfov_deg  # the simulator's camera (87 deg)
DEFAULT_MAX_RANGE_M = CameraConfig.max_range_m  # its depth range (10 m): beyond, out of view


def route_bearing(world, route: str) -> tuple[float, float]:
    """(bearing deg, distance m) of the centre of ``world.routes[route]`` from the start pose;
    the bearing is from the start heading, CCW positive, in [-180, 180)."""
    if route not in world.routes:
        raise KeyError(f'world {world.kind} {world.seed} has no route region {route!r}')
    cx, cy = np.asarray(world.routes[route], np.float64).mean(axis=0)
    sx, sy, syaw = world.start
    bearing = wrap_angle(math.atan2(cy - sy, cx - sx) - syaw)
    return math.degrees(bearing), math.hypot(cx - sx, cy - sy)


def route_in_view(
    world, route: str, hfov_deg: float = DEFAULT_HFOV_DEG, max_range_m: float = DEFAULT_MAX_RANGE_M
) -> bool:
    """The route region's centre within +-hfov/2 of the start heading and ``max_range_m``."""
    bearing, distance = route_bearing(world, route)
    return abs(bearing) <= 0.5 * hfov_deg and distance <= max_range_m


def _is_true(value) -> bool:
    if isinstance(value, str):
        if value not in ('True', 'False'):
            raise ValueError(f'route_match must be True or False, got {value!r}')
        return value == 'True'
    return bool(value)


def route_view_summary(
    rows: Iterable[dict],
    hfov_deg: float = DEFAULT_HFOV_DEG,
    max_range_m: float = DEFAULT_MAX_RANGE_M,
    world_of=None,
) -> dict:
    """method -> route group ('detour', 'direct': narrow / over / under) -> 'in_view' /
    'out_of_view' -> {'n', 'matches', 'rate', 'ci'}. ``world_of(kind, seed)`` builds a world
    (default: ``sim.worlds.make_world``, each (kind, seed) once)."""
    if world_of is None:
        from ea_nav_core.sim.worlds import make_world

        world_of = make_world
    worlds: dict[tuple[str, int], object] = {}
    counts: dict[tuple[str, str, str], list[int]] = {}
    for row in rows:
        route = row['expected_route']
        if not route:
            continue
        key = (row['world'], int(row['seed']))
        if key not in worlds:
            worlds[key] = world_of(*key)
        view = (
            'in_view'
            if route_in_view(worlds[key], route, hfov_deg, max_range_m)
            else 'out_of_view'
        )
        group = 'detour' if route == 'detour' else 'direct'
        tally = counts.setdefault((row['method'], group, view), [0, 0])
        tally[0] += 1
        tally[1] += _is_true(row['route_match'])
    out: dict = {}
    for (method, group, view), (n, k) in sorted(counts.items()):
        out.setdefault(method, {}).setdefault(group, {})[view] = {
            'n': n,
            'matches': k,
            'rate': k / n,
            'ci': wilson_interval(k, n),
        }
    return out


def route_view_markdown(summary: dict, hfov_deg: float = DEFAULT_HFOV_DEG) -> str:
    """The summary as a Markdown table, one row per (method, route group, view)."""
    lines = [
        f'Route match by whether the expected route was in view at the start (its region '
        f'centre within +-{0.5 * hfov_deg:.1f} deg of the start heading; walls not checked):',
        '',
        '| Method | Expected route | In view at start | n | Route match [Wilson 95 %] |',
        '|---|---|---|---|---|',
    ]
    for method, groups in summary.items():
        for group, views in groups.items():
            for view in ('in_view', 'out_of_view'):
                if view not in views:
                    continue
                c = views[view]
                lo, hi = c['ci']
                lines.append(
                    f'| {method} | {group} | {"yes" if view == "in_view" else "no"} | {c["n"]} '
                    f'| {100 * c["rate"]:.1f} [{100 * lo:.1f}, {100 * hi:.1f}] |'
                )
    return '\n'.join(lines)
