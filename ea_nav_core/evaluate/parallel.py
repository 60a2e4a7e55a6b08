"""Closed-loop work in worker processes (``EvalConfig.workers``), results as a serial run's.

A job names everything by value: the world by (kind, seed), the body by (robot, size name), the
method by its key. A worker rebuilds the world, body and controller from that, so a result
depends on the job alone, not on which process ran it or what ran there before (the policy is
reset per episode and the simulator is seeded with the world seed). Every worker is started
with ``spawn`` (no forked torch / OpenMP state), loads each checkpoint of ``specs`` once and
runs torch with one thread; ``workers=1`` runs the same functions in this process, also with
one torch thread, so a serial and a parallel run give identical outcomes (tested).

Jobs: ``EpisodeJob`` -> ``closed_loop.EpisodeOutcome`` (:func:`run_episode_job`);
``PlanJob`` -> the privileged expert's plan per body in one world (:func:`plan_job`).
"""

from __future__ import annotations

import math
import multiprocessing
from collections.abc import Callable, Sequence
from dataclasses import dataclass

from ea_nav_core.control import (
    DEFAULT_CORRECTION_MIN_CLEARANCE_M,
    DEFAULT_GOAL_CAPTURE_RADIUS_M,
    DEFAULT_RISK_SPEED_FLOOR,
    DEFAULT_SPEED_LOOKAHEAD_STEPS,
)
from ea_nav_core.heading_scan import DEFAULT_SCAN_ACCEPT_SCORE

__all__ = [
    'PolicySpec',
    'EpisodeJob',
    'PlanJob',
    'WorkerPool',
    'body_profile',
    'run_episode_job',
    'plan_job',
]


@dataclass(frozen=True)
class PolicySpec:
    """A learned method: which checkpoint, its tau, and how risky plans are handled."""

    checkpoint: str
    tau: float
    use_correction: bool
    correction_mode: str = 'full'  # 'full' | 'stop_only' (``Policy.step``)
    goal_capture_radius_m: float = DEFAULT_GOAL_CAPTURE_RADIUS_M  # ``ea_nav_core.control``
    # ``ea_nav_core.control.ControlSettings``: None turns each off (the paper's rule)
    correction_min_clearance_m: float | None = DEFAULT_CORRECTION_MIN_CLEARANCE_M
    risk_speed_floor: float | None = DEFAULT_RISK_SPEED_FLOOR
    # ``ea_nav_core.control.ControlSettings``: which action of the plan gives the speed sent
    speed_lookahead_steps: int = DEFAULT_SPEED_LOOKAHEAD_STEPS
    depth_guard: bool = True  # ``ea_nav_core.safety.DepthGuard`` on the command
    guard_margin_m: float | None = None  # its clearance (``GuardConfig.margin_m``); None: default
    start_scan: bool = False  # look around before driving (``ea_nav_core.heading_scan``)
    scan_goal_margin: float = 0.0  # ``heading_scan.ScanSettings.goal_margin``
    scan_accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE  # ``ScanSettings.accept_score``
    # look around again when stuck (``heading_scan.StallSettings``' defaults); the avoided
    # half-width about the stalled heading in degrees (0: off)
    stall_rescan: bool = False
    stall_avoid_deg: float = 30.0


@dataclass(frozen=True)
class EpisodeJob:
    method: str  # a key of the pool's specs, or 'expert' / 'reactive'
    kind: str  # world kind
    seed: int  # world seed (also the simulator's noise seed)
    robot: str  # ``embodiment.ROBOT_PROFILES`` name
    size: str = ''  # '' the robot's own profile; else a ``sim.catalogue.body_sizes`` key
    shortest_m: float = 0.0  # the expert's path length for SPL (0: straight line)
    image_size: int = 64
    max_steps: int = 0  # 0: ``closed_loop.step_limit``

    @property
    def body_name(self) -> str:
        return f'{self.robot}:{self.size}' if self.size else self.robot


@dataclass(frozen=True)
class PlanJob:
    """The expert's plan in world (kind, seed) for each of ``sizes`` of ``robot``."""

    kind: str
    seed: int
    robot: str
    sizes: tuple[str, ...] = ('',)


def body_profile(robot: str, size: str = ''):
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.sim.catalogue import body_sizes

    return body_sizes(robot)[size] if size else robot_profile(robot)


_STATE: dict = {'specs': {}, 'policies': {}}


def _init(specs: dict[str, PolicySpec], threads: int | None = 1) -> None:
    """Load every checkpoint of ``specs`` once (one ``Policy`` per (checkpoint, tau))."""
    import torch

    from ea_nav_core.model.checkpoint import load_checkpoint
    from ea_nav_core.policy import Policy

    if threads is not None:
        torch.set_num_threads(threads)
    models: dict[str, object] = {}
    policies: dict[tuple[str, float], Policy] = {}
    for spec in specs.values():
        if spec.checkpoint not in models:
            models[spec.checkpoint] = load_checkpoint(spec.checkpoint)
        key = (spec.checkpoint, float(spec.tau))
        if key not in policies:
            policies[key] = Policy(models[spec.checkpoint], correction_threshold=spec.tau)
    _STATE['specs'] = dict(specs)
    _STATE['policies'] = policies


def make_controller(method: str, profile, world, image_size: int):
    """The controller of ``method`` from the loaded specs (``_init``)."""
    from ea_nav_core.evaluate.controllers import (
        ExpertController,
        PolicyController,
        ReactiveController,
        simulated_camera,
        simulated_depth_guard,
    )

    if method == 'expert':
        return ExpertController(world, profile)
    if method == 'reactive':
        return ReactiveController(profile, *simulated_camera(profile, image_size))
    spec = _STATE['specs'].get(method)
    if spec is None:
        raise KeyError(f'method {method!r} has no policy spec in this worker')
    policy = _STATE['policies'][(spec.checkpoint, float(spec.tau))]
    guard = (
        simulated_depth_guard(profile, image_size, spec.guard_margin_m)
        if spec.depth_guard
        else None
    )
    return PolicyController(
        policy,
        profile,
        spec.use_correction,
        method,
        correction_mode=spec.correction_mode,
        goal_capture_radius_m=spec.goal_capture_radius_m,
        correction_min_clearance_m=spec.correction_min_clearance_m,
        risk_speed_floor=spec.risk_speed_floor,
        speed_lookahead_steps=spec.speed_lookahead_steps,
        guard=guard,
        start_scan=spec.start_scan,
        scan_goal_margin=spec.scan_goal_margin,
        scan_accept_score=spec.scan_accept_score,
        stall_rescan=_stall_settings(spec, profile),
    )


def _stall_settings(spec: PolicySpec, profile):
    if not spec.stall_rescan:
        return None
    from ea_nav_core.heading_scan import StallSettings

    return StallSettings(
        max_linear_speed=profile.max_linear_speed,
        avoid_halfwidth_rad=math.radians(spec.stall_avoid_deg),
    )


def run_episode_job(job: EpisodeJob):
    """One closed-loop episode (``closed_loop.run_episode``)."""
    from ea_nav_core.evaluate.closed_loop import run_episode
    from ea_nav_core.sim.worlds import make_world

    world = make_world(job.kind, job.seed)
    profile = body_profile(job.robot, job.size)
    ctrl = make_controller(job.method, profile, world, job.image_size)
    return run_episode(
        world,
        profile,
        ctrl,
        job.method,
        job.body_name,
        image_size=job.image_size,
        max_steps=job.max_steps or None,
        seed=world.seed,
        shortest_m=job.shortest_m or None,
    )


def plan_job(job: PlanJob) -> dict[str, tuple[str | None, float] | None]:
    """size -> (route the expert's path takes or None, its length m), or None: no path."""
    import numpy as np

    from ea_nav_core.evaluate.controllers import path_length_m
    from ea_nav_core.sim.expert import Expert
    from ea_nav_core.sim.worlds import make_world, route_taken

    world = make_world(job.kind, job.seed)
    out: dict[str, tuple[str | None, float] | None] = {}
    for size in job.sizes:
        path = Expert(world, body_profile(job.robot, size)).path
        if path is None:
            out[size] = None
        else:
            route = route_taken(world, np.asarray(path)) if world.routes else None
            out[size] = (route, path_length_m(path))
    return out


def _indexed(item):
    i, fn, job = item
    return i, fn(job)


class WorkerPool:
    """``map(fn, jobs, desc)`` over worker processes (started on first use), in job order.

    Use as a context manager (or call ``close``). ``fn`` is a module-level function of this
    module (``run_episode_job``, ``plan_job``). ``progress``: a tqdm bar per ``map`` with a
    ``desc``.
    """

    def __init__(self, specs: dict[str, PolicySpec], workers: int = 2, progress: bool = True):
        if workers < 1:
            raise ValueError(f'workers must be >= 1, got {workers}')
        self.specs = dict(specs)
        self.workers = int(workers)
        self.progress = progress
        self._pool = None
        self._local_ready = False

    def __enter__(self) -> WorkerPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.close()
            self._pool.join()
            self._pool = None

    def _start(self):
        if self._pool is None:
            ctx = multiprocessing.get_context('spawn')
            self._pool = ctx.Pool(self.workers, initializer=_init, initargs=(self.specs, 1))
        return self._pool

    def map(self, fn: Callable, jobs: Sequence, desc: str | None = None) -> list:
        from tqdm import tqdm

        jobs = list(jobs)
        results: list = [None] * len(jobs)
        bar = tqdm(
            total=len(jobs),
            desc=desc,
            unit='job',
            disable=not (self.progress and desc),
            dynamic_ncols=True,
        )
        try:
            if self.workers == 1 or len(jobs) <= 1 and self._pool is None:
                self._map_here(fn, jobs, results, bar)
            else:
                items = [(i, fn, job) for i, job in enumerate(jobs)]
                for i, res in self._start().imap_unordered(_indexed, items, chunksize=1):
                    results[i] = res
                    bar.update(1)
        finally:
            bar.close()
        return results

    def _map_here(self, fn, jobs, results, bar) -> None:
        import torch

        threads = torch.get_num_threads()
        torch.set_num_threads(1)  # as a worker: identical results
        try:
            if not self._local_ready:
                _init(self.specs, threads=None)
                self._local_ready = True
            for i, job in enumerate(jobs):
                results[i] = fn(job)
                bar.update(1)
        finally:
            torch.set_num_threads(threads)
