"""Depth to points, camera mount, multi-frame fusion, RANSAC ground, occupancy and the fast
footprint checker against the brute-force clearance."""

import math

import numpy as np
import pytest

from ea_nav_core.collision import FootprintChecker
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.geometry import (
    CameraMount,
    OccupancyGrid,
    camera_to_base,
    clearance_field,
    dedupe_points,
    depth_to_points,
    fit_ground_ransac,
    fuse_local_cloud,
    height_above_ground,
    trajectory_clearance,
)
from ea_nav_core.pointcloud import base_to_camera, optical_to_base_rotation

K = np.array([[100.0, 0.0, 1.0], [0.0, 100.0, 1.0], [0.0, 0.0, 1.0]])


def test_depth_to_points_hand_values_and_invalid_pixels():
    depth = np.array([[np.nan, 0.0, -1.0], [np.inf, 2.0, 2.0], [1.0, 0.0, 0.0]])
    pts = depth_to_points(depth, K)
    # (u=1, v=1) is the principal point; (u=2, v=1) one pixel right: x = 1 * 2 / 100.
    # (u=0, v=2): x = -1 * 1 / 100, y = +1 * 1 / 100 (y down).
    np.testing.assert_allclose(pts, [[0.0, 0.0, 2.0], [0.02, 0.0, 2.0], [-0.01, 0.01, 1.0]])
    assert len(depth_to_points(depth, K, max_depth_m=1.5)) == 1
    assert len(depth_to_points(depth, K, stride=2)) == 1  # rows/cols 0 and 2: only (0, 2)
    with pytest.raises(ValueError, match='K'):
        depth_to_points(depth, np.eye(2))
    with pytest.raises(ValueError, match='stride'):
        depth_to_points(depth, K, stride=0)


def test_camera_to_base_axes_height_and_pitch():
    level = CameraMount(height_m=0.5, pitch_rad=0.0, x_m=0.1)
    out = camera_to_base([[0.0, 0.0, 1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]], level)
    # optical forward -> base +x, optical right -> base -y, optical down -> base -z.
    np.testing.assert_allclose(
        out, [[1.1, 0.0, 0.5], [0.1, -1.0, 0.5], [0.1, 0.0, -0.5]], atol=1e-12
    )
    tilted = CameraMount(height_m=0.5, pitch_rad=math.radians(30.0))
    fwd = camera_to_base([[0.0, 0.0, 2.0]], tilted)[0]
    np.testing.assert_allclose(fwd, [2 * math.cos(math.radians(30)), 0.0, 0.5 - 1.0], atol=1e-12)
    assert CameraMount.from_profile('go2').pitch_rad == pytest.approx(math.radians(15.0))


def test_base_to_camera_inverts_camera_to_base():
    mount = CameraMount(height_m=0.4, pitch_rad=math.radians(12.0), x_m=0.2, y_m=-0.05,
                        yaw_rad=math.radians(20.0))  # fmt: skip
    pts = np.random.default_rng(0).normal(size=(50, 3))
    np.testing.assert_allclose(base_to_camera(camera_to_base(pts, mount), mount), pts, atol=1e-12)
    # the optical centre is the camera origin; a point ahead along the optical axis has z > 0
    np.testing.assert_allclose(
        base_to_camera([mount.translation_m], mount), [[0, 0, 0]], atol=1e-12
    )
    with pytest.raises(ValueError, match=r'\(N, 3\)'):
        base_to_camera(np.zeros((3, 2)), mount)


def _floor_depth(mount, shape=(24, 32)):
    """Depth image of a flat floor at base z = 0 (pixels looking up are NaN)."""
    h, w = shape
    Kc = np.array([[30.0, 0.0, (w - 1) / 2], [0.0, 30.0, (h - 1) / 2], [0.0, 0.0, 1.0]])
    v, u = np.mgrid[0:h, 0:w].astype(float)
    rays = np.stack([(u - Kc[0, 2]) / 30.0, (v - Kc[1, 2]) / 30.0, np.ones_like(u)], -1)
    dz = (rays @ optical_to_base_rotation(mount).T)[..., 2]
    with np.errstate(divide='ignore'):
        depth = np.where(dz < 0, -mount.height_m / dz, np.nan)
    return depth, Kc


def test_floor_pixels_land_on_the_ground_and_the_centre_ray_where_trigonometry_says():
    mount = CameraMount(height_m=0.3, pitch_rad=math.radians(10.0))
    depth, Kc = _floor_depth(mount, (25, 33))  # odd sizes: a pixel on the optical axis
    pts = camera_to_base(depth_to_points(depth, Kc), mount)
    np.testing.assert_allclose(pts[:, 2], 0.0, atol=1e-9)
    centre = camera_to_base(
        depth_to_points(
            np.where(np.arange(33)[None] == 16, depth, np.nan) * (np.arange(25)[:, None] == 12), Kc
        ),
        mount,
    )
    np.testing.assert_allclose(centre, [[0.3 / math.tan(math.radians(10.0)), 0.0, 0.0]], atol=1e-9)


def test_fuse_two_frames_into_the_reference_base_frame():
    mount = CameraMount(height_m=0.5, pitch_rad=0.0)
    Kc = np.array([[10.0, 0.0, 0.0], [0.0, 10.0, 0.0], [0.0, 0.0, 1.0]])
    depths = np.full((2, 1, 1), 2.0)  # one pixel each, on the optical axis, 2 m ahead
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi / 2]])
    cloud = fuse_local_cloud(depths, Kc, mount, poses)
    # Frame 1 stands at (1, 0) facing +y: its point is at (1, 2) in frame 0's base.
    np.testing.assert_allclose(cloud, [[2.0, 0.0, 0.5], [1.0, 2.0, 0.5]], atol=1e-6)
    cloud1 = fuse_local_cloud(depths, Kc, mount, poses, ref_index=1)
    # Frame 0's point (2, 0) seen from (1, 0) facing +y: 1 m to the right, (0, -1).
    np.testing.assert_allclose(cloud1, [[0.0, -1.0, 0.5], [2.0, 0.0, 0.5]], atol=1e-6)
    with pytest.raises(ValueError, match='poses_odom'):
        fuse_local_cloud(depths, Kc, mount, poses[:1])


def test_ransac_recovers_a_tilted_offset_plane_with_30_percent_outliers():
    rng = np.random.default_rng(7)
    tilt = math.radians(8.0)
    normal = np.array(
        [math.sin(tilt) * math.cos(0.6), math.sin(tilt) * math.sin(0.6), math.cos(tilt)]
    )
    d = 0.07  # the floor 7 cm below the base origin along the normal
    xy = rng.uniform(-3.0, 3.0, size=(1400, 2))
    z = -(normal[0] * xy[:, 0] + normal[1] * xy[:, 1] + d) / normal[2]
    inliers = np.c_[xy, z] + rng.normal(0.0, 0.004, size=(1400, 3))
    outliers = rng.uniform([-3, -3, -0.2], [3, 3, 1.5], size=(600, 3))
    pts = rng.permutation(np.vstack([inliers, outliers]))
    n_fit, d_fit = fit_ground_ransac(pts, rng=11)
    angle = math.degrees(math.acos(min(1.0, float(n_fit @ normal))))
    assert angle < 1.0
    assert abs(d_fit - d) < 0.01
    assert n_fit[2] > 0
    h = height_above_ground(np.array([[0.0, 0.0, 0.0]]), (n_fit, d_fit))
    assert h[0] == pytest.approx(d, abs=0.01)
    # Deterministic for a seed.
    n2, d2 = fit_ground_ransac(pts, rng=11)
    np.testing.assert_array_equal(n_fit, n2)
    assert d2 == d_fit


def test_ransac_ignores_a_wall_with_more_points_than_the_floor():
    rng = np.random.default_rng(1)
    floor = np.c_[rng.uniform(0, 3, (300, 2)), np.zeros(300)]
    wall = np.c_[np.full(900, 2.0), rng.uniform(-2, 2, 900), rng.uniform(0, 2, 900)]
    n, d = fit_ground_ransac(np.vstack([floor, wall]), rng=0)
    assert n[2] > math.cos(math.radians(1.0))
    assert abs(d) < 0.01
    with pytest.raises(ValueError, match='no plane'):
        fit_ground_ransac(wall, rng=0)


def test_occupancy_cells_and_clearance_field_match_brute_force():
    grid = OccupancyGrid.from_points(
        [[0.12, 0.07]], resolution_m=0.05, bounds_xy=(0.0, 0.2, 0.0, 0.2)
    )
    assert grid.origin_xy == (0.0, 0.0)
    assert np.argwhere(grid.occupied).tolist() == [[1, 2]]  # iy = 1, ix = 2
    rng = np.random.default_rng(5)
    pts = rng.uniform(0.0, 2.0, size=(12, 2))
    grid = OccupancyGrid.from_points(pts, resolution_m=0.1, bounds_xy=(0, 2, 0, 2))
    field = clearance_field(grid)
    centres = grid.cell_centres()
    occ = centres[grid.occupied]
    brute = np.linalg.norm(centres[:, :, None, :] - occ[None, None], axis=-1).min(axis=-1)
    np.testing.assert_allclose(field, brute, atol=1e-4)
    # Point queries are within a cell diagonal of the true distance to the points.
    q = rng.uniform(0.0, 2.0, size=(200, 2))
    true = np.linalg.norm(q[:, None] - pts[None], axis=-1).min(axis=1)
    assert np.all(np.abs(grid.lookup(field, q) - true) <= 0.1 * math.sqrt(2) + 1e-6)
    assert np.isnan(grid.lookup(field, [[5.0, 5.0]]))[0]
    assert grid.inflated(0.15).occupied.sum() > grid.occupied.sum()


def test_dedupe_keeps_a_subset_within_a_cell_diagonal():
    rng = np.random.default_rng(2)
    pts = rng.uniform(-1, 1, size=(3000, 2))
    kept = dedupe_points(pts, 0.1)
    assert len(kept) <= 400 and len(kept) > 300
    assert {tuple(p) for p in kept} <= {tuple(p) for p in pts}
    gap = np.linalg.norm(pts[:, None] - kept[None], axis=-1).min(axis=1)
    assert gap.max() <= 0.1 * math.sqrt(2)


@pytest.mark.parametrize(
    'body', [Embodiment(0.7, 0.31, 0.4, 0.15), Embodiment(0.34, 0.34, 0.35, 0.015)]
)
def test_fast_checker_matches_brute_force(body):
    rng = np.random.default_rng(9)
    obstacles = np.vstack(
        [rng.uniform(-2, 2, (300, 2)), np.c_[np.linspace(-2, 2, 400), np.full(400, 1.0)]]
    )
    poses = np.c_[rng.uniform(-2.5, 2.5, (60, 30, 2)), rng.uniform(-np.pi, np.pi, (60, 30, 1))]
    checker = FootprintChecker(
        obstacles, body, bounds_xy=(-2, 2, -2, 2), resolution_m=0.05, cap_m=0.05
    )
    exact = trajectory_clearance(obstacles, poses.reshape(-1, 3), body).reshape(60, 30)
    np.testing.assert_allclose(
        checker.clearance(poses.reshape(-1, 3)).reshape(60, 30), exact, atol=1e-12
    )
    true_min = exact.min(axis=1)
    got = checker.min_clearance_capped(poses)
    assert got.shape == (60,)
    np.testing.assert_array_equal(got <= 0, true_min <= 0)
    above = true_min > 0.05
    assert np.all(got[above] > 0.05)
    resolved = (true_min <= 0.05) & (true_min > 0)
    np.testing.assert_allclose(got[resolved], true_min[resolved], atol=1e-12)
