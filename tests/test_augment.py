"""Risk Trajectory Augmentation on a synthetic corridor rendered to depth."""

import math

import numpy as np
import pytest

from ea_nav_core.augment import (
    RiskAugmentConfig,
    augment_sample,
    label_trajectory,
    risk_trajectory_augmentation,
    smooth_trajectory,
)
from ea_nav_core.correction import BINS_DEG, rotate_trajectory
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.geometry import (
    CameraMount,
    fuse_local_cloud,
    obstacle_points,
    trajectory_clearance,
    trajectory_collides,
    waypoint_clearance,
)
from ea_nav_core.pointcloud import optical_to_base_rotation

K = np.array([[40.0, 0.0, 31.5], [0.0, 40.0, 23.5], [0.0, 0.0, 1.0]])
MOUNT = CameraMount(height_m=0.3, pitch_rad=math.radians(10.0))
BODY = Embodiment(0.5, 0.4, 0.4, 0.05)
# Corridor 2 m wide (walls at y = +-1), a 0.5 m high box on the right ahead, floor z = 0.
BOXES = [
    (-1.0, 9.0, 1.0, 1.2, 0.0, 2.0),
    (-1.0, 9.0, -1.2, -1.0, 0.0, 2.0),
    (1.2, 1.6, -0.8, -0.4, 0.0, 0.5),
]


def _render(pose, shape=(48, 64)):
    """Depth of the boxes and the floor seen from base pose (x, y, yaw): ray casting."""
    v, u = np.mgrid[0 : shape[0], 0 : shape[1]].astype(float)
    rays = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u)], -1)
    c, s = math.cos(pose[2]), math.sin(pose[2])
    yaw = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    d = rays @ (yaw @ optical_to_base_rotation(MOUNT)).T  # odom direction per metre of depth
    o = yaw @ MOUNT.translation_m + np.array([pose[0], pose[1], 0.0])
    with np.errstate(divide='ignore', invalid='ignore'):
        best = np.where(d[..., 2] < 0, -o[2] / d[..., 2], np.inf)
        for box in BOXES:
            lo, hi = np.array(box[0::2]), np.array(box[1::2])
            t1, t2 = (lo - o) / d, (hi - o) / d
            near = np.nanmax(np.minimum(t1, t2), axis=-1)
            far = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = (far >= near) & (near > 0) & (near < best)
            best = np.where(hit, near, best)
    return np.where(np.isfinite(best), best, np.nan)


@pytest.fixture(scope='module')
def corridor():
    poses = np.array([[0.25 * i, 0.0, 0.0] for i in range(8)])
    depths = np.stack([_render(p) for p in poses])
    plan = np.array([[0.4 * i, -0.02 * i] for i in range(1, 9)])  # ahead, drifting right
    return depths, poses, plan


def _full_obstacles(depths, poses, plane):
    """Every obstacle point of the fused cloud (no subsampling): the ground truth."""
    cloud = fuse_local_cloud(depths, K, MOUNT, poses, max_depth_m=6.0)
    return obstacle_points(cloud, BODY, plane)


def test_risk_samples_collide_and_feasible_bins_are_clear(corridor):
    depths, poses, plan = corridor
    res = risk_trajectory_augmentation(depths, K, MOUNT, poses, plan, BODY, seed=4)
    normal, d = res.ground_plane
    assert math.degrees(math.acos(normal[2])) < 1.0 and abs(d) < 0.01  # the floor, z = 0
    full = _full_obstacles(depths, poses, res.ground_plane)
    assert 1 <= len(res.risk_samples) <= RiskAugmentConfig().max_risk_samples
    n_feasible = 0
    for risk in res.risk_samples:
        assert risk.waypoints.shape == (8, 2) and risk.distances.shape == (8,)
        assert risk.collides and risk.rotation_deg in BINS_DEG
        assert trajectory_collides(full, risk.waypoints, BODY)
        assert risk.distances.min() <= 0.0
        assert not risk.feasible[BINS_DEG == 0].any()  # itself, uncorrected, collides
        for b in BINS_DEG[risk.feasible]:
            assert not trajectory_collides(
                full, rotate_trajectory(risk.waypoints, b, origin=(0, 0)), BODY
            )
        n_feasible += int(risk.feasible.sum())
        # The candidate is the smoothed plan scaled by alpha about w0, then rotated.
        expect = rotate_trajectory(
            risk.alpha * smooth_trajectory(plan), risk.rotation_deg, origin=(0, 0)
        )
        np.testing.assert_allclose(risk.waypoints, expect, atol=1e-12)
    assert n_feasible > 0
    # Original plan: labels within one subsampling cell diagonal of the full-cloud labels.
    exact = waypoint_clearance(full, plan, BODY)
    np.testing.assert_allclose(
        res.original.distances, np.minimum(exact, 5.0), atol=0.02 * math.sqrt(2) + 1e-9
    )
    for b in BINS_DEG[res.original.feasible]:
        assert not trajectory_collides(full, rotate_trajectory(plan, b, origin=(0, 0)), BODY)
    # d_min is the body's clearance at w0 against the map, and s_d its ratio to ||w_H||.
    d0 = trajectory_clearance(res.obstacles_xy, [[0.0, 0.0, 0.0]], BODY)[0]
    assert res.d_min_m == pytest.approx(d0)
    assert res.s_d == pytest.approx(d0 / np.hypot(*plan[-1]))
    assert np.all((res.alphas >= 0.2) & (res.alphas <= 1.5))


def test_same_seed_same_labels_and_the_cap_holds(corridor):
    depths, poses, plan = corridor
    a = risk_trajectory_augmentation(depths, K, MOUNT, poses, plan, BODY, seed=1)
    b = risk_trajectory_augmentation(depths, K, MOUNT, poses, plan, BODY, seed=1)
    assert len(a.risk_samples) == len(b.risk_samples)
    for x, y in zip(a.samples(), b.samples(), strict=True):
        np.testing.assert_array_equal(x.waypoints, y.waypoints)
        np.testing.assert_array_equal(x.distances, y.distances)
        np.testing.assert_array_equal(x.feasible, y.feasible)
    other = risk_trajectory_augmentation(depths, K, MOUNT, poses, plan, BODY, seed=2)
    assert not np.array_equal(a.alphas, other.alphas)
    one = risk_trajectory_augmentation(
        depths, K, MOUNT, poses, plan, BODY, seed=1, cfg=RiskAugmentConfig(max_risk_samples=1)
    )
    assert len(one.risk_samples) == 1
    timings = {}
    risk_trajectory_augmentation(depths, K, MOUNT, poses, plan, BODY, seed=1, timings=timings)
    assert set(timings) == {
        'point_cloud',
        'ground_obstacles',
        'candidates',
        'collision_check',
        'labels',
    }


def test_bigger_body_gets_fewer_feasible_bins():
    # A 0.8 m wide wall straight ahead at x = 1.5 between side walls at y = +-1.5: the 2 m
    # straight plan hits it, and the wider body has fewer clear rotations to get past it.
    wall = np.c_[np.full(81, 1.5), np.linspace(-0.4, 0.4, 81)]
    sides = np.vstack([np.c_[np.linspace(-1, 4, 251), np.full(251, y)] for y in (-1.5, 1.5)])
    obstacles = np.vstack([wall, sides])
    plan = np.c_[np.linspace(0.25, 2.0, 8), np.zeros(8)]
    cfg = RiskAugmentConfig(num_scales=1, alpha_min=1.0, alpha_max=1.0, max_risk_samples=19)
    small, big = Embodiment(0.3, 0.2, 0.3, 0.02), Embodiment(0.3, 0.5, 0.3, 0.02)

    def feasible_bins(body):
        risk = [r for r in augment_sample(obstacles, plan, body, 0, cfg) if r.rotation_deg == 0]
        assert len(risk) == 1 and risk[0].collides
        return set(np.abs(BINS_DEG[risk[0].feasible]).tolist())

    # Past the wall the path needs 1.5 tan(b) > 0.4 + half-width (plus the body's reach when
    # turned), and its far end 2 sin(b) + reach < 1.5: b in 20..40 degrees for the 0.2 m body,
    # 30..35 for the 0.5 m one, on both sides.
    assert feasible_bins(small) == {20.0, 25.0, 30.0, 35.0, 40.0}
    assert feasible_bins(big) == {30.0, 35.0}


def test_feasible_clearance_drops_the_bins_that_only_graze():
    # The same wall: with a 0.1 m clearance required, the bins that pass it by less drop out
    # (the 0.2 m body keeps 25..35 of 20..40), and every bin kept clears it by >= 0.1 m.
    wall = np.c_[np.full(81, 1.5), np.linspace(-0.4, 0.4, 81)]
    sides = np.vstack([np.c_[np.linspace(-1, 4, 251), np.full(251, y)] for y in (-1.5, 1.5)])
    obstacles = np.vstack([wall, sides])
    plan = np.c_[np.linspace(0.25, 2.0, 8), np.zeros(8)]
    body = Embodiment(0.3, 0.2, 0.3, 0.02)

    def feasible(margin):
        cfg = RiskAugmentConfig(num_scales=1, alpha_min=1.0, alpha_max=1.0, max_risk_samples=19,
                                feasible_clearance_m=margin)  # fmt: skip
        risk = [r for r in augment_sample(obstacles, plan, body, 0, cfg) if r.rotation_deg == 0]
        return risk[0].feasible

    plain, strict = feasible(0.0), feasible(0.1)
    assert not np.any(strict & ~plain)
    assert 0 < strict.sum() < plain.sum()
    clearances = [
        label_trajectory(obstacles, rotate_trajectory(plan, b, origin=(0.0, 0.0)), body, 0,
                         RiskAugmentConfig(max_risk_samples=0)).original.distances.min()
        for b in BINS_DEG[strict]
    ]  # fmt: skip
    assert min(clearances) >= 0.1


def test_open_floor_gives_no_risk_and_clipped_distances():
    plan = np.c_[np.linspace(0.3, 2.4, 8), np.zeros(8)]
    res = label_trajectory(np.zeros((0, 2)), plan, BODY, rng=0)
    assert res.risk_samples == [] and not res.original.collides
    np.testing.assert_array_equal(res.original.distances, np.full(8, 5.0))
    assert res.original.feasible.all() and math.isinf(res.d_min_m)
    assert math.isinf(res.s_d) and np.all((res.alphas > 0.2) & (res.alphas <= 1.5))


def test_cloud_input_fits_the_ground_itself():
    rng = np.random.default_rng(0)
    floor = np.c_[rng.uniform(0, 4, (2000, 2)) - [0, 2], np.full(2000, 0.03)]
    post = np.c_[np.full(50, 1.5), np.full(50, 0.1), np.linspace(0.1, 0.3, 50)]
    plan = np.c_[np.linspace(0.3, 2.4, 8), np.zeros(8)]
    res = label_trajectory(np.vstack([floor, post]), plan, BODY, rng=0)
    assert res.ground_plane[1] == pytest.approx(-0.03, abs=1e-6)
    assert res.original.collides  # the post sits on the plan
    assert len(res.obstacles_xy) == 1


def test_smoothing_keeps_w0_and_the_shape_and_removes_jitter():
    line = np.c_[np.linspace(0.3, 2.4, 8), np.zeros(8)]
    np.testing.assert_allclose(smooth_trajectory(line), line, atol=1e-6)
    zigzag = line + np.c_[np.zeros(8), 0.04 * (-1.0) ** np.arange(8)]
    out = smooth_trajectory(zigzag, smoothing_m=0.05)
    assert np.abs(out[:, 1]).mean() < 0.5 * np.abs(zigzag[:, 1]).mean()
    # A plan with a repeated waypoint (the robot waits) is returned as it is.
    stop = np.vstack([line[:4], line[3:7]])
    np.testing.assert_array_equal(smooth_trajectory(stop), stop)


@pytest.mark.parametrize(
    ('kwargs', 'field'),
    [
        ({'num_scales': 0}, 'num_scales'),
        ({'alpha_min': 2.0}, 'alpha_max'),
        ({'max_risk_samples': -1}, 'max_risk_samples'),
        ({'obstacle_resolution_m': math.nan}, 'obstacle_resolution_m'),
        ({'feasible_clearance_m': -0.1}, 'feasible_clearance_m'),
    ],
)
def test_config_errors_name_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field):
        RiskAugmentConfig(**kwargs)


def test_bad_waypoints_are_rejected():
    with pytest.raises(ValueError, match='waypoints'):
        augment_sample(np.zeros((1, 2)), np.zeros((8, 3)), BODY, 0)
