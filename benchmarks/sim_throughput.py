"""Simulated steps per second with RGB-D, one core: expert + unicycle + MuJoCo contacts + render.

Usage: python benchmarks/sim_throughput.py [--steps 600] [--kinds easy,hard,indoor,gap]

For each image size (64 and 224 px square) and world kind it runs the privileged expert for
``--steps`` control steps (restarting the episode on arrival or collision) and renders an RGB-D
frame at every step, then prints steps/s; planning (once per episode) is included. Ratios
between rows are comparable within one run; absolute numbers depend on the machine printed.
"""

import os

os.environ.setdefault('OMP_NUM_THREADS', '1')
os.environ.setdefault('OPENBLAS_NUM_THREADS', '1')

import argparse
import platform
import time

from ea_nav_core.embodiment import ROBOT_PROFILES
from ea_nav_core.sim.camera import CameraConfig
from ea_nav_core.sim.expert import Expert
from ea_nav_core.sim.simulator import Simulator
from ea_nav_core.sim.worlds import make_world


def _cpu_name() -> str:
    try:
        with open('/proc/cpuinfo') as f:
            for line in f:
                if line.startswith('model name'):
                    return line.split(':', 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def measure(
    kind: str, size: int, steps: int, body_name: str = 'turtlebot4'
) -> tuple[float, float]:
    """(steps/s with rendering, render-only frames/s)."""
    body = ROBOT_PROFILES[body_name]
    camera = CameraConfig(size, size)
    seed, done, render_s = 0, 0, 0.0
    start = time.perf_counter()
    while done < steps:
        world = make_world(kind, seed)
        sim = Simulator(world, body, camera)
        expert = Expert(world, body)
        seed += 1
        while done < steps and not sim.arrived:
            t0 = time.perf_counter()
            sim.render()
            render_s += time.perf_counter() - t0
            v, w = expert.act(*sim.pose, sim.v, sim.w)
            done += 1
            if sim.step(v, w).collided:
                break
    total = time.perf_counter() - start
    return steps / total, steps / render_s


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--steps', type=int, default=600)
    parser.add_argument('--kinds', default='easy,hard,indoor,gap')
    parser.add_argument('--sizes', default='64,224')
    args = parser.parse_args()
    print(f'machine: {_cpu_name()}, {os.cpu_count()} logical cores visible, one used')
    print(f'{"size":>6} {"world":>8} {"steps/s":>9} {"render fps":>11} {"rest ms/step":>13}')
    for size in (int(s) for s in args.sizes.split(',')):
        for kind in args.kinds.split(','):
            sps, fps = measure(kind, size, args.steps)
            rest_ms = 1e3 * (1.0 / sps - 1.0 / fps)  # expert, motion, contacts, planning
            print(f'{size:>6} {kind:>8} {sps:>9.0f} {fps:>11.0f} {rest_ms:>13.3f}')


if __name__ == '__main__':
    main()
