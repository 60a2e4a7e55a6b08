"""The demo's top-down figure: obstacles, route regions, driven and expert routes, risky waypoints.

Matplotlib is imported only when a figure is drawn. A run is anything with the fields of
``ea_nav_ros.demo.BodyRun`` (label, embodiment_m, trajectory, expert_path, ...), world frame.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ea_nav_core.frames import base_to_odom

__all__ = ['plot_routes']

_BODY_COLOURS = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd')


def _draw_world(ax, world) -> list:
    """Route regions and obstacles; returns their legend handles."""
    from matplotlib.patches import Patch, Polygon

    handles = []
    for name, poly in world.routes.items():
        colour = '#ff9896' if name != 'detour' else '#aec7e8'
        ax.add_patch(Polygon(poly, closed=True, facecolor=colour, alpha=0.25, edgecolor='none'))
        handles.append(Patch(facecolor=colour, alpha=0.4, label=f'route region "{name}"'))
    for box in world.obstacles:
        if box.z_top <= 0.15:
            style = dict(facecolor='#e6c619', edgecolor='#8a7600')
        elif box.z_bottom >= 0.2:
            style = dict(facecolor='none', edgecolor='#b22222', hatch='///')
        else:
            style = dict(facecolor='#4d4d4d', edgecolor='#202020')
        ax.add_patch(Polygon(box.corners_xy(), closed=True, **style))
    handles.append(Patch(facecolor='#4d4d4d', label='obstacle (full height)'))
    return handles


def _draw_run(ax, world, run, colour: str) -> list:
    """One body: expert route, footprint at the start, driven route, risky waypoints."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Polygon

    handles = []
    L, W = run.embodiment_m[:2]
    name = f'{run.label} body {L:.2f} x {W:.2f} m'
    if run.expert_path:
        e = np.asarray(run.expert_path)
        ax.plot(e[:, 0], e[:, 1], '--', color=colour, lw=1.2, alpha=0.7)
        handles.append(
            Line2D([], [], ls='--', color=colour, label=f'{name}: expert ({run.expert_route})')
        )
    corners = np.array([[L, W], [-L, W], [-L, -W], [L, -W]]) / 2.0
    footprint = base_to_odom(corners, world.start)  # the body's footprint at the start
    ax.add_patch(Polygon(footprint, closed=True, facecolor='none', edgecolor=colour, lw=1.2))
    t = np.asarray(run.trajectory)
    if len(t):
        ax.plot(t[:, 0], t[:, 1], '-', color=colour, lw=2.2, zorder=4)
        ax.plot(t[-1, 0], t[-1, 1], 's', color=colour, ms=6, zorder=4)
    outcome = 'reached goal' if run.success else 'did not arrive'
    label = f'{name}: ea_nav driven, {outcome}, {run.collisions} collision(s)'
    handles.append(Line2D([], [], color=colour, lw=2.2, label=label))
    if run.risky_points:
        r = np.asarray(run.risky_points)
        ax.scatter(r[:, 0], r[:, 1], s=7, marker='x', color=colour, alpha=0.25, lw=0.8, zorder=3)
        label = (
            f'{name}: predicted risky waypoints ({len(r)}, '
            f'{run.risky_plans}/{run.plans} plans risky)'
        )
        handles.append(Line2D([], [], ls='none', marker='x', color=colour, label=label))
    if run.collision_points:
        p = np.asarray(run.collision_points)
        ax.scatter(p[:, 0], p[:, 1], s=60, marker='o', facecolor='none', edgecolor='black')
    return handles


def _draw_start_goal_and_axes(ax, world, collided: bool) -> list:
    from matplotlib.lines import Line2D

    sx, sy, syaw = world.start
    ax.plot(sx, sy, 'o', color='green', ms=9)
    ax.arrow(sx, sy, 0.4 * math.cos(syaw), 0.4 * math.sin(syaw), width=0.03, color='green')
    ax.plot(*world.goal, '*', color='gold', mec='black', ms=16)
    handles = [
        Line2D([], [], ls='none', marker='o', color='green', label='start'),
        Line2D([], [], ls='none', marker='*', color='gold', mec='black', ms=12, label='goal'),
    ]
    if collided:
        handles.append(
            Line2D([], [], ls='none', marker='o', mfc='none', mec='black', label='collision')
        )
    xmin, xmax, ymin, ymax = world.bounds
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect('equal')
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlabel('x [m] (odom = world frame)')
    ax.set_ylabel('y [m]')
    bar_x, bar_y = xmin + 0.2, ymin + 0.1  # 1 m scale bar
    ax.plot([bar_x, bar_x + 1.0], [bar_y, bar_y], color='black', lw=3)
    ax.text(bar_x + 0.5, bar_y + 0.12, '1 m', ha='center', fontsize=8)
    return handles


def plot_routes(world, runs: list, path_png: Path, title: str) -> Path:
    """Top-down PNG: obstacles, route regions, driven and expert routes, risky waypoints."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    fig = Figure(figsize=(12.5, 7.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.05, 0.08, 0.52, 0.82))
    handles = _draw_world(ax, world)
    for run, colour in zip(runs, _BODY_COLOURS, strict=False):  # up to four bodies
        handles += _draw_run(ax, world, run, colour)
    handles += _draw_start_goal_and_axes(ax, world, any(run.collision_points for run in runs))
    fig.suptitle(title, fontsize=10)
    handles.append(Patch(facecolor='none', edgecolor='black', label='body footprints at start'))
    fig.legend(
        handles=handles, loc='center left', bbox_to_anchor=(0.58, 0.5), fontsize=8, framealpha=0.9
    )
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
