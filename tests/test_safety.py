"""The depth guard: obstacle memory from depth frames and the sweep check of a command."""

import math

import numpy as np
import pytest

from ea_nav_core.control import ControlDecision, Level, State, guarded
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.pointcloud import CameraMount
from ea_nav_core.safety import DepthGuard, GuardConfig, arc_poses, motion_poses
from ea_nav_core.sim.camera import CameraConfig, intrinsics_matrix

TB4 = Embodiment.preset('turtlebot4')  # 0.342 x 0.339 m, P_max 0.015, H 0.351
K = intrinsics_matrix(CameraConfig(width=64, height=64))
# level camera 0.2 m up at the front edge: the optical axis is the base x axis
MOUNT = CameraMount(height_m=0.2, pitch_rad=0.0, x_m=TB4.length / 2)


def wall_depth(distance_ahead_m: float) -> np.ndarray:
    """Depth of a wall across the view ``distance_ahead_m`` in front of the body's centre
    (rays that would meet the floor first see it only below the wall's foot: kept simple, the
    whole image reads the wall's depth; the rows under the floor fall out of the height band)."""
    return np.full((64, 64), distance_ahead_m - MOUNT.x_m, np.float32)


def floor_depth() -> np.ndarray:
    """Nothing but floor: rays below the horizon meet z = 0, the others see nothing."""
    v = np.arange(64)[:, None] + np.zeros((1, 64))
    fy, cy = K[1, 1], K[1, 2]
    down = (v - cy) / fy  # optical y per unit depth; > 0 below the horizon
    with np.errstate(divide='ignore'):
        depth = np.where(down > 1e-3, MOUNT.height_m / down, np.nan)
    return depth.astype(np.float32)


def guard(**cfg) -> DepthGuard:
    return DepthGuard(TB4, K, MOUNT, GuardConfig(**cfg))


def test_arc_poses_straight_and_quarter_circle():
    straight = arc_poses(0.3, 0.0, 0.4, 0.1)
    assert np.allclose(straight[:, 0], [0.0, 0.1, 0.2, 0.3, 0.4])
    assert np.allclose(straight[:, 1:], 0.0)
    r = 0.5  # v / w
    quarter = arc_poses(0.5, 1.0, math.pi * r / 2, 0.01)
    assert quarter[-1] == pytest.approx([r, r, math.pi / 2], abs=1e-9)
    assert np.allclose(np.hypot(quarter[:, 0], quarter[:, 1] - r), r)  # on the circle
    back = arc_poses(-0.2, 0.0, 0.2, 0.1)
    assert back[-1, 0] == pytest.approx(-0.2)


def test_flat_floor_is_not_an_obstacle():
    g = guard()
    assert g.add_depth(floor_depth(), (0.0, 0.0, 0.0), 0.0) == 0
    result = g.check((0.31, 0.0), (0.0, 0.0, 0.0))
    assert not result.changed and result.cmd == (0.31, 0.0)


def test_forward_into_a_close_wall_is_slowed_or_stopped_and_turning_is_kept():
    g = guard()
    assert g.add_depth(wall_depth(0.45), (0.0, 0.0, 0.0), 0.0) > 0
    # the front edge is 0.279 m from the wall; at 0.31 m/s the stop needs ~0.11 m + margin
    far = g.check((0.05, 0.0), (0.0, 0.0, 0.0))
    assert not far.changed  # slow enough to stop in time
    fast = guard()
    fast.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)  # 0.129 m from the front edge
    result = fast.check((0.31, 0.5), (0.0, 0.0, 0.0))
    assert result.changed and result.cmd[0] < 0.31
    assert result.clearance_m >= GuardConfig().margin_m
    assert 'depth guard' in result.reason


def test_inside_the_margin_only_moves_that_back_off_pass():
    g = guard()
    g.add_depth(wall_depth(TB4.length / 2 + 0.02), (0.0, 0.0, 0.0), 0.0)  # 2 cm off the wall
    forward = g.check((0.1, 0.0), (0.0, 0.0, 0.0))
    # slower, or turning in place (the corners swing closer), gains nothing: stop
    assert forward.changed and forward.cmd == (0.0, 0.0)
    backward = g.check((-0.1, 0.0), (0.0, 0.0, 0.0))
    assert not backward.changed
    backs_off = guard(reverse_m_s=0.1)
    backs_off.add_depth(wall_depth(TB4.length / 2 + 0.02), (0.0, 0.0, 0.0), 0.0)
    assert backs_off.check((0.1, 0.0), (0.0, 0.0, 0.0)).cmd == (-0.1, 0.0)


def test_without_view_memory_points_are_remembered_out_of_view_and_forgotten_later():
    g = guard(view_memory=False, memory_s=1.0)
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    g.add_depth(floor_depth(), (0.0, 0.0, 0.0), 0.5)  # the wall is out of view now
    assert g.check((0.31, 0.0), (0.0, 0.0, 0.0)).changed  # still remembered
    # seen from a pose turned 90 deg left, the wall is on the right: its points move with odom
    side = g.points_base((0.0, 0.0, math.pi / 2))
    assert np.all(side[:, 1] < -0.1)
    g.add_depth(floor_depth(), (0.0, 0.0, 0.0), 1.6)  # the wall frame is older than 1 s now
    assert not g.check((0.31, 0.0), (0.0, 0.0, 0.0)).changed


def post_depth(distance_ahead_m: float) -> np.ndarray:
    """A post across the middle four columns ``distance_ahead_m`` ahead of the centre."""
    depth = np.full((64, 64), np.nan, np.float32)
    depth[:, 30:34] = distance_ahead_m - MOUNT.x_m
    return depth


def test_view_memory_keeps_a_cell_out_of_view_however_old():
    g = guard(memory_s=1.0)  # memory_s does not apply with view_memory
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    n = len(g.points_base((0.0, 0.0, 0.0)))
    g.add_depth(floor_depth(), (0.0, 0.0, math.pi), 100.0)  # turned away: the wall is behind
    assert len(g.points_base((0.0, 0.0, 0.0))) == n
    assert g.check((0.31, 0.0), (0.0, 0.0, 0.0)).changed


def test_view_memory_forgets_a_cell_the_camera_sees_through():
    g = guard()
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    assert g.check((0.31, 0.0), (0.0, 0.0, 0.0)).changed
    far = wall_depth(2.5)  # the wall at 0.3 m has gone; the rays reach a wall at 2.5 m
    g.add_depth(far, (0.0, 0.0, 0.0), 1.0)
    pts = g.points_base((0.0, 0.0, 0.0))
    assert len(pts) > 0 and pts[:, 0].min() > 2.0  # only the far wall is left
    assert not g.check((0.31, 0.0), (0.0, 0.0, 0.0)).changed
    # without view memory the gone wall stays for memory_s
    old = guard(view_memory=False)
    old.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    old.add_depth(far, (0.0, 0.0, 0.0), 1.0)
    assert old.points_base((0.0, 0.0, 0.0))[:, 0].min() < 0.4


def test_view_memory_keeps_cells_behind_something_nearer_or_without_a_return():
    g = guard()
    g.add_depth(wall_depth(1.0), (0.0, 0.0, 0.0), 0.0)
    n = len(g.points_base((0.0, 0.0, 0.0)))
    g.add_depth(np.full((64, 64), np.nan, np.float32), (0.0, 0.0, 0.0), 1.0)  # no return
    assert len(g.points_base((0.0, 0.0, 0.0))) == n
    g.add_depth(wall_depth(0.5), (0.0, 0.0, 0.0), 2.0)  # something in front hides the wall
    pts = g.points_base((0.0, 0.0, 0.0))
    assert np.sum(pts[:, 0] > 0.9) == n


def test_the_fallback_turns_on_to_the_side_it_turned_last_tick():
    g = guard()
    pose = (0.0, 0.0, 0.0)
    depth = post_depth(0.28)  # too close to drive at it, clear to turn either way
    push_right = ControlDecision((1.0, -0.1), State.DRIVING, Level.OK, 'driving to the goal')
    push_left = ControlDecision((1.0, 0.1), State.DRIVING, Level.OK, 'driving to the goal')
    assert g.apply(push_right, depth, pose, 0.0).cmd == (0.0, -0.75)
    assert g.apply(push_left, depth, pose, 0.1).cmd == (0.0, -0.75)  # not flipped to +0.95
    fresh = guard()
    assert fresh.apply(push_left, depth, pose, 0.0).cmd == (0.0, 0.75)  # the side of w
    spin = ControlDecision((0.0, 0.5), State.DRIVING, Level.OK, 'turning to the goal')
    assert g.apply(spin, depth, pose, 0.2).cmd == (0.0, 0.5)  # passed unchanged: side reset
    assert g.apply(push_left, depth, pose, 0.3).cmd == (0.0, 0.75)


def test_time_going_backwards_forgets_everything():
    g = guard()
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 5.0)
    g.add_depth(floor_depth(), (0.0, 0.0, 0.0), 1.0)
    assert len(g.points_base((0.0, 0.0, 0.0))) == 0


def test_a_new_body_forgets_the_points_of_the_old_one():
    g = guard()
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    g.set_embodiment(TB4)
    assert len(g.points_base((0.0, 0.0, 0.0))) > 0  # the same body keeps them
    g.set_embodiment(Embodiment(0.5, 0.4, 0.4, 0.02))
    assert len(g.points_base((0.0, 0.0, 0.0))) == 0


def test_guarded_decision_keeps_or_replaces_the_command():
    g = guard()
    g.add_depth(wall_depth(0.30), (0.0, 0.0, 0.0), 0.0)
    drive = ControlDecision((0.31, 0.0), State.DRIVING, Level.OK, 'driving to the goal')
    out = guarded(drive, g.check(drive.cmd, (0.0, 0.0, 0.0)))
    assert out.state == State.GUARDED and out.level == Level.WARN
    assert out.cmd[0] < 0.31 and 'was driving' in out.reason
    safe = guarded(drive, guard().check(drive.cmd, (0.0, 0.0, 0.0)))
    assert safe is drive


def test_config_rejects_bad_values():
    with pytest.raises(ValueError, match='margin_m'):
        GuardConfig(margin_m=-0.1)
    with pytest.raises(ValueError, match='decel_m_s2'):
        GuardConfig(decel_m_s2=0.0)
    with pytest.raises(ValueError, match='stride'):
        GuardConfig(stride=0)


# --- the node's wiring (no DDS: what the control tick calls) -------------------------------------
def _node_settings(**changes):
    from ea_nav_ros.params import default_settings

    return default_settings('turtlebot4', **changes)


def _pair(depth, stamp_ns=0):
    from ea_nav_ros.sync import Frame, FramePair

    rgb = np.zeros(depth.shape + (3,), np.uint8)
    return FramePair(Frame(stamp_ns, stamp_ns, rgb), Frame(stamp_ns, stamp_ns, depth))


def test_node_guard_stops_a_drive_into_a_wall_and_waits_for_camera_info():
    from ea_nav_ros.guard_wiring import NodeGuard

    settings = _node_settings()
    assert settings.depth_guard and settings.depth_guard_margin == pytest.approx(0.05)
    node_guard = NodeGuard()
    mount = node_guard.mount_for(settings, None, None)  # the profile's, over the front edge
    assert mount.x_m == pytest.approx(settings.embodiment.length / 2)
    assert mount.height_m == pytest.approx(0.33)
    drive = ControlDecision((0.31, 0.0), State.DRIVING, Level.OK, 'driving to the goal')
    wall = np.full((128, 128), 0.12, np.float32)  # 12 cm in front of the camera
    pose = (0.0, 0.0, 0.0)
    out, line = node_guard.apply(drive, _pair(wall), pose, settings, None, None, mount)
    assert out is drive and 'camera_info' in line  # no intrinsics yet: off, said once
    out, line = node_guard.apply(drive, _pair(wall), pose, settings, None, None, mount)
    assert out is drive and line is None
    # camera_info at 64 x 64 for a 128 x 128 depth image: K is scaled to the depth image
    out, _ = node_guard.apply(drive, _pair(wall), pose, settings, K, (64, 64), mount)
    assert out.state == State.GUARDED and out.cmd[0] < 0.31
    off = _node_settings(depth_guard=False)
    out, _ = node_guard.apply(drive, _pair(wall, 10**8), pose, off, K, (64, 64), mount)
    assert out is drive


def test_node_guard_places_the_frame_at_its_own_pose_and_checks_from_the_latest():
    from ea_nav_ros.guard_wiring import NodeGuard

    settings = _node_settings()
    node_guard = NodeGuard()
    mount = node_guard.mount_for(settings, None, None)
    drive = ControlDecision((0.31, 0.0), State.DRIVING, Level.OK, 'driving to the goal')
    wall = np.full((64, 64), 0.12, np.float32)  # 12 cm in front of the camera
    # the frame was taken facing +y; the latest odometry already faces +x: the wall is to the
    # left of the body now, so driving on is safe
    seen_left = (0.0, 0.0, math.pi / 2)
    out, _ = node_guard.apply(
        drive, _pair(wall), (0.0, 0.0, 0.0), settings, K, (64, 64), mount, seen_left, 0
    )
    assert out is drive
    # placed at the latest pose instead (no frame pose), the same frame stops the drive
    out, _ = NodeGuard().apply(drive, _pair(wall), (0.0, 0.0, 0.0), settings, K, (64, 64), mount)
    assert out.state == State.GUARDED


def test_motion_poses_start_from_the_present_velocity_and_brake_to_rest():
    cfg = GuardConfig(decel_m_s2=1.0, angular_decel_rad_s2=3.0)
    # from rest, a left turn held 0.3 s: 0.9 rad/s reached, 0.135 rad, then 0.135 rad braking
    turn = motion_poses(0.0, 0.0, 0.0, 1.0, 0.3, cfg)
    assert turn[-1, 2] == pytest.approx(0.27, abs=0.02)
    assert np.allclose(turn[:, :2], 0.0)
    # turning right at 1.9 rad/s and sent a left turn: it first keeps turning right while it
    # decelerates (1.9^2 / 6 = 0.60 rad), which the at-rest sweep never saw
    reversal = motion_poses(0.0, -1.9, 0.0, 0.95, 0.3, cfg)
    assert reversal[:, 2].min() == pytest.approx(-0.60, abs=0.03)
    # driving at 0.3 m/s, sent 0.3: 0.2 s at speed + 0.045 m braking + the margin ahead
    drive = motion_poses(0.3, 0.0, 0.3, 0.0, 0.2, cfg)
    assert drive[-1, 0] == pytest.approx(0.06 + 0.045 + cfg.margin_m, abs=0.01)
    assert np.all(np.diff(drive[:, 0]) > 0)


def test_a_turn_reversal_is_checked_with_the_turn_the_body_is_still_in():
    # obstacle points in the right half of the view 0.25 m ahead of the centre (8 cm off the
    # front edge): a left turn swings the right front corner into them, a right turn does not
    def right_half_wall():
        depth = np.full((64, 64), np.nan, np.float32)
        depth[:, 32:] = 0.25 - MOUNT.x_m
        return depth

    g = guard()
    g.add_depth(right_half_wall(), (0.0, 0.0, 0.0), 0.0)
    assert not g.check((0.0, -0.95), (0.0, 0.0, 0.0)).changed  # from rest: safe
    g.velocity = (0.0, 1.9)  # but the body is turning left fast: it keeps turning left first
    result = g.check((0.0, -0.95), (0.0, 0.0, 0.0))
    assert result.changed and result.cmd == (0.0, 0.0)
    at_rest = guard(track_velocity=False)  # the guard before velocity tracking misses it
    at_rest.add_depth(right_half_wall(), (0.0, 0.0, 0.0), 0.0)
    at_rest.velocity = (0.0, 1.9)
    assert not at_rest.check((0.0, -0.95), (0.0, 0.0, 0.0)).changed


def test_velocity_estimate_follows_the_sent_commands_within_the_limits():
    g = guard(decel_m_s2=1.0, angular_decel_rad_s2=3.0)
    drive = ControlDecision((0.3, 1.0), State.DRIVING, Level.OK, 'driving to the goal')
    g.apply(drive, None, (0.0, 0.0, 0.0), 10.0)
    assert g.velocity == (0.0, 0.0)  # nothing sent before
    g.apply(drive, None, (0.0, 0.0, 0.0), 10.1)
    assert g.velocity == pytest.approx((0.1, 0.3))
    g.apply(drive, None, (0.0, 0.0, 0.0), 11.0)
    assert g.velocity == pytest.approx((0.3, 1.0))
    g.apply(drive, None, (0.0, 0.0, 0.0), 5.0)  # time went backwards: at rest again
    assert g.velocity == (0.0, 0.0)


def test_a_frame_is_placed_at_the_pose_it_was_taken_at_and_velocity_runs_on_now():
    g = guard()
    idle = ControlDecision((0.0, 0.0), State.DRIVING, Level.OK, 'at the goal')
    # the frame was taken facing +y (yaw pi/2) though the latest odometry already faces +x
    g.apply(idle, wall_depth(0.60), (0.0, 0.0, 0.0), 1.0, frame_pose=(0.0, 0.0, math.pi / 2))
    pts = g.points_base((0.0, 0.0, 0.0))
    assert len(pts) > 0 and np.all(pts[:, 1] > 0.55) and np.all(np.abs(pts[:, 0]) < 0.45)
    drive = ControlDecision((0.3, 0.0), State.DRIVING, Level.OK, 'driving to the goal')
    g.apply(drive, None, (0.0, 0.0, 0.0), 1.0, now_s=2.0)
    g.apply(drive, None, (0.0, 0.0, 0.0), 1.0, now_s=2.1)  # same depth stamp, 0.1 s later
    assert g.velocity == pytest.approx((0.1, 0.0))
