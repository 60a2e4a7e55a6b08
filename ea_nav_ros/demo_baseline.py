"""The depth-only reactive baseline on the demo's worlds and bodies (``ea-nav-demo --baseline``).

The demo's question is whether the learned policy, through the node, beats a controller that
only steers away from what the depth image shows. This runs that controller
(``ea_nav_core.evaluate.reactive``) in closed loop on the same world seeds, the same two bodies
and the same time limit, in the simulator directly (no ROS: it is deterministic and takes a few
seconds a body), and counts route match, SR and CR as the demo does. Its episodes go into the
demo's ``summary.json`` under ``baseline``.
"""

from __future__ import annotations

from ea_nav_core.evaluate.closed_loop import run_episode
from ea_nav_core.evaluate.controllers import simulated_camera
from ea_nav_core.evaluate.experiments_closed_loop import route_match
from ea_nav_core.evaluate.navigation import expected_route
from ea_nav_core.evaluate.reactive import ReactiveController
from ea_nav_core.metrics import wilson_interval
from ea_nav_core.sim.simulator import CONTROL_DT_S
from ea_nav_core.sim.worlds import make_world
from ea_nav_ros.sim_rig import robot_with_body

__all__ = ['reactive_baseline', 'baseline_lines']

BODIES = ('small', 'large')


def reactive_baseline(
    world_kind: str,
    seeds: list[int],
    robot: str,
    scales: dict[str, float],
    max_seconds: float,
    image_size: int = 64,
) -> dict:
    """Episodes and totals of the reactive baseline: ``{'episodes': [...], 'totals': {label:
    {'episodes', 'route_match', 'success', 'collided'}}}`` with labels ``small``, ``large`` and
    ``both``."""
    max_steps = max(1, int(round(max_seconds / CONTROL_DT_S)))
    episodes = []
    for seed in seeds:
        world = make_world(world_kind, seed)
        for label in BODIES:
            profile = robot_with_body(robot, scales[label])
            controller = ReactiveController(profile, *simulated_camera(profile, image_size))
            out = run_episode(world, profile, controller, 'reactive', label, max_steps=max_steps)
            expected = expected_route(world, profile)
            episodes.append(
                {
                    'seed': seed,
                    'label': label,
                    'success': bool(out.success),
                    'collided': bool(out.collided),
                    'route': out.route,
                    'expert_route': expected,
                    'route_match': route_match(out, expected),
                }
            )
    totals = {}
    for label in (*BODIES, 'both'):
        sel = [e for e in episodes if label == 'both' or e['label'] == label]
        totals[label] = {
            'episodes': len(sel),
            'route_match': sum(e['route_match'] for e in sel),
            'success': sum(e['success'] for e in sel),
            'collided': sum(e['collided'] for e in sel),
        }
    return {'episodes': episodes, 'totals': totals}


def _rate(k: int, n: int) -> str:
    lo, hi = wilson_interval(k, n)
    return f'{k}/{n} [{100 * lo:.0f}, {100 * hi:.0f} %]'


def baseline_lines(ours: dict, baseline: dict) -> list[str]:
    """Lines that set the node's totals (``demo.seed_totals`` per label) beside the
    baseline's, each count with its Wilson 95 % interval."""
    lines = ['  depth-only reactive baseline on the same worlds and bodies (no ROS):']
    for label in (*BODIES, 'both'):
        a, b = ours[label], baseline['totals'][label]
        lines.append(
            f'  {label:<6} SR node {_rate(a["success"], a["episodes"])} vs reactive '
            f'{_rate(b["success"], b["episodes"])}; CR node '
            f'{_rate(a["collided"], a["episodes"])} vs reactive '
            f'{_rate(b["collided"], b["episodes"])}; route match node {a["route_match"]} vs '
            f'reactive {b["route_match"]}'
        )
    return lines
