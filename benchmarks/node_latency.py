"""Benchmark: the ea_nav node's latency, CPU share, overhead over Policy.step, memory growth.

    python benchmarks/node_latency.py [--seconds 15] [--ticks 10000] [--rate-hz 10]
    python benchmarks/node_latency.py --preset paper --inference fast --threads 2 --ticks 300

Prints figures; asserts nothing (numbers depend on the machine, named in the output).
``--preset paper`` writes a random-initialised paper-preset checkpoint to a temporary folder
(latency does not depend on the weights) and runs the node on it with ``inference:=...``;
the 64 x 64 frames are resized to 224 x 224 by the policy as any camera's are.

Part 1, over Fast DDS: the node runs as its own process (the ``ea_nav_node`` console script,
shipped tiny checkpoint, torch on one thread); this process plays a robot driver publishing
64 x 64 RGB, depth, camera info and odometry at 30 Hz. From the node's /diagnostics:
- frame-to-cmd latency: arrival of the newest frame of the RGB/depth pair in the node's
  callback to the cmd_vel publish, median and p99. With a timer-driven control loop this
  includes the wait for the next tick (up to one control period);
- tick latency (start of the tick to the end of its publishing) and Policy.step inside it;
- node CPU share: the node process's user + system CPU time over wall time (/proc), in % of
  one core, and CPU time per tick;
- overhead ratios: tick / Policy.step (same ticks), and node CPU per tick / Policy.step alone
  (measured in this process on the same frames, one thread).

Part 2, without DDS (documented shortcut): 10,000 ticks through the node's own callbacks
(``_on_rgb``, ``_on_depth``, ``_on_odometry``, ``_on_control_tick``) with real rclpy messages
and publishers that have no subscribers, and the resident set size (VmRSS) after 1,000 and
after 10,000 ticks.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))


def _cpu_name() -> str:
    try:
        for line in Path('/proc/cpuinfo').read_text().splitlines():
            if line.startswith('model name'):
                return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or 'unknown CPU'


def _proc_cpu_s(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    ticks = os.sysconf('SC_CLK_TCK')
    return (int(fields[11]) + int(fields[12])) / ticks  # utime + stime


def _rss_mib() -> float:
    for line in Path('/proc/self/status').read_text().splitlines():
        if line.startswith('VmRSS:'):
            return int(line.split()[1]) / 1024.0
    return float('nan')


def _pct(values, q) -> float:
    return float(np.percentile(np.asarray(values, dtype=np.float64), q))


def paper_checkpoint(folder: str) -> str:
    """A random-initialised paper-preset checkpoint in ``folder`` (timing only)."""
    import torch

    from ea_nav_core.model import EANav, EANavConfig
    from ea_nav_core.model.checkpoint import save_checkpoint

    torch.manual_seed(0)
    path = str(Path(folder) / 'paper_untrained.safetensors')
    save_checkpoint(EANav(EANavConfig.preset('paper')), path, {'trained': 'false'})
    return path


def policy_step_alone(
    n: int = 200, checkpoint: str | None = None, inference: str = 'reference', threads: int = 1
) -> float:
    """Median Policy.step wall time [s] on 64 x 64 frames, ``threads`` torch threads; on the
    fast path each frame is submitted and encoded off the tick first (not timed)."""
    import torch
    from test_node_support import scene

    from ea_nav_core.checkpoints import default_checkpoint_path
    from ea_nav_core.embodiment import Embodiment
    from ea_nav_core.policy import Policy

    torch.set_num_threads(threads)
    policy = Policy.load(checkpoint or default_checkpoint_path(), inference=inference)
    rgb, depth = scene()
    body = Embodiment.preset('turtlebot3_burger')
    times = []
    for i in range(n):
        if policy.submit_frame(rgb, i / 30.0):
            policy.wait_prefetched()
        t0 = time.perf_counter()
        policy.step(
            rgb,
            depth,
            np.array([3.0, 0.0]),
            body,
            i / 30.0,
            max_linear_speed=0.22,
            max_angular_speed=2.84,
        )
        times.append(time.perf_counter() - t0)
    policy.close()
    return float(np.median(times[min(20, n // 3) :]))


def over_dds(
    seconds: float, rate_hz: float, domain: int, node_args: list[str], threads: int = 1
) -> dict:
    from rclpy.parameter_client import AsyncParameterClient
    from test_node_support import RobotDriver, ros_session

    env = dict(
        os.environ,
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        OMP_NUM_THREADS=str(threads),
        PYTHONUNBUFFERED='1',
    )
    exe = Path(sys.executable).with_name('ea_nav_node')
    proc = subprocess.Popen(
        [str(exe), '--ros-args', '-p', f'control_rate_hz:={rate_hz}', *node_args],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        with ros_session(domain) as (context, executor, start):
            driver = RobotDriver(context, name='bench_robot')
            executor.add_node(driver.node)
            start()
            client = AsyncParameterClient(driver.node, 'ea_nav')
            if not client.wait_for_services(timeout_sec=60.0):
                raise RuntimeError('ea_nav_node did not come up')
            driver.wait_matched()
            others = sorted(
                name
                for name, _ in driver.node.get_node_names_and_namespaces()
                if name not in ('ea_nav', 'bench_robot')
            )
            if others:
                print(f'  WARNING: other nodes in domain {domain}: {others}')
            stop = threading.Event()

            def camera():  # 30 Hz, paced on the monotonic clock
                period, next_t = 1.0 / 30.0, time.monotonic()
                while not stop.is_set():
                    driver.publish()
                    next_t += period
                    time.sleep(max(0.0, next_t - time.monotonic()))

            thread = threading.Thread(target=camera, daemon=True)
            thread.start()
            time.sleep(1.0)
            # inputs only, no goal: subscriptions, decoding, executor and zero commands
            s0, scpu0 = time.monotonic(), _proc_cpu_s(proc.pid)
            time.sleep(5.0)
            idle_share = (_proc_cpu_s(proc.pid) - scpu0) / (time.monotonic() - s0)
            driver.send_goal(1000.0, 0.0)
            time.sleep(2.0)  # warm-up: history fills, caches settle
            t0, cpu0 = time.monotonic(), _proc_cpu_s(proc.pid)
            d0 = len(driver.diagnostics)
            time.sleep(seconds)
            t1, cpu1 = time.monotonic(), _proc_cpu_s(proc.pid)
            stop.set()
            thread.join()
            diags = [d[3] for d in driver.diagnostics[d0:]]
    finally:
        proc.terminate()
        proc.wait(timeout=10)
    frame = [
        float(d['frame_to_cmd_latency_s'])
        for d in diags
        if d.get('frame_to_cmd_latency_s', 'n/a') != 'n/a'
    ]
    tick = [float(d['tick_latency_s']) for d in diags if 'policy_step_s' in d]
    step = [float(d['policy_step_s']) for d in diags if 'policy_step_s' in d]
    return {
        'ticks': len(tick),
        'wall_s': t1 - t0,
        'cpu_s': cpu1 - cpu0,
        'frame': frame,
        'tick': tick,
        'step': step,
        'inputs_only_share': idle_share,
    }


def memory_ticks(
    total: int, checkpoint_at: int, overrides: dict, threads: int = 1
) -> tuple[float, float, float, float]:
    """RSS [MiB] after ``checkpoint_at`` and after ``total`` ticks, the seconds taken, and the
    median ratio of the node's tick time to the Policy.step inside it (no DDS, no
    concurrent callbacks)."""
    import rclpy
    import torch
    from rclpy.context import Context
    from rclpy.parameter import Parameter
    from test_node_support import scene

    from ea_nav_ros.node import EANavNode
    from msg_adapters import depth_to_image, odometry, rgb_to_image

    torch.set_num_threads(threads)
    context = Context()
    rclpy.init(context=context, domain_id=99)
    params = [Parameter(name, value=value) for name, value in overrides.items()]
    node = EANavNode(context=context, parameter_overrides=params)
    node._on_goal_pose(_goal_msg())
    rgb, depth = scene()
    rss_checkpoint = float('nan')
    ratios = []
    t0 = time.monotonic()
    try:
        for i in range(total):
            stamp = node.get_clock().now().nanoseconds
            node._on_rgb(rgb_to_image(rgb, stamp, 'camera'))
            node._on_depth(depth_to_image(depth, stamp, 'camera'))
            node._on_odometry(odometry(0.0, 0.0, 0.0, 0.0, 0.0, stamp))
            node.wait_decoded()  # images are decoded on the node's decoder thread
            t_tick = time.perf_counter()
            node._on_control_tick()
            tick_s = time.perf_counter() - t_tick
            if node.last_plan is not None and i >= 20:
                ratios.append(tick_s / node.last_plan.tick_s)
            if i + 1 == checkpoint_at:
                rss_checkpoint = _rss_mib()
        rss_end = _rss_mib()
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
    return rss_checkpoint, rss_end, time.monotonic() - t0, float(np.median(ratios))


def _goal_msg():
    from geometry_msgs.msg import PoseStamped

    msg = PoseStamped()
    msg.header.frame_id = 'odom'
    msg.pose.position.x = 1000.0
    msg.pose.orientation.w = 1.0
    return msg


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--seconds', type=float, default=15.0, help='measured DDS window [s]')
    parser.add_argument('--rate-hz', type=float, default=10.0, help='node control_rate_hz')
    parser.add_argument('--ticks', type=int, default=10_000, help='ticks for the memory part')
    parser.add_argument('--domain', type=int, default=48)
    parser.add_argument('--preset', choices=('tiny', 'paper'), default='tiny')
    parser.add_argument('--inference', choices=('reference', 'fast'), default='reference')
    parser.add_argument('--threads', type=int, default=1, help='torch threads of the node')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        return run(args, paper_checkpoint(folder) if args.preset == 'paper' else None)


def run(args, checkpoint: str | None) -> int:
    print(f'machine: {_cpu_name()}, {os.cpu_count()} cores, Python {platform.python_version()}')
    source = 'shipped checkpoint' if checkpoint is None else 'random-initialised'
    print(
        f'preset: {args.preset} ({source}), inference {args.inference}, 64x64 RGB-D at 30 Hz, '
        f'torch {args.threads} thread(s)'
    )
    print(f'load average before: {os.getloadavg()[0]:.2f} (other work skews every figure)')
    # every tick's diagnostics (the node's default publishes them once a second)
    overrides = {'inference': args.inference, 'diagnostic_period': 0.0}
    if checkpoint is not None:
        overrides['checkpoint'] = checkpoint
    node_args = [a for k, v in overrides.items() for a in ('-p', f'{k}:={v}')]

    n_alone = 200 if args.preset == 'tiny' else 30
    step_alone = policy_step_alone(n_alone, checkpoint, args.inference, args.threads)
    print(f'Policy.step alone: median {step_alone * 1e3:.2f} ms')

    r = over_dds(args.seconds, args.rate_hz, args.domain, node_args, args.threads)
    per_tick_cpu = r['cpu_s'] / max(r['ticks'], 1)
    print(f'over DDS, control {args.rate_hz:g} Hz, {r["ticks"]} ticks in {r["wall_s"]:.1f} s:')
    print(
        f'  frame-to-cmd latency: median {_pct(r["frame"], 50) * 1e3:.1f} ms, '
        f'p99 {_pct(r["frame"], 99) * 1e3:.1f} ms (includes the wait for the next tick, '
        f'<= {1e3 / args.rate_hz:.0f} ms)'
    )
    print(
        f'  tick latency: median {_pct(r["tick"], 50) * 1e3:.2f} ms, '
        f'p99 {_pct(r["tick"], 99) * 1e3:.2f} ms; Policy.step inside it: median '
        f'{_pct(r["step"], 50) * 1e3:.2f} ms'
    )
    print(
        f'  node CPU share: {100.0 * r["cpu_s"] / r["wall_s"]:.1f} % of one core '
        f'({per_tick_cpu * 1e3:.1f} ms CPU per tick, decoding 30 Hz input included); with '
        f'the same input and no goal (no policy step): {100.0 * r["inputs_only_share"]:.1f} %'
    )
    ratio_tick = _pct(r['tick'], 50) / max(_pct(r['step'], 50), 1e-9)
    print(f'  overhead ratio tick / Policy.step (same ticks): {ratio_tick:.2f}x (target < 1.2x)')
    print(
        f'  overhead ratio node CPU per tick / Policy.step alone: {per_tick_cpu / step_alone:.2f}x'
    )

    checkpoint = min(1000, max(1, args.ticks // 3))
    rss_1k, rss_end, took, ratio_alone = memory_ticks(
        args.ticks, checkpoint, overrides, args.threads
    )
    print(
        f'  overhead ratio tick / Policy.step without DDS traffic (node callbacks called in '
        f'turn): {ratio_alone:.2f}x'
    )
    growth = 100.0 * (rss_end - rss_1k) / rss_1k
    print(
        f'memory (no DDS, node callbacks called directly, {took:.0f} s): RSS after '
        f'{checkpoint} ticks {rss_1k:.1f} MiB, after {args.ticks} ticks {rss_end:.1f} MiB '
        f'({growth:+.2f} %, target within 5 %)'
    )
    print(f'load average after: {os.getloadavg()[0]:.2f}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
