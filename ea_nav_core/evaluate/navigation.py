"""Experiments 3-5 in closed loop: navigation (Table 4), embodiment awareness (Fig. 8 /
Table 5) and the SR half of the pretraining ablation (Fig. 7(b)).

World seeds are held out (``EvalConfig.world_seed0`` onwards); a seed on which the privileged
expert finds no path for the body is skipped for every method alike, so all methods face the
same episodes.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.evaluate.closed_loop import EpisodeOutcome, camera_mount, run_episode
from ea_nav_core.evaluate.controllers import (
    ExpertController,
    PolicyController,
    ReactiveController,
    path_length_m,
)
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix
from ea_nav_core.sim.expert import Expert
from ea_nav_core.sim.worlds import World, make_world

__all__ = ['episode_worlds', 'nav_summary', 'run_methods', 'expected_route']


def episode_worlds(
    kind: str,
    profile: RobotProfile,
    n: int,
    seed0: int,
    exclude: set[int] | frozenset = frozenset(),
) -> list[tuple[World, float]]:
    """``n`` worlds of ``kind`` with an expert path for ``profile``, and that path's length."""
    out: list[tuple[World, float]] = []
    seed = seed0
    while len(out) < n:
        if seed not in exclude:
            world = make_world(kind, seed)
            path = Expert(world, profile).path
            if path is not None:
                out.append((world, path_length_m(path)))
        seed += 1
        if seed > seed0 + 50 * n + 100:
            raise RuntimeError(f'no path for {profile.name} in {kind} worlds from seed {seed0}')
    return out


def nav_summary(outcomes: list[EpisodeOutcome]) -> dict[str, float]:
    """SR, CR and SPL (success x shortest / max(shortest, taken)) over episodes, fractions."""
    from ea_nav_core.metrics import navigation_metrics

    return navigation_metrics(
        [
            {
                'success': o.success,
                'collided': o.collided,
                'shortest_path_m': o.shortest_m,
                'path_length_m': o.path_length_m,
            }
            for o in outcomes
        ]
    )


def make_controller(
    method: str, profile: RobotProfile, world: World, policies: dict, image_size: int
):
    if method == 'expert':
        return ExpertController(world, profile)
    if method == 'reactive':
        K = intrinsics_matrix(CameraConfig(width=image_size, height=image_size))
        return ReactiveController(profile, K, camera_mount(profile))
    policy, use_correction = policies[method]
    return PolicyController(policy, profile, use_correction, method)


def run_methods(
    methods: list[str],
    kind: str,
    profile: RobotProfile,
    body_name: str,
    worlds: list[tuple[World, float]],
    policies: dict,
    image_size: int,
    progress: Callable[[str], None] | None = None,
    max_steps: int = 0,
) -> list[EpisodeOutcome]:
    outcomes = []
    for method in methods:
        for world, shortest in worlds:
            ctrl = make_controller(method, profile, world, policies, image_size)
            outcomes.append(
                run_episode(
                    world,
                    profile,
                    ctrl,
                    method,
                    body_name,
                    image_size=image_size,
                    shortest_m=shortest,
                    seed=world.seed,
                    max_steps=max_steps or None,
                )
            )
        if progress is not None:
            s = nav_summary([o for o in outcomes if o.method == method])
            progress(f'{kind} {body_name} {method}: SR {s["SR"]:.2f} CR {s["CR"]:.2f}')
    return outcomes


def expected_route(world: World, profile: RobotProfile) -> str | None:
    """The size-appropriate route: the one the privileged expert's plan takes for this body."""
    from ea_nav_core.sim.worlds import route_taken

    path = Expert(world, profile).path
    return None if path is None else route_taken(world, np.asarray(path))


def straight_m(world: World) -> float:
    return math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
