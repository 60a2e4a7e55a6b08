"""Ray-cast RGB-D: z-depth of a wall and of the floor against hand-worked values, K, noise."""

import math

import numpy as np

from ea_nav_core.embodiment import Embodiment, RobotProfile
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix
from ea_nav_core.sim.simulator import Simulator
from ea_nav_core.sim.worlds import Box, World

BODY = Embodiment(0.4, 0.3, 0.5, 0.05)


def _profile(camera_height=0.3, pitch_deg=0.0):
    return RobotProfile('test', BODY, 0.5, 1.0, 1.0, 1.0, camera_height, pitch_deg)


def _wall_world(face_x=3.0):
    wall = Box((face_x + 0.1, 0.0, 1.5), (0.1, 5.0, 1.5), rgba=(0.9, 0.1, 0.1, 1.0))
    return World('custom', 0, (wall,), (0.0, 0.0, 0.0), (1.0, 0.0), (-1, 4, -5, 5))


def test_intrinsics_by_hand():
    K = intrinsics_matrix(CameraConfig(64, 48, hfov_deg=90.0))
    np.testing.assert_allclose(K, [[32.0, 0, 31.5], [0, 32.0, 23.5], [0, 0, 1]], atol=1e-12)


def test_wall_depth_is_z_depth_within_one_percent():
    # camera 0.2 m ahead of the base centre (L/2), wall face at x = 3.0 -> z = 2.8 m everywhere
    sim = Simulator(_wall_world(), _profile(), CameraConfig(33, 33, hfov_deg=60.0))
    rgb, depth = sim.render()
    wall = np.abs(rgb[..., 0].astype(int) - rgb[..., 1].astype(int)) > 60  # red pixels
    assert wall.sum() > 200
    np.testing.assert_allclose(depth[wall], 2.8, rtol=0.01)
    assert abs(depth[16, 16] - 2.8) < 1e-4
    # an edge pixel: the ray is longer than 2.8 m but its z-depth is not
    assert abs(depth[16, 0] - 2.8) < 0.028


def test_floor_depth_of_a_pitched_camera():
    h, pitch = 0.5, 30.0
    world = World('custom', 0, (), (0.0, 0.0, 0.0), (1.0, 0.0), (-5, 5, -5, 5))
    sim = Simulator(world, _profile(h, pitch), CameraConfig(33, 33, hfov_deg=60.0))
    _, depth = sim.render()
    # optical axis 30 deg down from 0.5 m meets the floor 0.5 / sin(30) = 1.0 m away
    assert abs(depth[16, 16] - 1.0) < 0.01
    # top row centre: 30 deg - atan(16 / f) = 0.757 deg down, f = 16.5 / tan(30 deg); it
    # would meet the floor 0.5 / sin(0.757 deg) = 37.8 m away, beyond the 10 m range -> NaN
    K = sim.intrinsics
    down = 30.0 - math.degrees(math.atan(K[1, 2] / K[1, 1]))
    assert abs(down - 0.757) < 1e-3
    assert np.isnan(depth[0, 16])
    # 8 rows below the axis: the ray is tilt = atan(8 / f) further down, its length to the
    # floor 0.5 / sin(30 deg + tilt) and its z-depth that times cos(tilt)
    v = 16 + 0  # the centre row was checked; now a lower row, 8 px below the axis
    tilt = math.atan(8 / K[1, 1])
    angle = math.radians(30.0) + tilt
    assert abs(depth[v + 8, 16] - 0.5 / math.sin(angle) * math.cos(tilt)) < 0.01


def test_rgb_carries_floor_checker_and_obstacle_colour():
    world = _wall_world(face_x=4.0)
    sim = Simulator(world, _profile(0.3, 15.0), CameraConfig(48, 48, hfov_deg=90.0))
    rgb, _ = sim.render()
    floor = rgb[30:].reshape(-1, 3)
    grey = floor[np.abs(floor[:, 0].astype(int) - floor[:, 2].astype(int)) < 20]
    assert len(np.unique(grey[:, 0] // 20)) >= 2  # light and dark checker squares
    assert (rgb[5:20, 24, 0] > 2 * rgb[5:20, 24, 1].astype(int) + 10).any()  # red wall


def test_depth_noise_and_dropout_are_seeded():
    cfg = CameraConfig(32, 32, hfov_deg=60.0, depth_noise_per_m=0.01, dropout=0.2)
    a = Simulator(_wall_world(), _profile(), cfg, seed=3).render()[1]
    b = Simulator(_wall_world(), _profile(), cfg, seed=3).render()[1]
    c = Simulator(_wall_world(), _profile(), cfg, seed=4).render()[1]
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(np.nan_to_num(a), np.nan_to_num(c))
    frac = np.isnan(a[:16]).mean()  # the upper half sees only the wall, z = 2.8 m
    assert 0.12 < frac < 0.28
    # sigma = 0.01 * 2.8^2 = 0.078 m
    assert 0.06 < np.nanstd(a[:16]) < 0.10
    assert abs(np.nanmean(a[:16]) - 2.8) < 0.02
