"""ea_nav_core.bagtools.synthetic: analytic RGB-D rendering (hand-worked depths) and the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from ea_nav_core.bagtools.synthetic import Camera, Scene, main, render_rgbd
from msg_adapters.bags import open_bag


def test_depth_matches_hand_worked_geometry():
    camera, scene = Camera(), Scene()  # 160x120, fx = fy = 120, cx = 79.5, cy = 59.5
    rgb, depth_mm = render_rgbd(0.0, 0.0, 0.0, camera, scene)
    assert rgb.shape == (120, 160, 3) and rgb.dtype == np.uint8
    assert depth_mm.shape == (120, 160) and depth_mm.dtype == np.uint16
    # centre: box front face x = 3.0 m, camera at x = 0.1 m -> 2.9 m
    assert depth_mm[60, 80] == 2900
    # bottom row: ray drops 59.5 / 120 per metre from 0.3 m height -> 0.3 * 120 / 59.5 m
    assert depth_mm[119, 80] == round(1000 * 0.3 * 120 / 59.5)
    # top row looks over the 1.2 m walls into the sky: no return
    assert depth_mm[0, 80] == 0
    # column 0 at the camera's height hits the left wall y = +1 m: dy = 79.5 / 120 per metre
    assert depth_mm[59, 0] == round(1000 * 1.0 * 120 / 79.5)
    # driving 0.5 m forward brings the box 0.5 m closer
    _, nearer = render_rgbd(0.5, 0.0, 0.0, camera, scene)
    assert nearer[60, 80] == 2400
    # turning left by 90 degrees faces the left wall 1 m away
    _, turned = render_rgbd(0.0, 0.0, np.pi / 2, camera, scene)
    assert turned[59, 80] == pytest.approx(900, abs=1)  # camera 0.1 m ahead of base -> 0.9 m


def test_cli_writes_a_short_bag(tmp_path, capsys):
    out = tmp_path / 'short'
    assert main([str(out), '--seconds', '0.4', '--width', '32', '--height', '24', '--focal',
                 '24']) == 0  # fmt: skip
    assert 'wrote' in capsys.readouterr().out
    with open_bag(out) as bag:
        assert bag.message_counts == {
            '/goal_pose': 1, '/odom': 12, '/camera/color/image_raw': 6,
            '/camera/depth/image_rect_raw': 6, '/camera/color/camera_info': 6,
        }  # fmt: skip
        assert bag.ros_distro == 'jazzy'
        stamps = [s for _, s, _ in bag]
        odom = [m for t, _, m in bag if t == '/odom']
        info = next(m for t, _, m in bag if t == '/camera/color/camera_info')
    assert stamps == sorted(stamps)
    assert odom[-1].pose.pose.position.x == pytest.approx(0.2 * 11 / 30)
    assert list(info.k) == [24.0, 0.0, 15.5, 0.0, 24.0, 11.5, 0.0, 0.0, 1.0]
