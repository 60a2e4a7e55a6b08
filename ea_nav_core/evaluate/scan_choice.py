"""Which way the look-around faces, without driving: the heading it would choose at the start of
each Table 5 world, and whether that heading points at the size-appropriate route.

The node's look-around (``ea_nav_core.heading_scan``) scores each heading by the plan the policy
makes from that heading's frame alone and faces the best (or keeps the start heading when it
scores at least ``accept_score``). Table 5's route match mostly follows that choice (model card,
"Table 5 with more time"), and the closed loop takes 17-23 minutes for 720 episodes; this takes
about six on the two cores (one process). For each distinct (kind, seed, robot, size) of a
Table 5 episode CSV:

1. the body at the world's start, at ``headings`` headings from the start heading round the
   circle (counter-clockwise, as the scan turns), each scored like the scan (history reset,
   ``heading_scan.plan_score`` of the raw plan with the node's settings for the body);
2. the choice: the start heading when it scores at least ``accept_score``, else the best;
3. the route it points at: the route region (``World.routes``) whose centre's bearing from the
   start is closest to the chosen heading. A **match** is the expected route (the expert's).

``score_fit`` (``ea-nav scan-fit DIR``) asks the narrower question on a folder of still views
(``train.scan_views``, e.g. ``ea-nav scan-views`` with a seed no training used): how closely the
policy's score of each view follows the expert's label for it (the mean within-world
correlation over a world's headings, the mean absolute error, and how often the policy's best
heading is within one heading step of the expert's best).

The same choice is made with the expert's plan from rest as the score (``expert`` rows: what a
policy that had learned ``train.scan_views``' labels would choose; its ceiling). Rates carry
their Wilson 95 % interval. It is a proxy: the closed loop can still turn off the chosen way
(and the scan's own turn samples headings at the tick rate, not exactly these). Over four
checkpoints its per-cell changes against r11 followed the closed loop's at a correlation of
only +0.18 (``reports/tried_scan_views/``): it diagnoses the choice, it does not rank models.
``ea-nav scan-choice CSV --checkpoint CKPT`` prints the table (``--out`` writes it).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ea_nav_core.evaluate.report import fmt_rate
from ea_nav_core.frames import wrap_angle
from ea_nav_core.heading_scan import DEFAULT_SCAN_ACCEPT_SCORE, plan_score

__all__ = [
    'ScanChoice',
    'choose_heading',
    'scan_choice',
    'scan_choice_markdown',
    'score_fit',
    'table5_starts',
]


@dataclass(frozen=True)
class ScanChoice:
    kind: str
    seed: int
    robot: str
    size: str
    expected_route: str
    policy_route: str  # the route region the policy's choice points at
    expert_route: str  # the same with the expert's plan from rest as the score
    start_score: float  # the policy's score of the start heading
    scanned: bool  # the start heading scored under accept_score


def choose_heading(yaws, scores, accept_score: float) -> tuple[float, bool]:
    """(chosen yaw, scanned): ``yaws[0]`` (the start) when it scores at least ``accept_score``,
    else the best-scoring yaw (the first of equals)."""
    scores = np.asarray(scores, np.float64)
    if scores[0] >= accept_score:
        return float(yaws[0]), False
    return float(yaws[int(np.argmax(scores))]), True


def _pointed_route(world, yaw: float) -> str:
    """The route region whose centre's bearing from the start is closest to ``yaw``."""
    from ea_nav_core.evaluate.route_view import route_bearing

    def error(name: str) -> float:
        bearing = math.radians(route_bearing(world, name)[0]) + world.start[2]
        return abs(wrap_angle(bearing - yaw))

    return min(world.routes, key=error, default='')


def _policy_score(policy, rgb, depth_m, goal_base, embodiment, settings) -> float:
    """The look-around's score of one frame: the plan from it alone (history reset), scored
    by ``heading_scan.plan_score`` as ``control.plan_and_decide`` scores a scanning tick."""
    policy.reset()
    plan = policy.step(rgb, depth_m, goal_base, embodiment, 0.0, **settings.policy_kwargs())
    return plan_score(
        plan.raw_actions, plan.raw_distances, settings.max_linear_speed, settings.risk_threshold_m
    )


def _start_choice(policy, kind, seed, robot, size, expected, headings, accept_score, image_size):
    from ea_nav_core.control import ControlSettings
    from ea_nav_core.data.view_labels import label_score, view_label
    from ea_nav_core.evaluate.parallel import body_profile
    from ea_nav_core.frames import odom_to_base
    from ea_nav_core.sim.camera import CameraConfig
    from ea_nav_core.sim.expert import PathPlanner
    from ea_nav_core.sim.simulator import Simulator
    from ea_nav_core.sim.worlds import make_world

    world = make_world(kind, seed)
    body = body_profile(robot, size)
    sim = Simulator(world, body, CameraConfig(image_size, image_size), seed=seed)
    planner = PathPlanner(world, body.embodiment)
    settings = ControlSettings(
        max_linear_speed=body.max_linear_speed, max_angular_speed=body.max_angular_speed
    )
    cfg = policy.cfg
    x, y, yaw0 = (float(a) for a in world.start)
    yaws = yaw0 + np.arange(headings) * (2.0 * math.pi / headings)
    ours, experts = [], []
    for yaw in yaws:
        pose = (x, y, float(yaw))
        sim.reset(pose)
        rgb, depth = sim.render()
        goal = odom_to_base(np.asarray(world.goal, np.float64), np.array(pose))
        ours.append(
            _policy_score(policy, rgb, depth, goal.astype(np.float32), body.embodiment, settings)
        )
        label = view_label(planner, body, pose, cfg.horizon, cfg.horizon_dt_s)
        experts.append(
            -1.0
            if label is None
            else label_score(pose, label, body.max_linear_speed, cfg.horizon_dt_s)
        )
    chosen, scanned = choose_heading(yaws, ours, accept_score)
    chosen_expert, _ = choose_heading(yaws, experts, accept_score)
    return ScanChoice(
        kind, seed, robot, size, expected,
        _pointed_route(world, chosen), _pointed_route(world, chosen_expert),
        float(ours[0]), scanned,
    )  # fmt: skip


def table5_starts(rows: Iterable[dict]) -> list[tuple[str, int, str, str, str]]:
    """Distinct (kind, seed, robot, size, expected route) of Table 5 episode rows, in order."""
    seen: dict[tuple, None] = {}
    for row in rows:
        route = row.get('expected_route', '')
        if not route:
            continue
        key = (row['world'], int(row['seed']), row['robot'], row['size'], route)
        seen.setdefault(key, None)
    if not seen:
        raise ValueError('no Table 5 rows with an expected_route in the CSV')
    return list(seen)


def scan_choice(
    checkpoint: str,
    rows: Iterable[dict],
    headings: int = 24,
    accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE,
    image_size: int = 64,
    progress: bool = True,
) -> list[ScanChoice]:
    """One ``ScanChoice`` per distinct start of Table 5 episode rows (module docstring)."""
    from tqdm import tqdm

    from ea_nav_core.policy import Policy

    if headings < 2:
        raise ValueError(f'scan-choice needs at least 2 headings, got {headings}')
    starts = table5_starts(rows)
    policy = Policy.load(checkpoint)
    return [
        _start_choice(policy, *s, headings, accept_score, image_size)
        for s in tqdm(starts, desc='scan choice', unit='start', disable=not progress)
    ]


def scan_choice_markdown(choices: list[ScanChoice], title: str = '') -> str:
    """Per (robot, kind, size) and pooled: the share of starts whose choice points at the
    expected route, for the policy and for the expert's scores, and how often it scanned."""
    groups: dict[tuple[str, str, str], list[ScanChoice]] = {}
    for c in choices:
        groups.setdefault((c.robot, c.kind, c.size), []).append(c)
    lines = [f'# {title or "Where the look-around faces at the start"}', '']
    lines += [
        '| robot | kind | size | n | policy points at the expected route, % [95 %] '
        '| expert scores, % [95 %] | scanned, % |',
        '|---|---|---|---|---|---|---|',
    ]
    for (robot, kind, size), cs in [*groups.items(), (('all', '', ''), choices)]:
        ours = [c.policy_route == c.expected_route for c in cs]
        expert = [c.expert_route == c.expected_route for c in cs]
        scanned = 100.0 * sum(c.scanned for c in cs) / len(cs)
        lines.append(
            f'| {robot} | {kind} | {size} | {len(cs)} | {fmt_rate(sum(ours), len(cs))} '
            f'| {fmt_rate(sum(expert), len(cs))} '
            f'| {scanned:.0f} |'
        )
    return '\n'.join(lines) + '\n'


def _view_score(policy, data) -> tuple[float, float]:
    """(expert's label score, policy's score) of one still-view file's arrays."""
    from ea_nav_core.control import ControlSettings
    from ea_nav_core.data.view_labels import label_score
    from ea_nav_core.embodiment import Embodiment
    from ea_nav_core.frames import odom_to_base

    limits = data['limits']
    pose = data['pose'][0].astype(np.float64)
    label = label_score(pose, data['label_poses'][0], float(limits[0]), policy.cfg.horizon_dt_s)
    settings = ControlSettings(
        max_linear_speed=float(limits[0]), max_angular_speed=float(limits[1])
    )
    goal = odom_to_base(data['goal_odom'].astype(np.float64), pose).astype(np.float32)
    embodiment = Embodiment(*(float(v) for v in data['embodiment']))
    depth = data['depth'][0].astype(np.float32)
    return label, _policy_score(policy, data['rgb'][0], depth, goal, embodiment, settings)


def score_fit(checkpoint: str, folder: str | Path, progress: bool = True) -> dict:
    """How the policy's look-around score of each still view in ``folder`` follows the
    expert's label (module docstring): views, worlds, mean within-world correlation, mean
    absolute error (a score of -1, risky, counts as 0) and the share of worlds whose best
    heading is within one heading step of the expert's."""
    from tqdm import tqdm

    from ea_nav_core.data.sim_dataset import episode_files
    from ea_nav_core.policy import Policy

    files = [f for f in episode_files(folder) if f.stem.count('_') == 2]
    if not files:
        raise ValueError(
            f'{folder} holds no still views (episode_IIIII_JJ.npz files of ea-nav scan-views)'
        )
    policy = Policy.load(checkpoint)
    worlds: dict[str, list[tuple[float, float]]] = {}
    for f in tqdm(files, desc='scan fit', unit='view', disable=not progress):
        with np.load(f, allow_pickle=False) as data:
            worlds.setdefault(f.stem.split('_')[1], []).append(_view_score(policy, data))
    corr, near, errors = [], [], []
    for pairs in worlds.values():
        a = np.asarray(pairs, np.float64)
        errors.extend(np.abs(a[:, 0] - np.clip(a[:, 1], 0.0, None)))
        if len(a) > 1 and a[:, 0].std() > 0 and a[:, 1].std() > 0:
            corr.append(float(np.corrcoef(a[:, 0], a[:, 1])[0, 1]))
        steps = abs(int(np.argmax(a[:, 0])) - int(np.argmax(a[:, 1])))
        near.append(min(steps, len(a) - steps) <= 1)
    return {
        'views': len(files),
        'worlds': len(worlds),
        'correlation': float(np.mean(corr)) if corr else float('nan'),
        'mae': float(np.mean(errors)),
        'best_within_one_step': float(np.mean(near)),
    }
