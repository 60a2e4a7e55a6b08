"""ea-nav-demo: the sim bridge and the ea_nav node drive a small and a large body through ``gap``.

``ea-nav-demo --out out/demo [--seed 0 | --seeds 0-9] [--robot turtlebot4] [--small 1.0]
[--large 2.0]``

For each body (the robot's footprint scaled by ``--small`` and ``--large``; height, P_max,
limits and camera unchanged) one ROS 2 context holds three nodes on one executor, talking over
DDS exactly as on a robot: ``ea_nav_sim_bridge`` (the world, in lockstep: sim time waits for
each control tick's cmd_vel, so a slow CPU slows the episode instead of changing it), ``ea_nav``
(the navigation node on the shipped checkpoint, ``use_sim_time``, its tick watchdog on sim
time because lockstep holds sim time while a tick runs) and a monitor that records
every topic and reads ``/ea_nav/plan``, ``/ea_nav/markers`` and the bridge's ``~/status``.

One seed (``--seed``, default 0) writes under OUT: ``routes.png`` (top-down: obstacles, both
driven routes, the expert's route for each body dashed, predicted risky waypoints of the plans,
collisions, SR/CR in the title), ``run_<label>/`` (rosbag2 MCAP of each run: the bridge's
topics, cmd_vel, the node's plan, markers and diagnostics, the bridge status) and
``summary.json``; prints SR / CR / SPL.

Several seeds (``--seeds 0-9``, ``--seeds 0 1 2``, ``--seeds 0-4 7``) write the same for each
seed under ``OUT/seed_<n>/`` and then print, per body and for both together, route match (as
in the evaluation's Table 5: the body reached the goal, without a collision, by the expert's
route region for that body), SR and CR with counts (``SR 7/10``) and SPL; ``OUT/summary.json``
holds these and one line per episode.

Risky waypoints: the node colours each plan waypoint by its predicted clearance d (red 1,
green 2d / (2 delta) below the risk threshold delta); a waypoint whose green channel is below 1
has d < delta and is drawn as risky, placed in the world with the odometry pose of its tick.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
import threading
import time
from bisect import bisect_right
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import qos_profile_sensor_data
from rclpy.serialization import deserialize_message

from ea_nav_core.checkpoints import default_checkpoint_path
from ea_nav_core.evaluate.experiments_closed_loop import route_match
from ea_nav_core.frames import base_to_odom
from ea_nav_core.metrics import navigation_metrics
from ea_nav_core.sim import Expert, make_world, route_taken
from ea_nav_ros.cdr import rclpy_message_class
from ea_nav_ros.demo_plot import plot_routes
from ea_nav_ros.params import embodiment_parameters
from ea_nav_ros.qos import LATCHED, QUIET_SUB
from ea_nav_ros.sim_bridge import SimBridge
from ea_nav_ros.sim_rig import DEFAULT_RIG, episode_metadata, robot_with_body
from ea_nav_ros.spinning import SpinThread, shutdown_executor
from ea_nav_ros.startup import checkpoint_is_untrained
from msg_adapters import odometry_to_pose2d, stamp_to_ns, topics
from msg_adapters.bags import BAG_EPOCH_NS, BagWriter
from msg_adapters.stamps import NS_PER_S

__all__ = ['BodyRun', 'main', 'parse_seeds', 'plot_routes', 'run_body', 'seed_totals']

# Sim time per body before the demo calls it a timeout. On gap seed 0 the privileged expert
# needs 19.1 s through the gap (x1 TurtleBot 4) and 30.4 s by the detour (x2); the r4 policy
# took 22.6 s (x1) and, for x2, first tried the gap, corrected and stop-turned in front of it,
# then took the detour and arrived after 86.7 s (closed loop, ``ea_nav_core.evaluate``). 75 s
# cut that run off; 120 s (about 4x the expert) leaves room without hiding a stuck body for
# long. The evaluation's own limit (``closed_loop.step_limit``: 2x the straight-line time at
# top speed + 10 s, 47 s here) is stricter, and it is what the tables count.
DEFAULT_MAX_SIM_S = 120.0
DEMO_LOCKSTEP_TIMEOUT_S = 10.0  # s of wall time the world waits for a tick's cmd_vel

# topic -> (owning node, QoS) of what the monitor records, under topics.bag_name
_RECORDED = {
    topics.TOPIC_RGB: (topics.NODE_NAME, 'sensor'),
    topics.TOPIC_DEPTH: (topics.NODE_NAME, 'sensor'),
    topics.TOPIC_CAMERA_INFO: (topics.NODE_NAME, 'sensor'),
    topics.TOPIC_ODOM: (topics.NODE_NAME, 'sensor'),
    topics.TOPIC_GOAL: (topics.NODE_NAME, 'latched'),
    topics.TOPIC_CMD_VEL: (topics.NODE_NAME, 'default'),
    topics.TOPIC_PLAN: (topics.NODE_NAME, 'default'),
    topics.TOPIC_MARKERS: (topics.NODE_NAME, 'default'),
    topics.TOPIC_DIAGNOSTICS: (topics.NODE_NAME, 'default'),
    topics.TOPIC_SIM_STATUS: (topics.SIM_BRIDGE_NODE_NAME, 'default'),
}


@dataclass
class BodyRun:
    """One body's episode: what happened and what the policy predicted (world frame, m)."""

    label: str
    embodiment_m: list[float]
    success: bool = False
    collided: bool = False
    collisions: int = 0
    arrival_time_s: float | None = None
    sim_time_s: float = 0.0
    wall_time_s: float = 0.0
    path_length_m: float = 0.0
    shortest_path_m: float = math.nan  # the expert's planned route for this body
    route: str | None = None
    expert_route: str | None = None
    ticks: int = 0
    plans: int = 0
    risky_plans: int = 0
    states: dict[str, int] = field(default_factory=dict)
    trajectory: list[list[float]] = field(default_factory=list)  # (x, y) from odom
    expert_path: list[list[float]] = field(default_factory=list)
    risky_points: list[list[float]] = field(default_factory=list)
    collision_points: list[list[float]] = field(default_factory=list)
    bag: str = ''
    bag_messages: dict[str, int] = field(default_factory=dict)


class _Monitor:
    """Records every topic (raw CDR) at bridge sim time; decodes odom, markers, diagnostics."""

    def __init__(self, context: Context, bridge: SimBridge) -> None:
        self.node = Node('ea_nav_demo_monitor', context=context)
        self.bridge = bridge
        self._lock = threading.Lock()
        self.recorded: list[tuple[int, int, str, str, bytes]] = []  # ns, seq, topic, type, cdr
        self.odom: list[tuple[int, tuple[float, float, float]]] = []  # (stamp ns, pose)
        self.risky_points: list[tuple[float, float]] = []
        self.plans = 0
        self.risky_plans = 0
        self.states: dict[str, int] = {}
        qos = {'sensor': qos_profile_sensor_data, 'latched': LATCHED, 'default': 50}
        decoders = {
            topics.TOPIC_ODOM: self._on_odom,
            topics.TOPIC_MARKERS: self._on_markers,
            topics.TOPIC_DIAGNOSTICS: self._on_diagnostics,
        }
        for topic, (owner, kind) in _RECORDED.items():
            msgtype = topics.MESSAGE_TYPES[topic]
            cls = rclpy_message_class(msgtype)
            self.node.create_subscription(
                cls,
                topics.resolved(topic, owner),
                self._recorder(topics.bag_name(topic, owner), msgtype, cls, decoders.get(topic)),
                qos[kind],
                raw=True,
                **QUIET_SUB,
            )

    def _recorder(self, name: str, msgtype: str, cls, decode):
        def callback(data: bytes) -> None:
            now = self.bridge.sim_time_ns
            with self._lock:
                self.recorded.append((now, len(self.recorded), name, msgtype, bytes(data)))
            if decode is not None:
                decode(deserialize_message(data, cls))

        return callback

    def _on_odom(self, msg) -> None:
        stamp = stamp_to_ns(msg.header.stamp)
        pose = tuple(float(v) for v in odometry_to_pose2d(msg))
        with self._lock:
            if not self.odom or stamp > self.odom[-1][0]:
                self.odom.append((stamp, pose))

    def pose_at(self, stamp_ns: int) -> tuple[float, float, float] | None:
        """The latest odometry pose stamped at or before ``stamp_ns``."""
        with self._lock:
            i = bisect_right([s for s, _ in self.odom], stamp_ns) - 1
            return self.odom[i][1] if i >= 0 else None

    def _on_markers(self, msg) -> None:
        spheres = [m for m in msg.markers if m.ns == topics.PLAN_MARKER_NS]
        if not spheres:
            return
        marker = spheres[0]
        pose = self.pose_at(stamp_to_ns(marker.header.stamp))
        risky = [
            (p.x, p.y)
            for p, c in zip(marker.points, marker.colors, strict=True)
            if c.g < 1.0 - 1e-6
        ]
        with self._lock:
            self.plans += 1
            self.risky_plans += bool(risky)
        if pose is None or not risky:
            return
        with self._lock:
            self.risky_points += [tuple(p) for p in base_to_odom(risky, pose).tolist()]

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name != topics.DIAGNOSTIC_NAME:
                continue
            state = next((kv.value for kv in status.values if kv.key == 'state'), 'unknown')
            with self._lock:
                self.states[state] = self.states.get(state, 0) + 1


def _write_bag(path: Path, recorded, custom: dict[str, str]) -> dict[str, int]:
    with BagWriter(path, custom_data=custom) as writer:
        for stamp_ns, _, topic, msgtype, data in sorted(recorded):
            writer.write_raw(
                topic, msgtype, BAG_EPOCH_NS + stamp_ns, data
            )  # log time: epoch + sim
        return dict(writer.message_counts)


class _Session:
    """One ROS 2 context whose nodes spin on one MultiThreadedExecutor in a thread."""

    def __init__(self) -> None:
        self.context = Context()
        rclpy.init(context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=4, context=self.context)
        self.nodes: list[Node] = []
        self._spinner: SpinThread | None = None

    def add(self, node: Node) -> Node:
        self.nodes.append(node)
        return node

    def spin(self) -> None:
        for node in self.nodes:
            self.executor.add_node(node)
        self._spinner = SpinThread(self.executor).start()

    def close(self) -> None:
        nodes = self.nodes[::-1]
        if self._spinner is not None:
            self._spinner.stop()  # the spin loop ends first (SpinThread)
        shutdown_executor(self.executor)  # and waits for callbacks already dispatched
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def _new_run(label: str, world, profile) -> BodyRun:
    """The run record with the expert's route for this body (straight line if it has none)."""
    body = profile.embodiment
    run = BodyRun(label, [round(float(v), 4) for v in body.as_vector()])
    expert = Expert(world, profile)
    if expert.path is not None:
        run.expert_path = expert.path.tolist()
        run.shortest_path_m = float(np.linalg.norm(np.diff(expert.path, axis=0), axis=1).sum())
        run.expert_route = route_taken(world, expert.path)
    else:
        run.shortest_path_m = float(math.dist(world.start[:2], world.goal))
    return run


def _body_parameters(body) -> list[Parameter]:
    return [Parameter(k, value=v) for k, v in embodiment_parameters(body).items()]


def _wait_for_episode_end(rig, wall_start: float, max_sim_s: float, max_wall_s: float) -> None:
    """Return at the sim time limit, at the wall time limit or 0.5 s of sim time after arrival."""
    after_arrival_ns = int(0.5 * NS_PER_S)
    while time.monotonic() - wall_start < max_wall_s:
        time.sleep(0.05)
        if rig.now_ns >= max_sim_s * NS_PER_S:
            return
        if rig.arrival_ns is not None and rig.now_ns >= rig.arrival_ns + after_arrival_ns:
            return


def _record_outcome(run: BodyRun, rig, nav) -> None:
    run.sim_time_s = rig.now_ns / NS_PER_S
    run.success = rig.arrival_ns is not None
    run.arrival_time_s = None if rig.arrival_ns is None else rig.arrival_ns / NS_PER_S
    run.collisions = rig.collision_events
    run.collided = rig.collision_events > 0
    run.collision_points = [list(p) for p in rig.collision_points]
    run.path_length_m = rig.path_length_m
    run.ticks = nav.tick_count


def _record_monitor(run: BodyRun, monitor: _Monitor, world) -> None:
    run.trajectory = [[p[0], p[1]] for _, p in monitor.odom]
    run.route = route_taken(world, np.array(run.trajectory)) if run.trajectory else None
    run.plans, run.risky_plans = monitor.plans, monitor.risky_plans
    run.states = dict(monitor.states)
    run.risky_points = [list(p) for p in monitor.risky_points]


def run_body(
    label: str,
    out_dir: Path,
    *,
    world_kind: str = DEFAULT_RIG.world,
    seed: int = 0,
    robot: str = DEFAULT_RIG.robot,
    scale: float = 1.0,
    policy=None,
    checkpoint: str | None = None,
    max_sim_s: float = 75.0,
    max_wall_s: float = 120.0,
    real_time_factor: float = 0.0,
    image_size: int = 64,
) -> BodyRun:
    """Run one episode of ``robot`` scaled by ``scale`` over DDS; write its bag; return it."""
    from ea_nav_ros.node import EANavNode

    profile = robot_with_body(robot, scale)
    body = profile.embodiment
    world = make_world(world_kind, seed)
    run = _new_run(label, world, profile)
    bridge_params = [
        Parameter('world', value=world_kind),
        Parameter('seed', value=int(seed)),
        Parameter('robot', value=robot),
        *_body_parameters(body),
        Parameter('image_width', value=int(image_size)),
        Parameter('image_height', value=int(image_size)),
        Parameter('lockstep', value=True),
        # a tick slowed by a loaded machine (over 1 s wall, seen 10 times in a 20-episode
        # sweep beside an evaluation) must not let the world go on with the old command
        Parameter('lockstep_timeout_s', value=DEMO_LOCKSTEP_TIMEOUT_S),
        Parameter('wait_for_controller', value=True),
        Parameter('real_time_factor', value=float(real_time_factor)),
    ]
    nav_params = [
        Parameter('use_sim_time', value=True),
        Parameter('robot', value=robot),
        *_body_parameters(body),
    ]
    if checkpoint is not None:
        nav_params.append(Parameter('checkpoint', value=str(checkpoint)))
    session = _Session()
    wall_start = time.monotonic()
    try:
        bridge = session.add(SimBridge(context=session.context, parameter_overrides=bridge_params))
        monitor = _Monitor(session.context, bridge)
        session.add(monitor.node)
        # The watchdog on sim time: in lockstep sim time waits for each tick's command, so a
        # tick slowed by a loaded machine is not a stall of the robot. On wall time the
        # watchdog's zero command answered the bridge's wait in place of the tick's own (1-2
        # times an episode under load), which made the demo depend on the machine's load.
        # A node that stops ticking still trips it: the bridge goes on after
        # lockstep_timeout_s and sim time passes the tick deadline.
        nav = session.add(
            EANavNode(
                context=session.context,
                parameter_overrides=nav_params,
                policy=policy,
                watchdog_clock='node',
            )
        )
        session.spin()
        _wait_for_episode_end(bridge.rig, wall_start, max_sim_s, max_wall_s)
        run.wall_time_s = time.monotonic() - wall_start
        nav.stop(timeout_s=1.0)
        time.sleep(0.1)
        bridge.pause()  # the world stops before the bookkeeping below
        _record_outcome(run, bridge.rig, nav)
    finally:
        session.close()
    _record_monitor(run, monitor, world)
    bag = out_dir / f'run_{label}'
    custom = episode_metadata('ea_nav_ros.demo', world_kind, seed, robot, body)
    run.bag_messages = _write_bag(bag, monitor.recorded, custom)
    run.bag = str(bag)
    return run


# ---------------------------------------------------------------------- command line
def parse_seeds(tokens: list[str]) -> list[int]:
    """``['0-3', '7']`` -> ``[0, 1, 2, 3, 7]`` (ranges inclusive, duplicates dropped, in order)."""
    seeds: list[int] = []
    for token in tokens:
        for part in filter(None, token.split(',')):
            match = re.fullmatch(r'(\d+)(?:-(\d+))?', part.strip())
            if match is None:
                raise ValueError(f'seed {part!r}: expected N or N-M (N, M >= 0)')
            low = int(match[1])
            high = low if match[2] is None else int(match[2])
            if high < low:
                raise ValueError(f'seed range {part!r}: the end is below the start')
            seeds += [s for s in range(low, high + 1) if s not in seeds]
    return seeds


def _format_seeds(seeds: list[int]) -> str:
    """``[0, 1, 2, 5]`` -> ``'0-2, 5'``."""
    parts, i = [], 0
    while i < len(seeds):
        j = i
        while j + 1 < len(seeds) and seeds[j + 1] == seeds[j] + 1:
            j += 1
        parts.append(str(seeds[i]) if i == j else f'{seeds[i]}-{seeds[j]}')
        i = j + 1
    return ', '.join(parts)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ea-nav-demo',
        description='Sim bridge + ea_nav node over ROS 2 in the gap world, small and large body.',
    )
    parser.add_argument('--out', type=Path, default=Path('out/demo'), help='output directory')
    parser.add_argument(
        '--world', default=DEFAULT_RIG.world, help=f'world kind (default {DEFAULT_RIG.world})'
    )
    seeds = parser.add_mutually_exclusive_group()
    seeds.add_argument('--seed', type=int, default=0, help='world seed (one seed; default 0)')
    seeds.add_argument(
        '--seeds',
        nargs='+',
        metavar='SEEDS',
        help='several world seeds: N, N-M (inclusive) or both, e.g. 0-9 or 0 1 2; each seed '
        'goes to OUT/seed_<n>/, the totals (route match, SR, CR with counts) are printed',
    )
    parser.add_argument('--robot', default=DEFAULT_RIG.robot, help='robot profile of both bodies')
    parser.add_argument('--small', type=float, default=1.0, help='footprint scale, small body')
    parser.add_argument('--large', type=float, default=2.0, help='footprint scale, large body')
    parser.add_argument(
        '--checkpoint',
        default=str(default_checkpoint_path()),
        help='policy checkpoint (.safetensors; default: the shipped one)',
    )
    parser.add_argument(
        '--max-seconds',
        type=float,
        default=DEFAULT_MAX_SIM_S,
        help=f'sim time limit per episode [s] (default {DEFAULT_MAX_SIM_S:g})',
    )
    parser.add_argument(
        '--max-wall-seconds', type=float, default=120.0, help='wall time limit per episode [s]'
    )
    parser.add_argument(
        '--baseline',
        action='store_true',
        help='with --seeds: also run the depth-only reactive baseline on the same worlds and '
        "bodies (no ROS, deterministic) and print its counts beside the node's",
    )
    parser.add_argument(
        '--real-time-factor',
        type=float,
        default=0.0,
        help='sim speed limit (0: as fast as the node answers)',
    )
    return parser


def _load_policy(checkpoint: Path):
    """(policy, trained) for ``checkpoint``; loaded once and shared by all runs."""
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import Policy

    trained = not checkpoint_is_untrained(read_metadata(checkpoint))
    return Policy.load(str(checkpoint)), trained  # reset per goal by the node


def _print_run(run: BodyRun) -> None:
    rate = run.ticks / run.wall_time_s if run.wall_time_s > 0 else math.nan
    print(
        f'  {run.label}: body {run.embodiment_m[0]:.2f} x {run.embodiment_m[1]:.2f} m, '
        f'{"ARRIVED" if run.success else "did not arrive"} '
        f'({run.sim_time_s:.1f} s sim, {run.wall_time_s:.1f} s wall, {run.ticks} ticks, '
        f'{rate:.1f} ticks/s), '
        f'{run.collisions} collision(s), driven {run.path_length_m:.2f} m via route '
        f'{run.route} (expert: {run.expert_route}, {run.shortest_path_m:.2f} m), '
        f'risky plans {run.risky_plans}/{run.plans}, node states {run.states}',
        flush=True,
    )


def _metrics(runs: list[BodyRun]) -> dict:
    """SR, CR, SPL: a BodyRun has the fields ``navigation_metrics`` reads."""
    return navigation_metrics(runs)


def _run_seed(args, seed: int, out: Path, policy, checkpoint: Path, trained: bool) -> list:
    """Both bodies on world ``seed``: bags, ``routes.png`` and ``summary.json`` under ``out``."""
    out.mkdir(parents=True, exist_ok=True)
    runs = []
    for label, scale in (('small', args.small), ('large', args.large)):
        run = run_body(
            label,
            out,
            world_kind=args.world,
            seed=seed,
            robot=args.robot,
            scale=scale,
            policy=policy,
            checkpoint=str(checkpoint),
            max_sim_s=args.max_seconds,
            max_wall_s=args.max_wall_seconds,
            real_time_factor=args.real_time_factor,
        )
        runs.append(run)
        _print_run(run)
    metrics = _metrics(runs)
    title = (
        f'EA-Nav demo: {args.world} seed {seed}, {args.robot} x{args.small} and '
        f'x{args.large}, checkpoint {"trained" if trained else "UNTRAINED"}\n'
        f'SR {metrics["SR"]:.0%}   CR {metrics["CR"]:.0%}   SPL {metrics["SPL"]:.2f}   '
        f'({len(runs)} episodes, up to {args.max_seconds:g} s sim time each)'
    )
    png = plot_routes(make_world(args.world, seed), runs, out / 'routes.png', title)
    summary = {
        'world': args.world,
        'seed': seed,
        'metrics': metrics,
        'checkpoint': str(checkpoint),
        'trained': trained,
        'runs': [asdict(r) for r in runs],
    }
    (out / 'summary.json').write_text(json.dumps(summary, indent=1))
    print(
        f'SR {metrics["SR"]:.2f}  CR {metrics["CR"]:.2f}  SPL {metrics["SPL"]:.2f} over '
        f'{len(runs)} episodes; wrote {png}, {", ".join(r.bag for r in runs)}, '
        f'{out / "summary.json"}',
        flush=True,
    )
    return runs


def seed_totals(runs: list[BodyRun]) -> dict:
    """Counts and rates over ``runs``: episodes, route match (arrived by the expert's route, the
    evaluation's ``route_match``), SR, CR."""
    n = len(runs)
    counts = {
        'route_match': sum(route_match(r, r.expert_route) for r in runs),
        'success': sum(r.success for r in runs),
        'collided': sum(r.collided for r in runs),
    }
    return {'episodes': n, **counts, **_metrics(runs)}


def _totals_line(name: str, totals: dict) -> str:
    n = totals['episodes']
    return (
        f'  {name:<6} route match {totals["route_match"]}/{n}, SR {totals["success"]}/{n} '
        f'({totals["SR"]:.0%}), CR {totals["collided"]}/{n} ({totals["CR"]:.0%}), '
        f'SPL {totals["SPL"]:.2f}'
    )


def _report_seeds(args, seeds: list[int], per_seed: dict, checkpoint: Path, trained: bool):
    """Print and write (``OUT/summary.json``) the totals over ``seeds``, per body and overall."""
    labels = ('small', 'large')
    runs = [r for s in seeds for r in per_seed[s]]
    totals = {label: seed_totals([r for r in runs if r.label == label]) for label in labels}
    totals['both'] = seed_totals(runs)
    print(
        f'ea-nav-demo: {args.world} seeds {_format_seeds(seeds)} ({len(seeds)} seeds, '
        f'{totals["both"]["episodes"]} episodes):'
    )
    for name, values in totals.items():
        print(_totals_line(name, values))
    episodes = [
        {
            'seed': s,
            'label': r.label,
            'success': r.success,
            'collided': r.collided,
            'route': r.route,
            'expert_route': r.expert_route,
            'path_length_m': r.path_length_m,
            'shortest_path_m': r.shortest_path_m,
            'ticks': r.ticks,
            'wall_time_s': r.wall_time_s,
            'dir': str(args.out / f'seed_{s}'),
        }
        for s in seeds
        for r in per_seed[s]
    ]
    summary = {
        'world': args.world,
        'seeds': seeds,
        'checkpoint': str(checkpoint),
        'trained': trained,
        'totals': totals,
        'episodes': episodes,
    }
    if args.baseline:
        from ea_nav_ros.demo_baseline import baseline_lines, reactive_baseline

        scales = {'small': args.small, 'large': args.large}
        summary['baseline'] = reactive_baseline(
            args.world, seeds, args.robot, scales, args.max_seconds
        )
        print('\n'.join(baseline_lines(totals, summary['baseline'])))
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=1))
    print(f'wrote {args.out / "summary.json"} and {len(seeds)} seed_<n>/ folders')


def _existing_outputs(seed_dirs: list[Path]) -> list[str]:
    return [str(d / p) for d in seed_dirs for p in ('run_small', 'run_large') if (d / p).exists()]


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        seeds = parse_seeds(args.seeds) if args.seeds is not None else None
    except ValueError as exc:
        parser.error(f'--seeds: {exc}')
    if args.baseline and seeds is None:
        parser.error('--baseline compares totals over --seeds (e.g. --seeds 0 for one world)')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    checkpoint = Path(args.checkpoint)
    if not checkpoint.is_file():
        print(f'ea-nav-demo: --checkpoint {checkpoint} does not exist', file=sys.stderr)
        return 1
    seed_dirs = [args.out] if seeds is None else [args.out / f'seed_{s}' for s in seeds]
    if existing := _existing_outputs(seed_dirs):
        print(
            f'ea-nav-demo: {args.out} already holds {existing}; remove them or pick another --out',
            file=sys.stderr,
        )
        return 1
    policy, trained = _load_policy(checkpoint)
    where = f'seed {args.seed}' if seeds is None else f'seeds {_format_seeds(seeds)}'
    print(
        f'ea-nav-demo: checkpoint {checkpoint} ({"trained" if trained else "UNTRAINED"}), '
        f'world {args.world} {where}, robot {args.robot}, bodies x{args.small} and '
        f'x{args.large}; up to {args.max_seconds:g} s sim time each',
        flush=True,
    )
    if seeds is None:
        _run_seed(args, args.seed, args.out, policy, checkpoint, trained)
    else:
        per_seed = {}
        for seed, out in zip(seeds, seed_dirs, strict=True):
            print(f'seed {seed}:', flush=True)
            per_seed[seed] = _run_seed(args, seed, out, policy, checkpoint, trained)
        _report_seeds(args, seeds, per_seed, checkpoint, trained)
    if not trained:
        print(
            'note: the checkpoint is untrained (metadata trained=false): these figures say '
            'nothing about the method, only that the pipeline runs'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
