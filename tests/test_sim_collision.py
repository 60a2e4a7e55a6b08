"""MuJoCo is the collision authority: boxes across the path collide, low and high ones do not."""

import numpy as np

from ea_nav_core.embodiment import Embodiment, RobotProfile
from ea_nav_core.sim.collision import MujocoCollider
from ea_nav_core.sim.footprint import footprint_overlaps
from ea_nav_core.sim.mjcf import build_model
from ea_nav_core.sim.simulator import Simulator
from ea_nav_core.sim.worlds import Box, World, make_world, relevant_obstacles

BODY = Embodiment(0.4, 0.3, 0.4, 0.1)  # L, W, H, P_max


def _world(*boxes):
    return World('custom', 0, tuple(boxes), (0.0, 0.0, 0.0), (5.0, 0.0), (-3, 6, -3, 3))


def _profile(body=BODY):
    return RobotProfile('test', body, 0.5, 1.0, 10.0, 10.0, 0.3, 0.0)


def test_box_across_the_path_collides_and_low_box_does_not():
    wall = Box((1.0, 0.0, 0.5), (0.1, 1.0, 0.5))  # faces at x = 0.9 and 1.1
    curb = Box((3.0, 0.0, 0.05), (0.1, 1.0, 0.05))  # top 0.10 m <= P_max 0.10
    bar = Box((4.0, 0.0, 0.6), (0.1, 1.0, 0.2))  # bottom 0.40 m >= H 0.40
    c = MujocoCollider(build_model(_world(wall, curb, bar), BODY))
    # body front at x + 0.2: clear at 0.69 (front 0.89), in the wall at 0.71 (front 0.91)
    assert c.contacts(0.69, 0.0, 0.0) == []
    assert c.contacts(0.71, 0.0, 0.0) == [0]
    assert c.collides(1.0, 0.0, 0.0)
    for x in np.linspace(2.6, 4.4, 19):  # over the curb and under the bar
        assert not c.collides(x, 0.0, 0.0), x
    # the same curb is an obstacle for a body that cannot step 0.1 m
    wheels = Embodiment(0.4, 0.3, 0.4, 0.02)
    c2 = MujocoCollider(build_model(_world(wall, curb, bar), wheels))
    assert c2.contacts(3.0, 0.0, 0.0) == [1]
    tall = Embodiment(0.4, 0.3, 0.6, 0.02)
    assert MujocoCollider(build_model(_world(wall, curb, bar), tall)).contacts(4.0, 0, 0) == [2]


def test_yawed_body_corner_reaches_further():
    wall = Box((1.0, 0.0, 0.5), (0.1, 1.0, 0.5))
    c = MujocoCollider(build_model(_world(wall), BODY))
    # at yaw 45 deg the footprint reaches (0.2 + 0.15) / sqrt(2) = 0.2475 m ahead
    assert not c.collides(0.9 - 0.2475 - 0.01, 0.0, np.pi / 4)
    assert c.collides(0.9 - 0.2475 + 0.01, 0.0, np.pi / 4)


def test_mujoco_agrees_with_exact_footprint_check():
    world = make_world('hard', 1)
    rel = relevant_obstacles(world, BODY)
    c = MujocoCollider(build_model(world, BODY))
    rng = np.random.default_rng(5)
    xmin, xmax, ymin, ymax = world.bounds
    poses = np.column_stack(
        [
            rng.uniform(xmin, xmax, 400),
            rng.uniform(ymin, ymax, 400),
            rng.uniform(-np.pi, np.pi, 400),
        ]
    )
    exact = footprint_overlaps(rel, poses, BODY.length, BODY.width)
    # a 2 mm shrink / grow band absorbs touching-contact tolerance
    inner = footprint_overlaps(rel, poses, BODY.length - 0.004, BODY.width - 0.004)
    outer = footprint_overlaps(rel, poses, BODY.length + 0.004, BODY.width + 0.004)
    mj = np.array([c.collides(*p) for p in poses])
    assert exact.sum() > 20  # the sample does hit things
    assert np.all(mj[inner]) and not np.any(mj[~outer])


def test_simulator_blocks_motion_into_a_wall():
    wall = Box((1.0, 0.0, 0.5), (0.1, 1.0, 0.5))
    sim = Simulator(_world(wall), _profile(), camera=None)
    collided_at = None
    for k in range(40):
        r = sim.step(0.5, 0.0)
        if r.collided:
            collided_at = k
            break
    assert collided_at is not None
    assert sim.x + BODY.length / 2 <= 0.9 + 1e-9  # never inside the wall
    assert sim.v == 0.0 and sim.collision_count == 1
    assert not sim.arrived
