"""The MuJoCo model of a world and one body: MJCF text and the compiled ``mujoco.MjModel``.

Geom groups (also used to mask rays): 0 the floor, 1 obstacles, 3 the body. Collision filter:
the body box has contype 0 / conaffinity 1; obstacles relevant for this body (see
``worlds.height_class``) have contype 1 / conaffinity 0, the others and the floor 0 / 0. So the
only contacts MuJoCo can report are body versus a box the body can actually hit. The body hangs
on a free joint (a mocap body would count as welded to the world and MuJoCo skips contacts
between static geoms); the simulator never integrates dynamics, it writes ``qpos`` (kinematic
body) and runs ``mj_kinematics`` + ``mj_collision``.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.sim.worlds import World, height_class

__all__ = ['FLOOR_GROUP', 'OBSTACLE_GROUP', 'BODY_GROUP', 'SimModel', 'build_model', 'world_mjcf']

FLOOR_GROUP = 0
OBSTACLE_GROUP = 1
BODY_GROUP = 3
BODY_NAME = 'robot'


@dataclass(frozen=True)
class SimModel:
    """A compiled model and the ids the simulator needs."""

    model: mujoco.MjModel
    floor_geom: int
    obstacle_geoms: np.ndarray  # (M,) geom id of world.obstacles[i]
    body_geom: int
    body_id: int
    qpos_adr: int  # start of the free joint's 7 qpos values (x, y, z, qw, qx, qy, qz)


def world_mjcf(world: World, embodiment: Embodiment) -> str:
    """MJCF text for the world's floor and boxes plus a box body of ``embodiment``'s size."""
    xmin, xmax, ymin, ymax = world.bounds
    floor_half = max(abs(xmin), abs(xmax), abs(ymin), abs(ymax)) + 20.0
    lines = [
        '<mujoco model="ea_nav_sim">',
        '  <compiler angle="radian"/>',
        '  <option timestep="0.1"/>',
        '  <worldbody>',
        f'    <geom name="floor" type="plane" size="{floor_half} {floor_half} 0.1" '
        f'group="{FLOOR_GROUP}" contype="0" conaffinity="0" rgba="0.5 0.5 0.5 1"/>',
    ]
    for i, box in enumerate(world.obstacles):
        relevant = height_class(box, embodiment) == 'obstacle'
        cx, cy, cz = box.centre
        hx, hy, hz = box.half_size
        r, g, b, a = box.rgba
        lines.append(
            f'    <geom name="obstacle_{i}" type="box" pos="{cx:.6f} {cy:.6f} {cz:.6f}" '
            f'size="{hx:.6f} {hy:.6f} {hz:.6f}" euler="0 0 {box.yaw:.6f}" '
            f'group="{OBSTACLE_GROUP}" contype="{int(relevant)}" conaffinity="0" '
            f'rgba="{r:.4f} {g:.4f} {b:.4f} {a:.4f}"/>'
        )
    L, W, H = embodiment.length, embodiment.width, embodiment.height
    lines += [
        f'    <body name="{BODY_NAME}" pos="0 0 0">',
        '      <freejoint name="robot_pose"/>',
        f'      <geom name="body_box" type="box" size="{L / 2:.6f} {W / 2:.6f} {H / 2:.6f}" '
        f'pos="0 0 {H / 2:.6f}" group="{BODY_GROUP}" contype="0" conaffinity="1" '
        'rgba="0.1 0.1 0.1 1"/>',
        '    </body>',
        '  </worldbody>',
        '</mujoco>',
    ]
    return '\n'.join(lines)


def build_model(world: World, embodiment: Embodiment) -> SimModel:
    """Compile ``world_mjcf`` and look up the geom and body ids."""
    model = mujoco.MjModel.from_xml_string(world_mjcf(world, embodiment))
    gid = lambda name: mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, name)  # noqa: E731
    body_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, BODY_NAME)
    return SimModel(
        model=model,
        floor_geom=gid('floor'),
        obstacle_geoms=np.array(
            [gid(f'obstacle_{i}') for i in range(len(world.obstacles))], np.int32
        ),
        body_geom=gid('body_box'),
        body_id=body_id,
        qpos_adr=int(model.jnt_qposadr[model.body_jntadr[body_id]]),
    )
