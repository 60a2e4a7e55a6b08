"""SimRig (the sim bridge's and the recorder's simulator core): sensor schedule, collisions,
arrival and message building, without DDS."""

from __future__ import annotations

import math

import numpy as np
import pytest

from ea_nav_core.sim import Box, World
from ea_nav_ros.sim_rig import RigConfig, SimRig, robot_with_body, sensor_messages
from msg_adapters import (
    camera_info_to_intrinsics,
    image_to_depth,
    image_to_rgb,
    odometry_to_pose2d,
    topics,
)
from msg_adapters.bags import jazzy_typestore


def _corridor_world(box_front_x_m: float = 1.0) -> World:
    """Start at the origin facing +x; a 1 m tall box whose near face is at x = box_front_x_m."""
    box = Box((box_front_x_m + 0.2, 0.0, 0.5), (0.2, 1.0, 0.5))
    return World('custom', 0, (box,), (0.0, 0.0, 0.0), (3.0, 0.0), (-2.0, 3.0, -2.0, 2.0))


def test_schedule_has_exact_stamps_at_both_rates():
    rig = SimRig(
        RigConfig(
            world='easy', camera_rate_hz=15, odom_rate_hz=20, image_width=16, image_height=12
        )
    )
    assert rig.base_rate_hz == 60  # lcm(15, 20)
    camera, odom = [0], [0]
    for _ in range(120):  # 2 s of sim time
        event = rig.advance()
        if event is None:
            continue
        if event.rgb is not None:
            camera.append(event.stamp_ns)
        if event.odom is not None:
            odom.append(event.stamp_ns)
    assert rig.now_ns == 2_000_000_000
    assert camera == [k * 1_000_000_000 // 15 for k in range(31)]  # 0, 66.67 ms, ... 2 s
    assert odom == [k * 50_000_000 for k in range(41)]


def test_rates_whose_physics_step_is_too_fine_are_refused_with_their_names():
    with pytest.raises(ValueError, match='camera_rate_hz 29 and odom_rate_hz 50'):
        RigConfig(camera_rate_hz=29, odom_rate_hz=50)  # lcm 1450 Hz
    with pytest.raises(ValueError, match='odom_rate_hz'):
        RigConfig(odom_rate_hz=0)


def test_driving_into_a_box_collides_at_its_face_and_stops():
    # TurtleBot 4: length 0.342 m, so the front touches the face at x = 1.0 when the centre is
    # at 1.0 - 0.171 = 0.829 m. At 0.31 m/s and 30 Hz one step moves 0.0103 m.
    rig = SimRig(
        RigConfig(
            robot='turtlebot4', camera_rate_hz=15, odom_rate_hz=30, image_width=8, image_height=8
        ),
        world=_corridor_world(1.0),
    )
    rig.set_command(0.31, 0.0)
    for _ in range(30 * 6):  # 6 s: far enough to reach the box (0.83 m at <= 0.31 m/s)
        rig.advance()
    x, y, _ = rig.sim.pose
    assert rig.collision_events == 1  # one contact (pushing on), many rejected steps
    assert rig.collisions > 10
    assert 0.829 - 0.0104 - 1e-6 <= x <= 0.829 + 1e-6
    assert abs(y) < 1e-9
    # the first contact is one full step short of the face; pushing creeps up to it
    assert 0.829 - 0.0104 - 1e-6 <= rig.collision_points[0][0] <= x
    assert rig.arrival_ns is None


def test_arrival_is_reported_once_at_the_goal():
    world = World('custom', 0, (), (0.0, 0.0, 0.0), (1.0, 0.0), (-2.0, 3.0, -2.0, 2.0))
    rig = SimRig(
        RigConfig(robot='go2', goal_tolerance_m=0.25, image_width=8, image_height=8), world=world
    )
    rig.set_command(0.5, 0.0)
    while rig.arrival_ns is None and rig.now_ns < 5_000_000_000:
        rig.advance()
    # arrival when the centre is within 0.25 m of x = 1.0, i.e. x >= 0.75 m
    assert rig.arrival_ns is not None
    assert 0.75 <= rig.sim.pose[0] < 0.75 + 0.5 / 30 + 1e-9
    assert rig.path_length_m == pytest.approx(rig.sim.pose[0], abs=1e-9)


def test_body_scale_and_camera_mount():
    big = robot_with_body('turtlebot4', 2.0)
    assert big.embodiment.length == pytest.approx(0.684)
    assert big.embodiment.width == pytest.approx(0.678)
    assert big.embodiment.height == pytest.approx(0.351)
    assert robot_with_body('turtlebot4', 1.0).name == 'turtlebot4'


@pytest.mark.parametrize('types', ['rclpy', 'rosbags'])
def test_sensor_messages_decode_back_to_what_was_rendered(types):
    store = None if types == 'rclpy' else jazzy_typestore()
    rig = SimRig(RigConfig(world='gap', seed=1, image_width=40, image_height=30))
    event = rig.initial_event()
    messages = dict(sensor_messages(rig, event, store))
    assert set(messages) == {
        topics.TOPIC_RGB,
        topics.TOPIC_DEPTH,
        topics.TOPIC_CAMERA_INFO,
        topics.TOPIC_ODOM,
    }
    rgb = image_to_rgb(messages[topics.TOPIC_RGB])
    assert rgb.shape == (30, 40, 3) and np.array_equal(rgb, event.rgb)
    depth = image_to_depth(messages[topics.TOPIC_DEPTH])
    valid = np.isfinite(event.depth_m)
    assert np.array_equal(np.isfinite(depth), valid)
    assert np.max(np.abs(depth[valid] - event.depth_m[valid])) <= 0.0005 + 1e-6  # 1 mm steps
    assert messages[topics.TOPIC_DEPTH].encoding == '16UC1'
    assert np.allclose(
        camera_info_to_intrinsics(messages[topics.TOPIC_CAMERA_INFO]), rig.intrinsics
    )
    odom = messages[topics.TOPIC_ODOM]
    assert odom.header.frame_id == 'odom' and odom.child_frame_id == 'base_link'
    x, y, yaw = odometry_to_pose2d(odom)
    sx, sy, syaw = rig.world.start
    assert (x, y) == pytest.approx((sx, sy)) and math.isclose(yaw, syaw, abs_tol=1e-9)
