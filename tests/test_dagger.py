"""DAgger pieces: the reusable planner, the expert's plan from any state, DAgger episodes and
records, the exact-geometry stage 2 labels, the turn-weighted BC loss, scaled robot bodies."""

import dataclasses
import math

import numpy as np
import pytest
import torch
from policy_doubles import ForwardPolicy

from ea_nav_core.data.exact_labels import box_outline_points, exact_frame_labels
from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.samples import SampleTiming, build_sample
from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment
from ea_nav_core.model.losses import action_loss
from ea_nav_core.sim.catalogue import SCALED_ROBOT, SCALED_ROBOT_RANGE, sample_body
from ea_nav_core.sim.episodes import episode_spec
from ea_nav_core.sim.expert import PathPlanner, expert_plan, plan_path
from ea_nav_core.sim.worlds import Box, World, make_world

TIMING = SampleTiming.from_intervals(4, 8, 0.2, 0.2, 0.1)
TB4 = ROBOT_PROFILES['turtlebot4']


def _record(n=20, obstacles=None, label_poses=None, body=(0.4, 0.3, 0.35, 0.015)):
    """Straight along +x at 0.5 m/s, 0.1 s per step (0.05 m per step)."""
    x = 0.05 * np.arange(n)
    pose = np.stack([x, np.zeros(n), np.zeros(n)], 1).astype(np.float32)
    return EpisodeRecord(
        rgb=np.zeros((n, 64, 64, 3), np.uint8),
        depth=np.ones((n, 64, 64), np.float16),
        pose=pose,
        action=np.tile([0.5, 0.0], (n, 1)).astype(np.float32),
        embodiment=np.array(body, np.float32),
        intrinsics=np.eye(3),
        camera_height_m=0.3,
        camera_pitch_rad=0.0,
        dt_s=0.1,
        goal_odom=np.array([10.0, 0.0]),
        source='line',
        obstacles=obstacles,
        label_poses=label_poses,
    )


def test_planner_reused_from_a_second_start_matches_a_fresh_plan():
    world = make_world('indoor', 3)
    planner = PathPlanner(world, TB4.embodiment)
    first = planner.path_from(world.start[:2])
    assert first is not None
    mid = first[len(first) // 2]
    again = planner.path_from(mid)
    fresh = plan_path(world, TB4.embodiment, mid, world.goal)
    assert again is not None and fresh is not None
    assert again.shape == fresh.shape and np.allclose(again, fresh)


def test_planner_has_no_path_out_of_a_closed_box():
    walls = [
        Box((0.0, 1.0, 0.5), (1.2, 0.1, 0.5)),
        Box((0.0, -1.0, 0.5), (1.2, 0.1, 0.5)),
        Box((1.0, 0.0, 0.5), (0.1, 1.2, 0.5)),
        Box((-1.0, 0.0, 0.5), (0.1, 1.2, 0.5)),
    ]
    world = World('easy', 0, tuple(walls), (0.0, 0.0, 0.0), (3.0, 0.0), (-4, 4, -4, 4))
    assert PathPlanner(world, TB4.embodiment).path_from((0.0, 0.0)) is None


def test_expert_plan_from_a_state_heads_for_the_goal_within_limits():
    world = World('easy', 0, (), (0.0, 0.0, 0.0), (4.0, 0.0), (-5, 5, -5, 5))
    planner = PathPlanner(world, TB4.embodiment)
    poses, first = expert_plan(planner, TB4, (0.0, 0.0, math.pi / 2), 0.0, 0.0, 16, 0.1)
    # facing 90 deg off the goal: the expert first turns in place, clockwise, without driving
    assert first[0] == pytest.approx(0.0) and first[1] < 0
    assert poses.shape == (16, 3)
    assert poses[-1, 2] < math.pi / 2  # turned towards the goal
    steps = np.hypot(*np.diff(np.vstack([[0, 0, 0], poses])[:, :2], axis=0).T)
    assert np.all(steps <= TB4.max_linear_speed * 0.1 + 1e-9)


def test_dagger_sample_takes_the_expert_label_and_the_true_goal():
    labels = np.zeros((20, 8, 3), np.float32)
    labels[:, :, 1] = 0.1 * np.arange(1, 9)  # the expert would go left, not straight on
    labels[:, :, 0] = np.arange(20)[:, None] * 0.05  # ... from each recorded x
    rec = _record(label_poses=labels)
    s = build_sample(rec, 4, TIMING, np.random.default_rng(0), hindsight_prob=1.0)
    assert np.allclose(s['traj'][:, 0], 0.0, atol=1e-6)
    assert np.allclose(s['traj'][:, 1], 0.1 * np.arange(1, 9), atol=1e-6)
    assert np.allclose(s['goal'], [10.0 - 0.2, 0.0], atol=1e-6)  # own goal despite hindsight
    assert s['hindsight'] == 0.0


def test_record_rejects_label_poses_of_the_wrong_shape():
    with pytest.raises(ValueError, match='label_poses'):
        _record(label_poses=np.zeros((19, 8, 3), np.float32))


def test_exact_labels_by_hand_one_wall_ahead():
    # wall face at x = 1.4 m across the way; body 0.4 m long: front edge at waypoint x + 0.2
    wall = np.array([[1.5, 0.0, 0.5, 0.1, 1.0, 0.5, 0.0, 0.0]], np.float32)
    rec = _record(obstacles=wall)
    res = exact_frame_labels(rec, 0, TIMING, 0, max_risk=4)
    x = 0.1 * np.arange(1, 9)  # the recorded plan from t = 0: 0.1 .. 0.8 m
    assert np.allclose(res.original.waypoints[:, 0], x, atol=1e-5)
    assert np.allclose(res.original.distances, 1.4 - 0.2 - x, atol=1e-3)
    # a low box (top 0.01 m, below P_max 0.015 m) is stepped over: nothing to hit
    kerb = np.array([[0.5, 0.0, 0.005, 0.1, 1.0, 0.005, 0.0, 0.0]], np.float32)
    far = exact_frame_labels(_record(obstacles=kerb), 0, TIMING, 0, max_risk=4)
    assert np.all(far.original.distances > 3.0)


def test_box_outline_points_lie_on_the_rotated_outline():
    row = np.array([[1.0, 2.0, 0.5, 0.5, 0.25, 0.5, math.pi / 2, 0]])
    pts = box_outline_points(row, 0.02) - (1.0, 2.0)
    # rotated 90 deg: half sizes 0.25 along x, 0.5 along y
    q = np.maximum(np.abs(pts[:, 0]) - 0.25, np.abs(pts[:, 1]) - 0.5)
    assert np.allclose(q, 0.0, atol=1e-9)
    assert len(pts) >= 2 * (1.0 + 0.5) / 0.02


def test_turn_weights_scale_only_the_heading_term():
    pred = torch.zeros(1, 1, 3)
    target = torch.tensor([[[0.3, 0.0, 0.2]]])
    plain = action_loss(pred, target)
    weighted = action_loss(pred, target, (1.0, 1.0, 10.0))
    assert plain == pytest.approx((0.09 + 0.04) / 3)
    assert weighted == pytest.approx((0.09 + 0.4) / 3)


def test_scaled_robots_keep_height_and_camera_and_scale_the_footprint():
    rng = np.random.default_rng(0)
    lo, hi = SCALED_ROBOT_RANGE
    for _ in range(50):
        p = sample_body(SCALED_ROBOT, rng)
        assert p.name == SCALED_ROBOT
        e = p.embodiment
        assert e.height < 0.5 and p.camera_height < 0.4  # a robot's low camera
        bases = [ROBOT_PROFILES[n].embodiment for n in ROBOT_PROFILES]
        ok = [
            lo * 0.94 <= e.length / b.length <= hi * 1.06
            and lo * 0.94 <= e.width / b.width <= hi * 1.06
            for b in bases
        ]
        assert any(ok)


def test_dagger_episode_with_the_expert_driving_follows_its_own_labels():
    from ea_nav_core.policy import Policy
    from ea_nav_core.train.dagger import dagger_episode

    policy = Policy.load('ea_nav_core/checkpoints/ea_nav_tiny.safetensors')
    spec = episode_spec(3, 0, ('easy',), ('turtlebot4',))
    spec = dataclasses.replace(spec, body=TB4)
    data = dagger_episode(policy, spec, beta=1.0, image_size=32, seed=0)
    n = len(data['pose'])
    assert n > 30 and data['label_poses'].shape == (n, 8, 3)
    assert data['rgb'].shape == (n, 32, 32, 3)
    # beta = 1: the expert drives, so its plan from t predicts where the body is at t + 2
    err = np.hypot(*(data['label_poses'][: n - 2, 0, :2] - data['pose'][2:, :2]).T)
    assert np.median(err) < 0.02
    assert bool(data['success'])
    # the same per-episode fields as an expert episode of the same spec (one metadata builder)
    from ea_nav_core.sim.camera import CameraConfig
    from ea_nav_core.sim.episodes import episode_metadata, spec_world

    meta = episode_metadata(spec_world(spec), spec, CameraConfig(32, 32), 0.1)
    assert set(meta) <= set(data)
    np.testing.assert_allclose(data['limits'], meta['limits'])
    np.testing.assert_array_equal(data['obstacles'], meta['obstacles'])


def test_episode_spec_random_heading_only_when_asked():
    plain = episode_spec(0, 1, ('easy',), ('turtlebot4',))
    assert plain.start_yaw_rad is None
    turned = [episode_spec(0, i, ('easy',), ('go2',), random_heading_prob=1.0) for i in range(5)]
    assert all(-math.pi <= s.start_yaw_rad < math.pi for s in turned)
    assert len({round(s.start_yaw_rad, 6) for s in turned}) == 5


def test_episode_spec_pairs_draw_kind_and_body_together():
    pairs = (('curb', 'go2'), ('gap', 'turtlebot4'))
    specs = [episode_spec(0, i, ('easy',), ('person',), pairs=pairs) for i in range(24)]
    drawn = {(s.kind, s.body.name) for s in specs}
    assert drawn == set(pairs)  # never easy or a person, never curb with a TurtleBot 4
    # without pairs the same call draws from kinds x categories as before
    assert episode_spec(0, 3, ('easy',), ('person',)).kind == 'easy'


def test_embodiment_of_records_is_used_for_exact_labels():
    wall = np.array([[1.5, 0.0, 0.5, 0.1, 1.0, 0.5, 0.0, 0.0]], np.float32)
    rec = _record(obstacles=wall)
    long_body = Embodiment(0.8, 0.3, 0.35, 0.015)
    res = exact_frame_labels(rec, 0, TIMING, 0, max_risk=0, embodiment=long_body)
    assert np.allclose(res.original.distances, 1.4 - 0.4 - 0.1 * np.arange(1, 9), atol=1e-3)


def test_planner_finds_a_way_out_for_a_long_body_beside_a_wall_only_with_a_free_start():
    # a 0.8 m long body whose centre is 0.23 m from a wall's face, the goal straight away from
    # the wall: the path's first poses (headed along the path) reach into the wall, and
    # blocking the cells around them walls the start in; exempting them leaves the way out
    wall = Box((0.0, 0.5, 0.5), (4.0, 0.05, 0.5))  # face at y = 0.45
    world = World('easy', 0, (wall,), (0.0, 0.22, 0.0), (0.0, -3.0), (-5, 5, -5, 5))
    body = Embodiment(0.8, 0.3, 0.35, 0.015)
    assert PathPlanner(world, body).path_from((0.0, 0.22)) is None
    path = PathPlanner(world, body).path_from((0.0, 0.22), free_start_m=0.45)
    assert path is not None and path[-1, 1] == pytest.approx(-3.0)
    # the exemption is only near the start: the rest of the path clears the wall
    far = np.hypot(*(path - path[0]).T) > 0.45
    assert np.all(path[far, 1] < 0.45 - 0.4)


def _wall_ahead_world():
    wall = Box((1.5, 0.0, 0.5), (0.1, 2.0, 0.5))
    return World('easy', 0, (wall,), (0.0, 0.0, 0.0), (4.0, 0.0), (-5, 5, -5, 5))


def test_dagger_rollout_through_the_depth_guard_stops_short_of_a_wall_it_drives_at():
    # a plan that always drives straight at a wall: without the guard the rollout collides;
    # through the node's depth guard it does not, and every state the guard held the body in
    # is labelled by the expert (the way round the wall)
    from ea_nav_core.policy import Policy
    from ea_nav_core.train.dagger import dagger_episode

    cfg = Policy.load('ea_nav_core/checkpoints/ea_nav_tiny.safetensors').cfg
    spec = dataclasses.replace(episode_spec(3, 0, ('easy',), ('turtlebot4',)), body=TB4)
    world = _wall_ahead_world()
    plain = dagger_episode(ForwardPolicy(cfg=cfg), spec, 0.0, 32, 0, world=world)
    assert bool(plain['collided']) and not bool(plain['guard'])
    guarded = dagger_episode(ForwardPolicy(cfg=cfg), spec, 0.0, 32, 0, guard=True, world=world)
    assert not bool(guarded['collided']) and bool(guarded['guard'])
    n = len(guarded['pose'])
    assert n > len(plain['pose'])  # held, not ended: the states in front of the wall are there
    assert guarded['label_poses'].shape == (n, 8, 3)
    near = guarded['pose'][:, 0] > 1.5 - 0.05 - TB4.embodiment.length / 2 - 0.4
    assert near.sum() > 10
    # there the expert's plan leaves sideways, round the wall's end, not on at the wall (the
    # plan's end 0.8 s on: ~0.1 m to the side, no nearer the wall; the driven plan: 0.3 m on)
    lateral = np.abs(guarded['label_poses'][near, -1, 1] - guarded['pose'][near, 1])
    onward = guarded['label_poses'][near, -1, 0] - guarded['pose'][near, 0]
    assert np.median(lateral) > 0.05 and np.median(onward) < 0.02


def test_dagger_rollout_with_the_look_around_turns_in_place_first_and_labels_those_states():
    # start_scan: the rollout starts as the node does, turning in place through a full circle
    # before the plan drives (a plan at a third of the speed limit scores under the accept
    # score); without it the same policy drives off at once. Every scan tick is a recorded
    # state with the expert's label
    from ea_nav_core.policy import Policy
    from ea_nav_core.train.dagger import dagger_episode

    cfg = Policy.load('ea_nav_core/checkpoints/ea_nav_tiny.safetensors').cfg
    spec = dataclasses.replace(episode_spec(3, 0, ('easy',), ('turtlebot4',)), body=TB4)
    world = World('easy', 0, (), (0.0, 0.0, 0.0), (2.0, 0.0), (-5, 5, -5, 5))
    plain = dagger_episode(ForwardPolicy(0.1, cfg=cfg), spec, 0.0, 32, 0, world=world)
    scanned = dagger_episode(ForwardPolicy(0.1, cfg=cfg), spec, 0.0, 32, 0, world=world,
                             start_scan=True)  # fmt: skip
    assert bool(scanned['start_scan']) and not bool(plain['start_scan'])

    def turning_in_place(ep):
        v, w = ep['action'][:, 0], ep['action'][:, 1]
        return (np.abs(v) < 1e-6) & (np.abs(w) > 0.1)

    assert turning_in_place(plain).sum() == 0
    spin = turning_in_place(scanned)
    assert spin.sum() > 20
    yaw = np.unwrap(scanned['pose'][:, 2])
    assert np.ptp(yaw[: np.flatnonzero(spin)[-1] + 1]) > 1.5 * math.pi
    assert not bool(scanned['collided']) and bool(plain['success'])
    assert len(scanned['pose']) > spin.sum()  # it drove on after the scan
    assert scanned['label_poses'].shape == (len(scanned['pose']), 8, 3)
