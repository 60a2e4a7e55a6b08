"""Closed-loop building blocks: held-out world selection, per-cell summaries.

World seeds are held out (``EvalConfig.world_seed0`` onwards, training seeds skipped); a seed on
which the privileged expert finds no path for the body is skipped for every method alike, so
all methods face the same episodes (``select_worlds``; ``episode_worlds`` is the serial form
``ea-nav calibrate`` uses). ``rate_summary``: counts, rates with Wilson intervals, tick counts.
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.evaluate.closed_loop import EpisodeOutcome
from ea_nav_core.evaluate.controllers import path_length_m
from ea_nav_core.sim.expert import Expert
from ea_nav_core.sim.worlds import World, make_world

__all__ = [
    'episode_worlds',
    'nav_summary',
    'rate_summary',
    'expected_route',
    'select_worlds',
]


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


def rate_summary(outcomes: list[EpisodeOutcome], z: float = 1.96) -> dict:
    """Counts, rates and Wilson intervals of a cell's episodes, plus SPL and tick counts.

    ``n``; ``success`` / ``collided`` / ``timeout`` counts; ``SR`` / ``CR`` / ``TO`` fractions
    with ``SR_ci`` / ``CR_ci`` / ``TO_ci`` (lo, hi) Wilson intervals (z = 1.96: 95 %); ``SPL``;
    ``corrections`` (ticks the correction rotated the plan), ``stops`` (stop-turn ticks),
    ``risky_ticks`` (ticks with a risky raw plan), ``still_ticks`` (ticks standing still with
    the goal far) and ``ticks``, summed over the episodes; ``stalled``: timeouts that stood
    still for at least half their ticks (``EpisodeOutcome.stalled``).
    """
    from ea_nav_core.metrics import wilson_interval

    n = len(outcomes)
    out: dict = {'n': n}
    for key, rate, flag in (
        ('success', 'SR', 'success'),
        ('collided', 'CR', 'collided'),
        ('timeout', 'TO', 'timeout'),
    ):
        k = sum(bool(getattr(o, flag)) for o in outcomes)
        out[key] = k
        out[rate] = k / n if n else math.nan
        out[f'{rate}_ci'] = wilson_interval(k, n, z)
    out['SPL'] = nav_summary(outcomes)['SPL'] if n else math.nan
    for key in ('corrections', 'stops', 'risky_ticks', 'still_ticks'):
        out[key] = int(sum(getattr(o, key) for o in outcomes))
    out['stalled'] = int(sum(o.stalled for o in outcomes))
    out['ticks'] = int(sum(o.steps for o in outcomes))
    return out


def select_worlds(
    pool,
    kind: str,
    robot: str,
    n: int,
    seed0: int,
    exclude: set[int] | frozenset = frozenset(),
    sizes: tuple[str, ...] = ('',),
    need_route: bool = False,
) -> tuple[list[tuple[int, dict]], dict]:
    """The first ``n`` seeds from ``seed0`` up whose world has an expert path for every size.

    ``pool``: a ``parallel.WorkerPool`` (plans run there). Seeds in ``exclude`` (training
    worlds) are skipped and counted; so are worlds where the expert finds no path for some
    size, or (``need_route``) a path through none of the world's route regions. Returns
    ([(seed, {size: (expected route, expert path length m)})], counts); the choice depends on
    the seeds only, not on ``pool.workers``.
    """
    from ea_nav_core.evaluate.parallel import PlanJob, plan_job

    chosen: list[tuple[int, dict]] = []
    seed, last = seed0, seed0 + 50 * n + 100
    while len(chosen) < n:
        batch: list[int] = []
        want = max(n - len(chosen), pool.workers)
        while len(batch) < want and seed <= last:
            if seed not in exclude:
                batch.append(seed)
            seed += 1
        if not batch:
            raise RuntimeError(f'no path for {robot} {sizes} in {kind} worlds from seed {seed0}')
        plans = pool.map(plan_job, [PlanJob(kind, s, robot, tuple(sizes)) for s in batch])
        for s, plan in zip(batch, plans, strict=True):
            ok = all(v is not None for v in plan.values())
            if ok and need_route:
                ok = all(v[0] is not None for v in plan.values())
            if ok and len(chosen) < n:
                chosen.append((s, plan))
    end = chosen[-1][0] if chosen else seed0 - 1
    in_range = range(seed0, end + 1)
    n_training = sum(1 for s in in_range if s in exclude)
    counts = {
        'skipped_training': n_training,
        'skipped_no_path': len(in_range) - n_training - len(chosen),
    }
    return chosen, counts


def expected_route(world: World, profile: RobotProfile) -> str | None:
    """The size-appropriate route: the one the privileged expert's plan takes for this body."""
    from ea_nav_core.sim.worlds import route_taken

    path = Expert(world, profile).path
    return None if path is None else route_taken(world, np.asarray(path))


def straight_m(world: World) -> float:
    return math.hypot(world.goal[0] - world.start[0], world.goal[1] - world.start[1])
