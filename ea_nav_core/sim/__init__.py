"""MuJoCo simulator for embodiment-aware navigation (no GL: ray-cast RGB-D, contact queries).

Modules: ``worlds`` (procedural worlds), ``mjcf`` (the MuJoCo model), ``collision`` (MuJoCo
contacts), ``footprint`` (exact floor-plan geometry for the planner), ``body`` (unicycle and
odometry), ``camera`` (RGB-D by ``mj_multiRay``), ``simulator`` (all of it for one body),
``expert`` (planner + pure pursuit), ``catalogue`` (embodiment categories and evaluation sizes),
``episodes`` (generation to disk, CLI), ``plot`` (top-down PNGs).

``generate_episodes``, ``rollout_expert`` and ``plot_topdown`` load their modules on first use,
so importing the package neither pulls in matplotlib nor trips ``python -m ...episodes``.
"""

import importlib

from ea_nav_core.sim.body import OdometryDrift
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix
from ea_nav_core.sim.catalogue import CATEGORIES, body_sizes, sample_body, square_sizes
from ea_nav_core.sim.expert import Expert, plan_path
from ea_nav_core.sim.simulator import CONTROL_DT_S, Simulator, StepResult
from ea_nav_core.sim.worlds import (
    WORLD_KINDS,
    Box,
    World,
    height_class,
    make_world,
    relevant_obstacles,
    route_taken,
)

__all__ = [
    'CATEGORIES',
    'CONTROL_DT_S',
    'WORLD_KINDS',
    'Box',
    'CameraConfig',
    'Expert',
    'OdometryDrift',
    'Simulator',
    'StepResult',
    'World',
    'body_sizes',
    'generate_episodes',
    'height_class',
    'intrinsics_matrix',
    'make_world',
    'plan_path',
    'plot_topdown',
    'relevant_obstacles',
    'rollout_expert',
    'route_taken',
    'sample_body',
    'square_sizes',
]

_LAZY = {
    'generate_episodes': 'ea_nav_core.sim.episodes',
    'rollout_expert': 'ea_nav_core.sim.episodes',
    'plot_topdown': 'ea_nav_core.sim.plot',
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f'module {__name__!r} has no attribute {name!r}')
