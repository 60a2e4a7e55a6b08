"""Soak: the ea_nav node with the sim bridge for a long stretch of sim time, faults injected.

    python benchmarks/soak.py [--sim-minutes 30] [--fault-every 5] [--rtf 1.0] [--seed 0]

Three processes-worth of nodes over Fast DDS (loopback, domain 98): ``ea_nav_sim_bridge`` (a
MuJoCo world, publishing /clock) and ``ea_nav_node`` (``use_sim_time``, the shipped checkpoint)
as processes, and this process's relay between them. The bridge publishes its sensors under
``soak/``; the relay forwards them to the node's topics and, every ``--fault-every`` s of sim
time, injects a fault for a second or so, in turn: depth stops (stale), malformed RGB, frames
stamped 10 s in the future, NaN odometry, depth without a valid pixel, a second cmd_vel
publisher. The node's cmd_vel goes straight to the bridge. When the episode ends (arrival or a
long stop) the bridge's world is simply kept: faults and recovery are measured either way.

A fault counts as stopping the robot when a /diagnostics tick during it has state
``inputs_bad`` or ``watchdog_stop`` (zero velocity), and as recovered when, after it ends, a
/diagnostics tick of the node no longer names it (state not ``inputs_bad`` /
``watchdog_stop``) within 5 s of sim time.

Prints: commands per wall second and per sim second, the longest gap between two commands
(wall), faults injected and recovered (per kind, with the slowest recovery), the node
process's resident memory and CPU share at the start and at the end. Asserts nothing.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import threading
import time
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOMAIN = 98
SENSORS = {  # relative topic -> message type name
    'camera/color/image_raw': 'Image',
    'camera/depth/image_rect_raw': 'Image',
    'camera/color/camera_info': 'CameraInfo',
    'odom': 'Odometry',
}
FAULTS = [
    'depth_stops',
    'rgb_malformed',
    'future_stamps',
    'odom_nan',
    'depth_no_return',
    'cmd_vel_peer',
]
FAULT_S = 1.2  # sim seconds each fault lasts
RECOVERY_LIMIT_S = 5.0


def _proc_stats(pid: int) -> tuple[float, float]:
    """(resident MiB, CPU seconds user + system) of a process."""
    rss = math.nan
    for line in Path(f'/proc/{pid}/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            rss = int(line.split()[1]) / 1024.0
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    cpu = (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    return rss, cpu


def _env() -> dict[str, str]:
    return dict(
        os.environ,
        ROS_DOMAIN_ID=str(DOMAIN),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
        OMP_NUM_THREADS='1',
        PYTHONUNBUFFERED='1',
    )


def _exe(name: str, module: str) -> list[str]:
    exe = Path(sys.executable).with_name(name)
    return [str(exe)] if exe.exists() else [sys.executable, '-m', module]


class Relay:
    """Forwards soak/<topic> to <topic>, corrupting per the current fault; records cmd_vel and
    the node's diagnostics."""

    def __init__(self, node) -> None:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import Twist
        from nav_msgs.msg import Odometry
        from rclpy.qos import qos_profile_sensor_data
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import CameraInfo, Image

        from ea_nav_ros.qos import QUIET_PUB, QUIET_SUB

        types = {'Image': Image, 'CameraInfo': CameraInfo, 'Odometry': Odometry}
        self.node = node
        self.fault: str | None = None
        self.lock = threading.Lock()
        self.cmd_times: list[float] = []  # wall
        self.diags: list[tuple[int, str, str]] = []  # (sim ns, state, message)
        self.sim_ns = 0
        self._twist = Twist
        self._quiet_pub = QUIET_PUB
        self.peer = None
        self.pubs = {}
        for topic, type_name in SENSORS.items():
            msg_type = types[type_name]
            self.pubs[topic] = node.create_publisher(
                msg_type, topic, qos_profile_sensor_data, **QUIET_PUB
            )
            node.create_subscription(
                msg_type,
                f'soak/{topic}',
                lambda msg, t=topic: self._forward(t, msg),
                qos_profile_sensor_data,
                **QUIET_SUB,
            )
        node.create_subscription(Twist, 'cmd_vel', self._on_cmd, 10, **QUIET_SUB)
        node.create_subscription(DiagnosticArray, '/diagnostics', self._on_diag, 50, **QUIET_SUB)
        node.create_subscription(Clock, '/clock', self._on_clock, 10, **QUIET_SUB)

    def _on_clock(self, msg) -> None:
        self.sim_ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec

    def _on_cmd(self, msg) -> None:
        with self.lock:
            self.cmd_times.append(time.monotonic())

    def _on_diag(self, msg) -> None:
        for status in msg.status:
            if status.name.startswith('ea_nav'):
                values = {kv.key: kv.value for kv in status.values}
                with self.lock:
                    self.diags.append((self.sim_ns, values.get('state', ''), status.message))

    def _forward(self, topic: str, msg) -> None:
        fault = self.fault
        if fault == 'depth_stops' and topic == 'camera/depth/image_rect_raw':
            return
        if fault == 'rgb_malformed' and topic == 'camera/color/image_raw':
            msg.encoding = 'bogus'
        elif fault == 'future_stamps':
            msg.header.stamp.sec += 10
        elif fault == 'odom_nan' and topic == 'odom':
            msg.pose.pose.orientation.w = math.nan
        elif fault == 'depth_no_return' and topic == 'camera/depth/image_rect_raw':
            msg.data = bytes(len(msg.data))  # 0 mm everywhere: no valid pixel
        self.pubs[topic].publish(msg)

    def set_fault(self, fault: str | None) -> None:
        if fault == 'cmd_vel_peer':
            self.peer = self.node.create_publisher(self._twist, 'cmd_vel', 10, **self._quiet_pub)
        elif self.peer is not None and fault is None:
            self.node.destroy_publisher(self.peer)
            self.peer = None
        self.fault = fault


def _wait_sim(relay: Relay, until_ns: int, wall_limit_s: float) -> bool:
    deadline = time.monotonic() + wall_limit_s
    while relay.sim_ns < until_ns:
        if time.monotonic() > deadline:
            return False
        time.sleep(0.01)
    return True


def _recovery_s(relay: Relay, end_ns: int) -> float | None:
    deadline = end_ns + int(RECOVERY_LIMIT_S * 1e9)
    while relay.sim_ns < deadline:
        with relay.lock:
            good = [
                t
                for t, state, _ in relay.diags
                if t > end_ns and state not in ('inputs_bad', 'watchdog_stop', 'stopped')
            ]
        if good:
            return (good[0] - end_ns) * 1e-9
        time.sleep(0.02)
    return None


def soak(sim_minutes: float, fault_every_s: float, rtf: float, seed: int) -> dict:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    from ea_nav_ros.spinning import SpinThread

    remaps = []
    for topic in SENSORS:
        remaps += ['-r', f'{topic}:=soak/{topic}']
    bridge = subprocess.Popen(
        [
            *_exe('ea_nav_sim_bridge', 'ea_nav_ros.sim_bridge'),
            '--ros-args',
            '-p', 'world:=indoor',
            '-p', f'seed:={seed}',
            '-p', f'real_time_factor:={rtf}',
            *remaps,
        ],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    nav = subprocess.Popen(
        [*_exe('ea_nav_node', 'ea_nav_ros.node'), '--ros-args', '-p', 'use_sim_time:=true'],
        env=_env(),
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    context = Context()
    rclpy.init(context=context, domain_id=DOMAIN)
    node = Node('soak_relay', context=context)
    relay = Relay(node)
    executor = MultiThreadedExecutor(num_threads=3, context=context)
    executor.add_node(node)
    spinner = SpinThread(executor).start()
    result: dict = {'faults': defaultdict(lambda: [0, 0, 0.0, 0])}
    try:
        deadline = time.monotonic() + 120.0
        while not relay.cmd_times or relay.sim_ns == 0:
            if time.monotonic() > deadline:
                raise RuntimeError('the node and the bridge did not come up within 120 s')
            time.sleep(0.1)
        time.sleep(2.0)
        result['start'] = _proc_stats(nav.pid)
        wall0, sim0 = time.monotonic(), relay.sim_ns
        with relay.lock:
            cmds0 = len(relay.cmd_times)
        end_ns = sim0 + int(sim_minutes * 60e9)
        wall_limit = sim_minutes * 60.0 / max(rtf, 0.05) * 3.0 + 60.0
        index = 0
        while relay.sim_ns < end_ns and time.monotonic() - wall0 < wall_limit:
            if not _wait_sim(relay, relay.sim_ns + int(fault_every_s * 1e9), wall_limit):
                break
            fault = FAULTS[index % len(FAULTS)]
            index += 1
            start_ns = relay.sim_ns
            relay.set_fault(fault)
            _wait_sim(relay, relay.sim_ns + int(FAULT_S * 1e9), 30.0)
            relay.set_fault(None)
            stop_ns = relay.sim_ns
            with relay.lock:
                stopped = any(
                    start_ns < t <= stop_ns and state in ('inputs_bad', 'watchdog_stop')
                    for t, state, _ in relay.diags
                )
            recovery = _recovery_s(relay, stop_ns)
            entry = result['faults'][fault]
            entry[0] += 1
            entry[3] += int(stopped)
            if recovery is not None:
                entry[1] += 1
                entry[2] = max(entry[2], recovery)
            print(
                f'[soak] sim {(relay.sim_ns - sim0) * 1e-9:7.1f} s: {fault:15s} '
                + ('stopped, ' if stopped else 'NOT STOPPED, ')
                + ('not recovered' if recovery is None else f'recovered in {recovery:.2f} s'),
                flush=True,
            )
        wall_s = time.monotonic() - wall0
        sim_s = (relay.sim_ns - sim0) * 1e-9
        result['end'] = _proc_stats(nav.pid)
        with relay.lock:
            times = relay.cmd_times[cmds0:]
        gaps = [b - a for a, b in zip(times, times[1:], strict=False)]
        result.update(
            wall_s=wall_s,
            sim_s=sim_s,
            commands=len(times),
            max_gap_s=max(gaps) if gaps else math.nan,
            alive=nav.poll() is None,
        )
        return result
    finally:
        for proc in (nav, bridge):
            if proc.poll() is None:
                proc.send_signal(2)
        for proc in (nav, bridge):
            try:
                proc.wait(10.0)
            except subprocess.TimeoutExpired:
                proc.kill()
        spinner.close()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--sim-minutes', type=float, default=30.0)
    parser.add_argument('--fault-every', type=float, default=5.0, help='sim seconds')
    parser.add_argument('--rtf', type=float, default=1.0, help='sim bridge real_time_factor')
    parser.add_argument('--seed', type=int, default=0)
    args = parser.parse_args()
    r = soak(args.sim_minutes, args.fault_every, args.rtf, args.seed)
    (rss0, cpu0), (rss1, cpu1) = r['start'], r['end']
    print(f'soak: {r["sim_s"]:.0f} s sim time in {r["wall_s"]:.0f} s wall (rtf {args.rtf})')
    print(
        f'commands: {r["commands"]} ({r["commands"] / r["wall_s"]:.2f}/s wall, '
        f'{r["commands"] / max(r["sim_s"], 1e-9):.2f}/s sim); longest gap {r["max_gap_s"]:.3f} s'
    )
    injected = sum(v[0] for v in r['faults'].values())
    recovered = sum(v[1] for v in r['faults'].values())
    print(f'faults: {injected} injected, {recovered} recovered (within {RECOVERY_LIMIT_S} s sim)')
    for name, (n, ok, worst, stopped) in sorted(r['faults'].items()):
        print(
            f'  {name:15s} {stopped}/{n} stopped the robot, {ok}/{n} recovered, '
            f'slowest {worst:.2f} s'
        )
    cpu_share = (cpu1 - cpu0) / r['wall_s'] * 100.0
    print(f'node memory: {rss0:.0f} MiB at start, {rss1:.0f} MiB at end')
    print(f'node CPU: {cpu0:.1f} s used at start; {cpu_share:.0f} % of one core during the soak')
    print(f'node alive at the end: {r["alive"]}')
    return 0


if __name__ == '__main__':
    sys.path.insert(0, str(ROOT))
    sys.exit(main())
