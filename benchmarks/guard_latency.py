"""Depth guard cost per control tick (``ea_nav_core.safety.DepthGuard``), with the policy's own
tick time beside it for scale.

    python benchmarks/guard_latency.py [--ticks 120] [--robots turtlebot4 go2]

Drives each robot through an indoor world of the simulator (seed 720003, a fixed weave of
commands) and times ``add_depth`` + ``check`` per tick (sweeps from the body's velocity, and at
64 x 64 also the at-rest sweep, ``track_velocity=False``, and the memory that forgets by time
instead of by view, ``view_memory=False``; the four take turns going first) at the
evaluation's 64 x 64 depth, and at
640 x 480 (a second simulator in lockstep renders it) with the node's ray sampling
(``ea_nav_ros.guard_wiring``: 64 rays across), against
one ``Policy.step`` of the shipped tiny checkpoint on the same frames. Prints median / p90 ms and
the remembered points at the end. One thread; the machine is named in the first line.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np
import torch

from ea_nav_core.checkpoints import default_checkpoint_path
from ea_nav_core.embodiment import robot_profile
from ea_nav_core.evaluate.closed_loop import camera_mount
from ea_nav_core.policy import Policy
from ea_nav_core.safety import DepthGuard, guard_config
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix
from ea_nav_core.sim.simulator import Simulator
from ea_nav_core.sim.worlds import make_world

GUARD_RAYS_ACROSS = 64  # as ea_nav_ros.guard_wiring (not imported: no rclpy needed here)


def _stats(ms: list[float]) -> str:
    return f'median {np.median(ms):6.2f} ms, p90 {np.percentile(ms, 90):6.2f} ms'


def run(robot: str, ticks: int, policy: Policy) -> None:
    profile = robot_profile(robot)
    cam = CameraConfig(width=64, height=64)
    sim = Simulator(make_world('indoor', 720003), profile, cam, seed=0)
    mount = camera_mount(profile)
    small = DepthGuard(profile.embodiment, intrinsics_matrix(cam), mount, guard_config(profile))
    big_cam = CameraConfig(width=640, height=480)
    big_sim = Simulator(make_world('indoor', 720003), profile, big_cam, seed=0)  # in lockstep
    big = DepthGuard(
        profile.embodiment,
        intrinsics_matrix(big_cam),
        mount,
        guard_config(profile, stride=max(1, 640 // GUARD_RAYS_ACROSS)),
    )
    at_rest = DepthGuard(
        profile.embodiment,
        intrinsics_matrix(cam),
        mount,
        guard_config(profile, track_velocity=False),
    )
    by_time = DepthGuard(
        profile.embodiment,
        intrinsics_matrix(cam),
        mount,
        guard_config(profile, view_memory=False),
    )
    t_small, t_big, t_rest, t_time, t_policy = [], [], [], [], []
    policy.reset()
    for i in range(ticks):
        rgb, depth = sim.render()
        _, big_depth = big_sim.render()
        cmd = (0.6 * profile.max_linear_speed, 0.8 * math.sin(0.15 * i))
        runs = (
            (small, depth, t_small),
            (big, big_depth, t_big),
            (at_rest, depth, t_rest),
            (by_time, depth, t_time),
        )
        # the order rotates every tick: whichever runs first after the render pays ~0.3 ms of
        # cold caches (measured: fixed order made the first guard look 2x slower than the last)
        for guard, depth_m, out in runs[i % len(runs) :] + runs[: i % len(runs)]:
            guard.velocity = (sim.v, sim.w)  # what apply() estimates from the sent commands
            t0 = time.perf_counter()
            guard.add_depth(depth_m, sim.pose, sim.time_s)
            guard.check(cmd, sim.pose)
            out.append(1e3 * (time.perf_counter() - t0))
        t0 = time.perf_counter()
        policy.step(rgb, depth, (3.0, 0.0), profile.embodiment, sim.time_s)
        t_policy.append(1e3 * (time.perf_counter() - t0))
        for s in (sim, big_sim):
            if s.step(*cmd).collided:  # keep weaving from where it stands
                s.step(0.0, 0.5)
    n_small, n_big, n_time = (len(g.points_base(sim.pose)) for g in (small, big, by_time))
    print(f'{robot}:')
    print(f'  guard, 64 x 64 depth     {_stats(t_small)}  ({n_small} points)')
    print(f'  guard, 640 x 480 depth   {_stats(t_big)}  ({n_big} points)')
    print(f'  guard, 64 x 64, at rest  {_stats(t_rest)}  (track_velocity=False)')
    print(f'  velocity tracking / at rest, median: {np.median(t_small) / np.median(t_rest):.2f}')
    print(f'  guard, 64 x 64, by time  {_stats(t_time)}  ({n_time} points, view_memory=False)')
    print(f'  view memory / by time, median: {np.median(t_small) / np.median(t_time):.2f}')
    print(f'  Policy.step (tiny, fp32) {_stats(t_policy)}')
    ratio = np.median(t_small) / np.median(t_policy)
    print(f'  guard / policy tick, median: {ratio:.2f}')


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--ticks', type=int, default=120)
    parser.add_argument('--robots', nargs='+', default=['turtlebot4', 'go2'])
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(f'machine: {platform.processor() or platform.machine()}, 1 thread; {args.ticks} ticks')
    policy = Policy.load(default_checkpoint_path())
    for robot in args.robots:
        run(robot, args.ticks, policy)


if __name__ == '__main__':
    main()
