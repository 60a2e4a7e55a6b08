"""The depth guard's memory on a recorded bag: each depth frame placed at the odometry pose of its
own stamp lands on the true geometry; placed at the newer pose a node tick would hold, it does
not (``ea_nav_core.pose_history``; the node: ``ea_nav_ros.guard_wiring``).

``bags/sim_turtlebot4_gap``: 8 s of the simulator's gap world, seed 0, a TurtleBot 4 driven by
the expert through the gap; depth 15 Hz with D435-like noise, odometry 20 Hz (odom = the world
frame: the simulator has no drift), so the world's boxes are the truth to measure against.
"""

from pathlib import Path

import numpy as np
import pytest

from ea_nav_core.data.exact_labels import box_outline_points, relevant_box_rows
from ea_nav_core.embodiment import robot_profile
from ea_nav_core.evaluate.closed_loop import camera_mount
from ea_nav_core.pose_history import PoseHistory
from ea_nav_core.safety import DepthGuard, guard_config
from ea_nav_core.sim import make_world
from msg_adapters.bag_reader import open_bag
from msg_adapters.camera_info import camera_info_to_intrinsics
from msg_adapters.images import image_to_depth
from msg_adapters.poses import odometry_to_pose2d
from msg_adapters.stamps import stamp_to_ns

BAG = Path(__file__).resolve().parents[1] / 'bags' / 'sim_turtlebot4_gap'
TOPICS = ('odom', 'camera/depth/image_rect_raw', 'camera/color/camera_info')


@pytest.fixture(scope='module')
def recording():
    odom, depth, info = PoseHistory(horizon_s=1e6), [], None
    with open_bag(BAG, TOPICS) as bag:
        for topic, _, msg in bag:
            topic = topic.lstrip('/')
            if topic == 'odom':
                odom.add(stamp_to_ns(msg.header.stamp), odometry_to_pose2d(msg))
            elif topic == 'camera/depth/image_rect_raw':
                depth.append((stamp_to_ns(msg.header.stamp), image_to_depth(msg)))
            elif info is None:
                info = camera_info_to_intrinsics(msg)
    return odom, depth, info


def _memory_error_m(recording, lag_ms: float) -> np.ndarray:
    """Distance [m] of every remembered point to the nearest true box edge after the whole bag,
    each frame placed at the odometry pose ``lag_ms`` after its stamp."""
    odom, depth, K = recording
    profile = robot_profile('turtlebot4')
    guard = DepthGuard(profile.embodiment, K, camera_mount(profile), guard_config(profile))
    for stamp_ns, depth_m in depth:
        pose = odom.at(stamp_ns + int(lag_ms * 1e6), tolerance_ns=100_000_000)
        if pose is not None:
            guard.add_depth(depth_m, pose, stamp_ns * 1e-9)
    rows = relevant_box_rows(make_world('gap', 0).obstacle_array(), profile.embodiment)
    outline = box_outline_points(rows, spacing_m=0.005)
    pts = guard.points_base((0.0, 0.0, 0.0))  # at the odom origin: odom coordinates
    assert len(pts) > 50  # the gap's walls were seen
    return np.min(np.linalg.norm(pts[:, None, :] - outline[None, :, :], axis=2), axis=1)


def test_frames_at_their_own_stamps_pose_land_on_the_true_geometry(recording):
    err = _memory_error_m(recording, 0.0)
    assert np.percentile(err, 95) < 0.015 and err.max() < 0.03  # measured: 7 mm, 10 mm


def test_frames_at_a_later_pose_are_off_by_more_than_the_margin_allows(recording):
    # a node tick 67 ms after the frame (15 Hz depth) holds a newer pose: p95 ~4 cm, against a
    # 0.5 m gap that leaves the TurtleBot 4 8 cm a side
    err = _memory_error_m(recording, 67.0)
    assert np.percentile(err, 95) > 0.025
