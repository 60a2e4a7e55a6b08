"""The node's depth guard (``ea_nav_core.safety.DepthGuard``): built from the node's camera
intrinsics, camera mount and parameters, applied to each tick's decision.

The guard is the same object the closed-loop evaluation applies (``PolicyController``); what is
node-specific is where its inputs come from:

- intrinsics: the latest ``camera_info`` (scaled to the depth image when their sizes differ);
  until one arrives the guard is off and the node says so once;
- camera mount: TF ``base -> camera`` (or the ``camera_height`` / ``camera_pitch_deg`` /
  ``camera_forward`` parameters) as the mount check last measured it, else the robot profile's
  height and pitch with the camera over the body's front edge (where the simulator puts it);
- braking: the robot profile's ``max_linear_accel``; margin: ``depth_guard_margin``; the
  fallback turn: half ``max_angular_speed`` (``safety.guard_config``);
- poses and time: a depth frame's points are placed with the odometry pose at the frame's stamp
  (``GoalTracker.pose_at``, interpolated in the last 2 s of odometry; the latest pose when the
  stamp lies more than 0.1 s outside them), the command is checked from the latest pose, and
  the guard's velocity estimate advances on the tick's clock. Before 2026-12-21 the latest pose
  placed the frame too (15 Hz depth, 30 Hz odometry: up to ~70 ms apart, 4 degrees at 1 rad/s)
  and the estimate advanced on depth stamps (67 or 133 ms between 10 Hz ticks).

A change of any of these builds a new guard (its obstacle memory starts empty).
"""

from __future__ import annotations

import math

import numpy as np

from ea_nav_core.control import ControlDecision
from ea_nav_core.embodiment import robot_profile
from ea_nav_core.pointcloud import CameraMount
from ea_nav_core.safety import DepthGuard, guard_config

__all__ = ['NodeGuard', 'GUARD_RAYS_ACROSS']

GUARD_RAYS_ACROSS = 64  # depth rays per image row the guard uses (the evaluation's 64 px)


class NodeGuard:
    """Holds the node's ``DepthGuard`` and rebuilds it when its inputs change."""

    def __init__(self) -> None:
        self._guard: DepthGuard | None = None
        self._key = None
        self.waiting_note_due = True  # say once that camera_info is missing

    def mount_for(self, settings, measured, forward_m) -> CameraMount:
        """The mount the guard back-projects with (module docstring)."""
        profile = robot_profile(settings.robot)
        if measured is not None:
            height, pitch_deg = measured
        else:
            height, pitch_deg = profile.camera_height, profile.camera_pitch_deg
        forward = settings.embodiment.length / 2.0 if forward_m is None else forward_m
        return CameraMount(height_m=height, pitch_rad=math.radians(pitch_deg), x_m=forward)

    def apply(
        self,
        decision: ControlDecision,
        pair,
        pose,
        settings,
        intrinsics,
        info_size,
        mount: CameraMount,
        frame_pose=None,
        now_ns: int | None = None,
    ) -> tuple[ControlDecision, str | None]:
        """(the decision to send, a line to log or None). ``pair``: the tick's RGB/depth pair;
        ``pose``: the latest odometry pose (x, y, yaw), where the command is checked from;
        ``intrinsics``: (3, 3) K of ``camera_info``, ``info_size``: its (width, height);
        ``frame_pose``: the odometry pose at the depth frame's stamp (``GoalTracker.pose_at``;
        None: ``pose``); ``now_ns``: the tick's clock, which the guard's velocity estimate
        advances on (None: the depth stamp)."""
        if not settings.depth_guard:
            self._guard, self._key = None, None
            return decision, None
        if pair is None or pose is None:
            return decision, None
        if intrinsics is None:
            if self.waiting_note_due:
                self.waiting_note_due = False
                return decision, 'depth guard off until camera_info arrives (depth_guard true)'
            return decision, None
        depth = pair.depth.data
        K = np.array(intrinsics, np.float64)
        h, w = depth.shape[:2]
        if info_size and info_size[0] > 0 and info_size[1] > 0 and info_size != (w, h):
            K[0] *= w / float(info_size[0])
            K[1] *= h / float(info_size[1])
        config = guard_config(
            robot_profile(settings.robot),
            margin_m=settings.depth_guard_margin,
            turn_rate_rad_s=0.5 * settings.max_angular_speed,
            stride=max(1, w // GUARD_RAYS_ACROSS),
        )
        key = (K.tobytes(), mount, config)
        if key != self._key:  # the first TF mount measurement, a new camera_info, a parameter
            self._guard = DepthGuard(settings.embodiment, K, mount, config)
            self._key = key
        self._guard.set_embodiment(settings.embodiment)
        return self._guard.apply(
            decision,
            depth,
            pose,
            pair.depth.stamp_ns * 1e-9,
            frame_pose=frame_pose,
            now_s=None if now_ns is None else now_ns * 1e-9,
        ), None
