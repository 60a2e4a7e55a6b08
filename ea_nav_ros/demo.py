"""ea-nav-demo: the sim bridge and the ea_nav node drive a small and a large body through ``gap``.

``ea-nav-demo --out out/demo [--seed 0] [--robot turtlebot4] [--small 1.0] [--large 2.0]``

For each body (the robot's footprint scaled by ``--small`` and ``--large``; height, P_max,
limits and camera unchanged) one ROS 2 context holds three nodes on one executor, talking over
DDS exactly as on a robot: ``ea_nav_sim_bridge`` (the world, in lockstep: sim time waits for
each control tick's cmd_vel, so a slow CPU slows the episode instead of changing it), ``ea_nav``
(the navigation node on the shipped checkpoint, ``use_sim_time``) and a monitor that records
every topic and reads ``/ea_nav/plan``, ``/ea_nav/markers`` and the bridge's ``~/status``.

Writes under OUT: ``routes.png`` (top-down: obstacles, both driven routes, the expert's route
for each body dashed, predicted risky waypoints of the plans, collisions, SR/CR in the title),
``run_<label>/`` (rosbag2 MCAP of each run: the bridge's topics, cmd_vel, the node's plan,
markers and diagnostics, the bridge status) and ``summary.json``; prints SR / CR / SPL.

Risky waypoints: the node colours each plan waypoint by its predicted clearance d (red 1,
green 2d / (2 delta) below the risk threshold delta); a waypoint whose green channel is below 1
has d < delta and is drawn as risky, placed in the world with the odometry pose of its tick.
"""

from __future__ import annotations

import argparse
import json
import math
import os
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
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message

from ea_nav_core.checkpoints import default_checkpoint_path
from ea_nav_core.metrics import navigation_metrics
from ea_nav_core.sim import Expert, make_world, route_taken
from ea_nav_ros.cdr import rclpy_message_class
from ea_nav_ros.events import QUIET_SUB
from ea_nav_ros.sim_bridge import NODE_NAME as BRIDGE_NAME
from ea_nav_ros.sim_bridge import SimBridge
from ea_nav_ros.sim_rig import robot_with_body
from msg_adapters import odometry_to_pose2d
from msg_adapters.bags import BagWriter

__all__ = ['BodyRun', 'run_body', 'plot_routes', 'main']

EPOCH_NS = 1_750_000_000_000_000_000  # bag log time = this + sim time
_NS = 1_000_000_000
# topic -> (msgtype, QoS) recorded by the monitor; all relative names resolve to '/<name>'
_RECORDED = {
    'camera/color/image_raw': ('sensor_msgs/msg/Image', 'sensor'),
    'camera/depth/image_rect_raw': ('sensor_msgs/msg/Image', 'sensor'),
    'camera/color/camera_info': ('sensor_msgs/msg/CameraInfo', 'sensor'),
    'odom': ('nav_msgs/msg/Odometry', 'sensor'),
    'goal_pose': ('geometry_msgs/msg/PoseStamped', 'latched'),
    'cmd_vel': ('geometry_msgs/msg/Twist', 'default'),
    'ea_nav/plan': ('nav_msgs/msg/Path', 'default'),
    'ea_nav/markers': ('visualization_msgs/msg/MarkerArray', 'default'),
    'diagnostics': ('diagnostic_msgs/msg/DiagnosticArray', 'default'),
    f'{BRIDGE_NAME}/status': ('std_msgs/msg/String', 'default'),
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
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        qos = {'sensor': qos_profile_sensor_data, 'latched': latched, 'default': 50}
        for topic, (msgtype, kind) in _RECORDED.items():
            cls = rclpy_message_class(msgtype)
            self.node.create_subscription(
                cls,
                f'/{topic}',
                self._recorder(topic, msgtype, cls),
                qos[kind],
                raw=True,
                **QUIET_SUB,
            )

    def _recorder(self, topic: str, msgtype: str, cls):
        def callback(data: bytes) -> None:
            now = self.bridge.sim_time_ns
            with self._lock:
                self.recorded.append((now, len(self.recorded), topic, msgtype, bytes(data)))
            if topic == 'odom':
                self._on_odom(deserialize_message(data, cls))
            elif topic == 'ea_nav/markers':
                self._on_markers(deserialize_message(data, cls))
            elif topic == 'diagnostics':
                self._on_diagnostics(deserialize_message(data, cls))

        return callback

    def _on_odom(self, msg) -> None:
        stamp = msg.header.stamp.sec * _NS + msg.header.stamp.nanosec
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
        spheres = [m for m in msg.markers if m.ns == 'ea_nav_plan']
        if not spheres:
            return
        marker = spheres[0]
        stamp = marker.header.stamp.sec * _NS + marker.header.stamp.nanosec
        pose = self.pose_at(stamp)
        risky = [p for p, c in zip(marker.points, marker.colors) if c.g < 1.0 - 1e-6]
        with self._lock:
            self.plans += 1
            self.risky_plans += bool(risky)
        if pose is None or not risky:
            return
        x, y, yaw = pose
        c, s = math.cos(yaw), math.sin(yaw)
        with self._lock:
            for p in risky:
                self.risky_points.append((x + c * p.x - s * p.y, y + s * p.x + c * p.y))

    def _on_diagnostics(self, msg) -> None:
        for status in msg.status:
            if status.name != 'ea_nav: policy':
                continue
            state = next((kv.value for kv in status.values if kv.key == 'state'), 'unknown')
            with self._lock:
                self.states[state] = self.states.get(state, 0) + 1


def _write_bag(path: Path, recorded, custom: dict[str, str]) -> dict[str, int]:
    with BagWriter(path, custom_data=custom) as writer:
        for stamp_ns, _, topic, msgtype, data in sorted(recorded):
            writer.write_raw(topic, msgtype, EPOCH_NS + stamp_ns, data)
        return dict(writer.message_counts)


def run_body(
    label: str,
    out_dir: Path,
    *,
    world_kind: str = 'gap',
    seed: int = 0,
    robot: str = 'turtlebot4',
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
    expert = Expert(world, profile)
    run = BodyRun(label, [round(float(v), 4) for v in body.as_vector()])
    if expert.path is not None:
        run.expert_path = expert.path.tolist()
        run.shortest_path_m = float(np.linalg.norm(np.diff(expert.path, axis=0), axis=1).sum())
        run.expert_route = route_taken(world, expert.path)
    else:
        run.shortest_path_m = float(math.dist(world.start[:2], world.goal))
    context = Context()
    rclpy.init(context=context)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    nav = bridge = monitor = spinner = None
    wall_start = time.monotonic()
    try:
        body_params = {
            'embodiment.length': body.length,
            'embodiment.width': body.width,
            'embodiment.height': body.height,
            'embodiment.max_traversable_height': body.max_traversable_height,
        }
        bridge = SimBridge(
            context=context,
            parameter_overrides=[
                Parameter('world', value=world_kind),
                Parameter('seed', value=int(seed)),
                Parameter('robot', value=robot),
                *(Parameter(k, value=float(v)) for k, v in body_params.items()),
                Parameter('image_width', value=int(image_size)),
                Parameter('image_height', value=int(image_size)),
                Parameter('lockstep', value=True),
                Parameter('wait_for_controller', value=True),
                Parameter('real_time_factor', value=float(real_time_factor)),
            ],
        )
        monitor = _Monitor(context, bridge)
        nav_params = [
            Parameter('use_sim_time', value=True),
            Parameter('robot', value=robot),
            *(Parameter(k, value=float(v)) for k, v in body_params.items()),
        ]
        if checkpoint is not None:
            nav_params.append(Parameter('checkpoint', value=str(checkpoint)))
        nav = EANavNode(context=context, parameter_overrides=nav_params, policy=policy)
        for node in (monitor.node, nav, bridge):
            executor.add_node(node)
        spinner = threading.Thread(target=executor.spin, daemon=True)
        spinner.start()
        rig = bridge.rig
        after_arrival_ns = int(0.5 * _NS)
        while time.monotonic() - wall_start < max_wall_s:
            time.sleep(0.05)
            if rig.now_ns >= max_sim_s * _NS:
                break
            if rig.arrival_ns is not None and rig.now_ns >= rig.arrival_ns + after_arrival_ns:
                break
        run.wall_time_s = time.monotonic() - wall_start
        nav.stop(timeout_s=1.0)
        time.sleep(0.1)
        bridge.pause()  # the world stops before the bookkeeping below
        run.sim_time_s = rig.now_ns / _NS
        run.success = rig.arrival_ns is not None
        run.arrival_time_s = None if rig.arrival_ns is None else rig.arrival_ns / _NS
        run.collisions = rig.collision_events
        run.collided = rig.collision_events > 0
        run.collision_points = [list(p) for p in rig.collision_points]
        run.path_length_m = rig.path_length_m
        run.ticks = nav.tick_count
    finally:
        for node in (nav, bridge, None if monitor is None else monitor.node):
            if node is not None:
                executor.remove_node(node)  # no callback may start on a node being destroyed
        time.sleep(0.1)
        executor.shutdown(timeout_sec=2.0)
        if spinner is not None:
            spinner.join(timeout=2.0)
        for node in (nav, bridge, None if monitor is None else monitor.node):
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=context)
    run.trajectory = [[p[0], p[1]] for _, p in monitor.odom]
    run.route = route_taken(world, np.array(run.trajectory)) if run.trajectory else None
    run.plans, run.risky_plans = monitor.plans, monitor.risky_plans
    run.states = dict(monitor.states)
    run.risky_points = [list(p) for p in monitor.risky_points]
    bag = out_dir / f'run_{label}'
    custom = {
        'ea_nav.generator': 'ea_nav_ros.demo',
        'ea_nav.world': world_kind,
        'ea_nav.seed': str(seed),
        'ea_nav.robot': robot,
        'ea_nav.embodiment_m': ' '.join(f'{v:.4f}' for v in body.as_vector()),
    }
    run.bag_messages = _write_bag(bag, monitor.recorded, custom)
    run.bag = str(bag)
    return run


_BODY_COLOURS = ('#1f77b4', '#d62728', '#2ca02c', '#9467bd')


def plot_routes(world, runs: list[BodyRun], path_png: Path, title: str) -> Path:
    """Top-down PNG: obstacles, route regions, driven and expert routes, risky waypoints."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch, Polygon

    fig = Figure(figsize=(12.5, 7.0), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_axes((0.05, 0.08, 0.52, 0.82))
    handles = []
    for name, poly in world.routes.items():
        colour = '#ff9896' if name != 'detour' else '#aec7e8'
        ax.add_patch(Polygon(poly, closed=True, facecolor=colour, alpha=0.25, edgecolor='none'))
        handles.append(Patch(facecolor=colour, alpha=0.4, label=f'route region "{name}"'))
    for box in world.obstacles:
        if box.z_top <= 0.15:
            style = dict(facecolor='#e6c619', edgecolor='#8a7600')
        elif box.z_bottom >= 0.2:
            style = dict(facecolor='none', edgecolor='#b22222', hatch='///')
        else:
            style = dict(facecolor='#4d4d4d', edgecolor='#202020')
        ax.add_patch(Polygon(box.corners_xy(), closed=True, **style))
    handles.append(Patch(facecolor='#4d4d4d', label='obstacle (full height)'))
    for run, colour in zip(runs, _BODY_COLOURS):
        L, W = run.embodiment_m[:2]
        name = f'{run.label} body {L:.2f} x {W:.2f} m'
        if run.expert_path:
            e = np.asarray(run.expert_path)
            ax.plot(e[:, 0], e[:, 1], '--', color=colour, lw=1.2, alpha=0.7)
            handles.append(
                Line2D([], [], ls='--', color=colour, label=f'{name}: expert ({run.expert_route})')
            )
        sx, sy, syaw = world.start  # the body's footprint at the start, to scale
        c, s = math.cos(syaw), math.sin(syaw)
        corners = np.array([[L, W], [-L, W], [-L, -W], [L, -W]]) / 2.0
        ax.add_patch(
            Polygon(
                corners @ np.array([[c, s], [-s, c]]) + (sx, sy),
                closed=True,
                facecolor='none',
                edgecolor=colour,
                lw=1.2,
            )
        )
        t = np.asarray(run.trajectory)
        if len(t):
            ax.plot(t[:, 0], t[:, 1], '-', color=colour, lw=2.2, zorder=4)
            ax.plot(t[-1, 0], t[-1, 1], 's', color=colour, ms=6, zorder=4)
        outcome = 'reached goal' if run.success else 'did not arrive'
        handles.append(
            Line2D(
                [],
                [],
                color=colour,
                lw=2.2,
                label=f'{name}: ea_nav driven, {outcome}, {run.collisions} collision(s)',
            )
        )
        if run.risky_points:
            r = np.asarray(run.risky_points)
            ax.scatter(
                r[:, 0], r[:, 1], s=7, marker='x', color=colour, alpha=0.25, lw=0.8, zorder=3
            )
            handles.append(
                Line2D(
                    [],
                    [],
                    ls='none',
                    marker='x',
                    color=colour,
                    label=f'{name}: predicted risky waypoints ({len(r)}, '
                    f'{run.risky_plans}/{run.plans} plans risky)',
                )
            )
        if run.collision_points:
            c = np.asarray(run.collision_points)
            ax.scatter(c[:, 0], c[:, 1], s=60, marker='o', facecolor='none', edgecolor='black')
    sx, sy, syaw = world.start
    ax.plot(sx, sy, 'o', color='green', ms=9)
    ax.arrow(sx, sy, 0.4 * math.cos(syaw), 0.4 * math.sin(syaw), width=0.03, color='green')
    ax.plot(*world.goal, '*', color='gold', mec='black', ms=16)
    handles.append(Line2D([], [], ls='none', marker='o', color='green', label='start'))
    handles.append(
        Line2D([], [], ls='none', marker='*', color='gold', mec='black', ms=12, label='goal')
    )
    if any(run.collision_points for run in runs):
        handles.append(
            Line2D([], [], ls='none', marker='o', mfc='none', mec='black', label='collision')
        )
    xmin, xmax, ymin, ymax = world.bounds
    ax.set_xlim(xmin - 0.3, xmax + 0.3)
    ax.set_ylim(ymin - 0.3, ymax + 0.3)
    ax.set_aspect('equal')
    ax.grid(True, lw=0.3, alpha=0.5)
    ax.set_xlabel('x [m] (odom = world frame)')
    ax.set_ylabel('y [m]')
    bar_x, bar_y = xmin + 0.2, ymin + 0.1  # 1 m scale bar
    ax.plot([bar_x, bar_x + 1.0], [bar_y, bar_y], color='black', lw=3)
    ax.text(bar_x + 0.5, bar_y + 0.12, '1 m', ha='center', fontsize=8)
    fig.suptitle(title, fontsize=10)
    handles.append(Patch(facecolor='none', edgecolor='black', label='body footprints at start'))
    fig.legend(
        handles=handles, loc='center left', bbox_to_anchor=(0.58, 0.5), fontsize=8, framealpha=0.9
    )
    path = Path(path_png)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog='ea-nav-demo',
        description='Sim bridge + ea_nav node over ROS 2 in the gap world, small and large body.',
    )
    parser.add_argument('--out', type=Path, default=Path('out/demo'), help='output directory')
    parser.add_argument('--world', default='gap', help='world kind (default gap)')
    parser.add_argument('--seed', type=int, default=0, help='world seed')
    parser.add_argument('--robot', default='turtlebot4', help='robot profile of both bodies')
    parser.add_argument('--small', type=float, default=1.0, help='footprint scale, small body')
    parser.add_argument('--large', type=float, default=2.0, help='footprint scale, large body')
    parser.add_argument(
        '--checkpoint',
        default=str(default_checkpoint_path()),
        help='policy checkpoint (.safetensors; default: the shipped one)',
    )
    parser.add_argument(
        '--max-seconds', type=float, default=75.0, help='sim time limit per episode [s]'
    )
    parser.add_argument(
        '--max-wall-seconds', type=float, default=120.0, help='wall time limit per episode [s]'
    )
    parser.add_argument(
        '--real-time-factor',
        type=float,
        default=0.0,
        help='sim speed limit (0: as fast as the node answers)',
    )
    args = parser.parse_args(argv)
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import Policy

    checkpoint = Path(args.checkpoint)
    if not checkpoint.is_file():
        print(f'ea-nav-demo: --checkpoint {checkpoint} does not exist', file=sys.stderr)
        return 1
    trained = str(read_metadata(checkpoint).get('trained', 'true')).lower() not in (
        'false',
        '0',
        'no',
    )
    policy = Policy.load(str(checkpoint))  # loaded once, shared by both runs (reset per goal)
    print(
        f'ea-nav-demo: checkpoint {checkpoint} ({"trained" if trained else "UNTRAINED"}), '
        f'world {args.world} seed {args.seed}, robot {args.robot}, bodies x{args.small} and '
        f'x{args.large}; up to {args.max_seconds:g} s sim time each',
        flush=True,
    )
    if out_exists := [p for p in ('run_small', 'run_large') if (args.out / p).exists()]:
        print(
            f'ea-nav-demo: {args.out} already holds {out_exists}; remove them or pick another '
            '--out',
            file=sys.stderr,
        )
        return 1
    args.out.mkdir(parents=True, exist_ok=True)
    runs = []
    for label, scale in (('small', args.small), ('large', args.large)):
        run = run_body(
            label,
            args.out,
            world_kind=args.world,
            seed=args.seed,
            robot=args.robot,
            scale=scale,
            policy=policy,
            checkpoint=str(checkpoint),
            max_sim_s=args.max_seconds,
            max_wall_s=args.max_wall_seconds,
            real_time_factor=args.real_time_factor,
        )
        runs.append(run)
        print(
            f'  {label}: body {run.embodiment_m[0]:.2f} x {run.embodiment_m[1]:.2f} m, '
            f'{"ARRIVED" if run.success else "did not arrive"} '
            f'({run.sim_time_s:.1f} s sim, {run.wall_time_s:.1f} s wall, {run.ticks} ticks), '
            f'{run.collisions} collision(s), driven {run.path_length_m:.2f} m via route '
            f'{run.route} (expert: {run.expert_route}, {run.shortest_path_m:.2f} m), '
            f'risky plans {run.risky_plans}/{run.plans}, node states {run.states}',
            flush=True,
        )
    metrics = navigation_metrics(
        {
            'success': r.success,
            'collided': r.collided,
            'path_length_m': r.path_length_m,
            'shortest_path_m': r.shortest_path_m,
        }
        for r in runs
    )
    world = make_world(args.world, args.seed)
    title = (
        f'EA-Nav demo: {args.world} seed {args.seed}, {args.robot} x{args.small} and '
        f'x{args.large}, checkpoint {"trained" if trained else "UNTRAINED"}\n'
        f'SR {metrics["SR"]:.0%}   CR {metrics["CR"]:.0%}   SPL {metrics["SPL"]:.2f}   '
        f'({len(runs)} episodes, up to {args.max_seconds:g} s sim time each)'
    )
    png = plot_routes(world, runs, args.out / 'routes.png', title)
    summary = {
        'metrics': metrics,
        'checkpoint': str(checkpoint),
        'trained': trained,
        'runs': [asdict(r) for r in runs],
    }
    (args.out / 'summary.json').write_text(json.dumps(summary, indent=1))
    print(
        f'SR {metrics["SR"]:.2f}  CR {metrics["CR"]:.2f}  SPL {metrics["SPL"]:.2f} over '
        f'{len(runs)} episodes; wrote {png}, {", ".join(r.bag for r in runs)}, '
        f'{args.out / "summary.json"}'
    )
    if not trained:
        print(
            'note: the checkpoint is untrained (metadata trained=false): these figures say '
            'nothing about the method, only that the pipeline runs'
        )
    return 0


if __name__ == '__main__':
    sys.exit(main())
