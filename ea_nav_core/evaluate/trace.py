"""One closed-loop episode tick by tick: what the controller decided and what the plan said.

``ea-nav trace --kind overhang --seed 1640036 --robot go2 --size Body`` runs the node's method
(``ours_scan``: correction, look-around, goal capture, depth guard) in one world and prints a
row per tick (every ``--every``-th; ``--out`` writes them all as CSV):

=================  =======================================================================
column             what
=================  =======================================================================
tick               control tick, from 1
state              ``ea_nav_core.control.State`` of the tick's decision
cmd_v, cmd_w       the command sent (m/s, rad/s)
true_v             the body's forward speed in the simulator before the command (m/s)
plan_v0, plan_w0   the final plan's first action (``Plan.cmd`` before clamping)
plan_v_mean        the final plan's mean forward speed over its H actions (m/s)
plan_v_last        its last action's forward speed (m/s)
min_pred_m         Spatial Perception's smallest predicted distance along the raw plan (m)
correction_deg     the rotation applied to a risky plan ('' when none)
x, y, yaw          the true pose before the command (m, m, rad)
goal_m             the distance to the goal before the command (m)
=================  =======================================================================

What it showed first (2026-12-25): the policy cannot see its own speed, so its plan starts near
standstill from any frame and ramps up (the Go2 driving 0.36 m/s gets a first action of 0.05);
the node sends the first action, so a body that gains little speed per tick (the Go2: 0.15 of
its 1.0 m/s) can settle at a crawl with the plan's mean at 0.55 m/s (the model card, "Measured
(2026-12-25, night)").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ['TRACE_COLUMNS', 'TraceResult', 'trace_episode', 'trace_csv', 'trace_table']

TRACE_COLUMNS = (
    'tick',
    'state',
    'cmd_v',
    'cmd_w',
    'true_v',
    'plan_v0',
    'plan_w0',
    'plan_v_mean',
    'plan_v_last',
    'min_pred_m',
    'correction_deg',
    'x',
    'y',
    'yaw',
    'goal_m',
)


@dataclass
class TraceResult:
    outcome: object  # ``closed_loop.EpisodeOutcome``
    rows: list[dict]  # one per tick, keys ``TRACE_COLUMNS``


def trace_episode(
    checkpoint: str,
    kind: str,
    seed: int,
    robot: str,
    size: str = '',
    *,
    speed_lookahead_steps: int = 0,
    max_steps: int = 0,
    image_size: int = 64,
) -> TraceResult:
    """Run ``ours_scan`` (the node's method) with ``checkpoint`` in world (``kind``, ``seed``)
    for ``robot`` (``size``: '' its own body, else 'Body' / 'Body+' / 'Body++') and record each
    tick. ``max_steps`` 0: the evaluation's step limit. In this process, one torch thread."""
    from ea_nav_core.evaluate import parallel
    from ea_nav_core.evaluate.closed_loop import run_episode
    from ea_nav_core.policy import resolve_correction_threshold
    from ea_nav_core.sim.worlds import make_world

    tau = resolve_correction_threshold(checkpoint, None)
    spec = parallel.PolicySpec(
        checkpoint,
        tau,
        True,
        'full',
        start_scan=True,
        speed_lookahead_steps=int(speed_lookahead_steps),
    )
    parallel._init({'ours_scan': spec}, threads=1)
    world = make_world(kind, int(seed))
    profile = parallel.body_profile(robot, size)
    controller = parallel.make_controller('ours_scan', profile, world, image_size)
    rows: list[dict] = []
    act = controller.act

    def recording_act(obs):
        sim = obs.sim
        before = (sim.x, sim.y, sim.yaw, sim.v)
        v, w = act(obs)
        decision, plan = controller.last_decision, controller.last_plan
        row = dict.fromkeys(TRACE_COLUMNS, '')
        row.update(tick=len(rows) + 1, cmd_v=float(v), cmd_w=float(w), true_v=before[3])
        row.update(x=before[0], y=before[1], yaw=before[2])
        row['goal_m'] = math.hypot(world.goal[0] - before[0], world.goal[1] - before[1])
        row['state'] = str(decision.state) if decision is not None else ''
        if plan is not None:
            actions = np.asarray(plan.actions, np.float64)
            row.update(plan_v0=actions[0, 0], plan_w0=actions[0, 1])
            row.update(plan_v_mean=float(actions[:, 0].mean()), plan_v_last=actions[-1, 0])
            row['min_pred_m'] = float(np.min(plan.raw_distances))
            if plan.correction_deg is not None:
                row['correction_deg'] = float(plan.correction_deg)
        rows.append(row)
        return v, w

    controller.act = recording_act
    outcome = run_episode(
        world,
        profile,
        controller,
        'ours_scan',
        f'{robot}:{size}' if size else robot,
        image_size=image_size,
        max_steps=max_steps or None,
        seed=world.seed,
    )
    return TraceResult(outcome, rows)


def _cell(value) -> str:
    if isinstance(value, float):
        return f'{value:.3f}'
    return str(value)


def trace_csv(rows: list[dict]) -> str:
    """All rows as CSV text with a header of ``TRACE_COLUMNS``."""
    lines = [','.join(TRACE_COLUMNS)]
    lines += [','.join(_cell(r[c]) for c in TRACE_COLUMNS) for r in rows]
    return '\n'.join(lines) + '\n'


def trace_table(result: TraceResult, every: int = 10) -> str:
    """The outcome and every ``every``-th tick (and the last) as a Markdown table."""
    o = result.outcome
    verdict = 'arrived' if o.success else 'collided' if o.collided else 'timed out'
    head = (
        f'{o.body} in {o.world_kind} {o.world_seed}: {verdict} after {o.steps} ticks, route '
        f'{o.route or "none"}, {o.path_length_m:.2f} m driven, {o.final_goal_m:.2f} m from the '
        'goal at the end'
    )
    keep = [r for r in result.rows if (r['tick'] - 1) % max(1, every) == 0]
    if result.rows and keep[-1] is not result.rows[-1]:
        keep.append(result.rows[-1])
    lines = [head, '', '| ' + ' | '.join(TRACE_COLUMNS) + ' |']
    lines.append('|' + '---|' * len(TRACE_COLUMNS))
    lines += ['| ' + ' | '.join(_cell(r[c]) for c in TRACE_COLUMNS) + ' |' for r in keep]
    return '\n'.join(lines)
