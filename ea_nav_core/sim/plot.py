"""Top-down pictures of a world and trajectories (matplotlib, Agg canvas, no display needed)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Polygon

from ea_nav_core.sim.worlds import World

__all__ = ['plot_topdown']

# shading by height class of the box (world-level, not per body): top / bottom in metres
_LOW_TOP_M = 0.15  # at or below: a curb-like obstacle that legged bodies step over
_OVERHEAD_BOTTOM_M = 0.2  # bottom at or above: a bar or table top that short bodies pass under
_ROUTE_COLOURS = {'detour': '#1f77b4', 'narrow': '#d62728', 'under': '#9467bd', 'over': '#2ca02c'}


def plot_topdown(
    world: World,
    trajectories: dict[str, np.ndarray],
    path_png,
    risky_points=None,
    title: str | None = None,
) -> Path:
    """Draw obstacles (dark: full height, yellow: low, hatched: overhead), routes, start, goal,
    the (N, 2) world-frame ``trajectories`` and optional (K, 2) ``risky_points``; write a PNG.
    """
    fig = Figure(figsize=(6, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    for name, poly in world.routes.items():
        ax.add_patch(
            Polygon(
                poly,
                closed=True,
                facecolor=_ROUTE_COLOURS.get(name, '#7f7f7f'),
                alpha=0.15,
                edgecolor='none',
                label=f'route {name}',
            )
        )
    for box in world.obstacles:
        if box.z_top <= _LOW_TOP_M:
            style = dict(facecolor='#e6c619', edgecolor='#8a7600', alpha=0.9)
        elif box.z_bottom >= _OVERHEAD_BOTTOM_M:
            style = dict(facecolor='none', edgecolor='#b22222', hatch='///')
        else:
            style = dict(facecolor='#4d4d4d', edgecolor='#202020', alpha=0.9)
        ax.add_patch(Polygon(box.corners_xy(), closed=True, **style))
    for name, traj in trajectories.items():
        traj = np.asarray(traj)
        if len(traj):
            ax.plot(traj[:, 0], traj[:, 1], lw=1.8, label=name)
    if risky_points is not None and len(risky_points):
        rp = np.asarray(risky_points)
        ax.scatter(rp[:, 0], rp[:, 1], s=18, c='red', marker='x', label='risky', zorder=5)
    sx, sy, syaw = world.start
    ax.plot(sx, sy, 'o', color='green', ms=8, label='start')
    ax.arrow(sx, sy, 0.4 * np.cos(syaw), 0.4 * np.sin(syaw), width=0.03, color='green')
    ax.plot(*world.goal, '*', color='gold', mec='black', ms=14, label='goal')
    xmin, xmax, ymin, ymax = world.bounds
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect('equal')
    ax.set_xlabel('x [m] (world)')
    ax.set_ylabel('y [m] (world)')
    ax.set_title(title or f'{world.kind} seed {world.seed}')
    ax.legend(loc='upper right', fontsize=7, framealpha=0.8)
    fig.tight_layout()
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path
