"""DAgger with the privileged expert: roll the policy out, label every state it reaches with the
expert's plan from there, and write the states as training episodes.

Why: behaviour cloning from an expert that never errs shows no recovery. At the states the
cloned policy itself reaches (drifted off the path, facing a wall, too close to a box) the
expert wants a sharp turn most of the time and the cloned policy has never seen one. DAgger
(Ross et al., 2011) adds exactly those states, labelled by the expert.

One DAgger episode: a world and a body drawn like the expert episodes
(``sim.episodes.episode_spec``, with random start headings), the policy drives through the
same decision code the node runs (``evaluate.controllers.PolicyController``); at each 0.1 s
tick, with probability ``beta`` the expert's command is executed instead (the usual DAgger
mixture, so early rounds stay near the expert's path). Every tick is recorded with the
expert's plan from the true pose and velocity (``sim.expert.expert_plan``: a fresh plan on the
true, body-aware map, tracked with the body's limits) as ``label_poses`` (T, H, 3), odom frame
(the simulator runs without drift, so odom is the world frame). The episode ends on arrival,
collision, at the step limit, or where the expert has no path from the state.

What drives: ``guard`` puts the node's depth guard (``ea_nav_core.safety``) after each
decision, ``use_correction`` turns the Risk-Aware Correction gate on. Rounds 1-4 of the shipped
checkpoint ran with neither (the action branch alone). Since the node runs the guard, its
failures are no longer collisions but stalls: the guard holds the body in front of a gap it
does not fit or a wall indoors, and the action branch keeps asking to go on. Only rollouts
with the guard visit those states, so the expert can label the way out of them (turn to the
detour, find the door). ``start_scan`` adds the node's look-around at the start
(``ea_nav_core.heading_scan``), so the round also labels the states it leaves the body in: a
body the scan turned away from a passage it fits is shown the turn back (round 11 on).

Files: ``episode_NNNNN.npz`` with the keys of ``sim.episodes`` plus ``label_poses``, ``beta``,
``guard``, ``use_correction``, ``start_scan``; written atomically, existing files are kept
(a killed round resumes).
"""

from __future__ import annotations

from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

__all__ = ['dagger_episode', 'generate_dagger_round']

_STATE: dict = {}  # per worker process: the policy loaded once


def _worker_init(checkpoint: str, threads: int) -> None:
    import torch

    from ea_nav_core.policy import Policy

    torch.set_num_threads(threads)
    _STATE['policy'] = Policy.load(checkpoint)


def dagger_episode(
    policy,
    spec,
    beta: float,
    image_size: int,
    seed: int,
    guard: bool = False,
    use_correction: bool = False,
    world=None,
    start_scan: bool = False,
) -> dict[str, np.ndarray]:
    """Arrays of one DAgger episode of ``spec`` (an ``episodes.EpisodeSpec``); ``guard``,
    ``use_correction`` and ``start_scan``: the controller the policy drives through (module
    docstring); ``world``: a ``sim.worlds.World`` to use instead of the spec's."""
    from ea_nav_core.evaluate.closed_loop import Observation, step_limit
    from ea_nav_core.evaluate.controllers import PolicyController, simulated_depth_guard
    from ea_nav_core.frames import odom_to_base
    from ea_nav_core.sim.camera import CameraConfig
    from ea_nav_core.sim.episodes import episode_metadata, spec_world
    from ea_nav_core.sim.expert import PathPlanner, expert_plan
    from ea_nav_core.sim.simulator import CONTROL_DT_S, Simulator
    from ea_nav_core.sim.worlds import route_taken

    world = spec_world(spec) if world is None else world
    body = spec.body
    camera = CameraConfig(image_size, image_size)
    sim = Simulator(world, body, camera, seed=seed)
    planner = PathPlanner(world, body.embodiment)
    cfg = policy.cfg
    stride = int(round(cfg.horizon_dt_s / CONTROL_DT_S))
    controller = PolicyController(
        policy,
        body,
        use_correction=use_correction,
        name='dagger',
        guard=simulated_depth_guard(body, image_size) if guard else None,
        start_scan=start_scan,
    )
    controller.reset()
    rng = np.random.default_rng([seed, 17])
    rows: dict[str, list] = {k: [] for k in ('rgb', 'depth', 'pose', 'action', 'label')}
    trail = [sim.pose[:2]]
    for _ in range(step_limit(world, body, CONTROL_DT_S)):
        plan = expert_plan(
            planner, body, sim.pose, sim.v, sim.w, cfg.horizon * stride, CONTROL_DT_S
        )
        if plan is None:
            break
        poses, expert_cmd = plan
        rgb, depth = sim.render()
        odom = sim.odometry.as_tuple()
        goal = odom_to_base(np.asarray(world.goal, np.float64), np.asarray(odom[:3]))
        obs = Observation(rgb, depth, goal.astype(np.float32), sim.time_s, odom[:3], sim)
        cmd = controller.act(obs)
        if rng.random() < beta:
            cmd = expert_cmd
        rows['rgb'].append(rgb)
        rows['depth'].append(depth.astype(np.float16))
        rows['pose'].append(odom[:3])
        rows['action'].append(cmd)
        rows['label'].append(poses[stride - 1 :: stride])
        result = sim.step(*cmd)
        trail.append(result.pose[:2])
        if result.collided or result.arrived:
            break
    n = len(rows['pose'])
    return {
        'rgb': np.stack(rows['rgb']) if n else np.zeros((0, image_size, image_size, 3), np.uint8),
        'depth': np.stack(rows['depth']) if n else np.zeros((0, image_size, image_size)),
        'pose': np.array(rows['pose'], np.float32).reshape(n, 3),
        'action': np.array(rows['action'], np.float32).reshape(n, 2),
        'label_poses': np.array(rows['label'], np.float32).reshape(n, cfg.horizon, 3),
        **episode_metadata(world, spec, camera, CONTROL_DT_S),
        'success': np.bool_(sim.arrived and sim.collision_count == 0),
        'collided': np.bool_(sim.collision_count > 0),
        'route': np.str_(route_taken(world, np.array(trail)) or ''),
        'beta': np.float32(beta),
        'guard': np.bool_(guard),
        'use_correction': np.bool_(use_correction),
        'start_scan': np.bool_(start_scan),
    }


def _write(job) -> tuple[bool, bool, int]:
    path, spec, beta, image_size, seed, guard, use_correction, start_scan = job
    from ea_nav_core.atomic_files import write_npz_atomic

    data = dagger_episode(
        _STATE['policy'],
        spec,
        beta,
        image_size,
        seed,
        guard,
        use_correction,
        start_scan=start_scan,
    )
    write_npz_atomic(path, data)
    return bool(data['success']), bool(data['collided']), len(data['pose'])


def generate_dagger_round(
    checkpoint: str | Path,
    out_dir: str | Path,
    n: int,
    kinds,
    categories,
    seed: int,
    beta: float,
    image_size: int = 64,
    workers: int = 2,
    random_heading_prob: float = 0.5,
    progress: bool = True,
    guard: bool = False,
    use_correction: bool = False,
    start_scan: bool = False,
    pairs=(),
) -> dict:
    """Write ``n`` DAgger episodes of the policy in ``checkpoint`` to ``out_dir``.

    Episode i draws its world and body from (``seed``, i) as ``sim.episodes`` does (from
    ``pairs`` of (kind, category) when given, ``episode_spec``); ``beta``:
    probability of executing the expert's command at a tick; ``guard``, ``use_correction``,
    ``start_scan``: the controller the policy drives through (module docstring). Returns counts.
    """
    from tqdm import tqdm

    from ea_nav_core.sim.episodes import episode_spec

    if not 0.0 <= beta <= 1.0:
        raise ValueError(f'beta must be in [0, 1], got {beta}')
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / f'episode_{i:05d}.npz' for i in range(n)]
    todo = [i for i in range(n) if not paths[i].exists()]
    jobs = [
        (
            paths[i],
            episode_spec(
                seed, i, kinds, categories, random_heading_prob=random_heading_prob, pairs=pairs
            ),
            beta,
            image_size,
            seed * 100_003 + i,
            guard,
            use_correction,
            start_scan,
        )
        for i in todo
    ]
    counts = {'episodes': n, 'new': len(todo), 'success': 0, 'collided': 0, 'states': 0}
    bar = tqdm(total=n, initial=n - len(todo), desc='dagger', unit='ep', disable=not progress)
    with ProcessPoolExecutor(
        workers, initializer=_worker_init, initargs=(str(checkpoint), 1)
    ) as ex:
        for ok, hit, states in ex.map(_write, jobs):
            counts['success'] += ok
            counts['collided'] += hit
            counts['states'] += states
            bar.update(1)
            done = bar.n - (n - len(todo))
            bar.set_postfix(sr=f'{counts["success"]}/{done}', cr=f'{counts["collided"]}/{done}')
    bar.close()
    return counts
