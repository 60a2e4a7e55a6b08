"""One body in one world: unicycle motion, MuJoCo collisions, ray-cast RGB-D and odometry.

Frames: world = odom at reset (the odometry starts at the true start pose, so goals and
obstacles given in the world frame are odom coordinates too; with drift the two part ways);
base = the body, x forward, y left, origin on the floor under its centre.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ea_nav_core.control import DEFAULT_GOAL_TOLERANCE_M
from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.sim.body import Odometry, OdometryDrift, integrate_unicycle, limit_command
from ea_nav_core.sim.camera import CameraConfig, RayCamera
from ea_nav_core.sim.collision import MujocoCollider
from ea_nav_core.sim.mjcf import build_model
from ea_nav_core.sim.worlds import World

__all__ = ['Simulator', 'StepResult', 'CONTROL_DT_S']

CONTROL_DT_S = 0.1  # 10 Hz control step


@dataclass(frozen=True)
class StepResult:
    pose: tuple[float, float, float]  # true x_m, y_m, yaw_rad, world frame
    odom: tuple[float, float, float, float, float]  # x_m, y_m, yaw_rad, v_m_s, w_rad_s, odom
    v: float  # m/s actually executed this step (after limits; 0 when blocked)
    w: float  # rad/s actually executed this step
    collided: bool  # the commanded motion hit an obstacle; the body stayed where it was
    arrived: bool  # within goal_tolerance_m of the goal
    time_s: float


class Simulator:
    """Kinematic simulation of ``body`` in ``world``; ``step`` at ``dt_s``, ``render`` any time.

    On a collision the move is rejected: the body keeps its previous pose, its velocity drops to
    zero, ``collided`` is set for that step and ``collision_count`` grows.
    ``camera=None`` skips building the camera (faster when only the expert runs).
    """

    def __init__(
        self,
        world: World,
        body: RobotProfile,
        camera: CameraConfig | None = None,
        drift: OdometryDrift | None = None,
        goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M,
        dt_s: float = CONTROL_DT_S,
        seed: int = 0,
        camera_forward_m: float | None = None,
    ):
        if dt_s <= 0.0 or goal_tolerance_m <= 0.0:
            raise ValueError(
                f'dt_s and goal_tolerance_m must be > 0, got {dt_s}, {goal_tolerance_m}'
            )
        self.world, self.body, self.dt_s = world, body, float(dt_s)
        self.goal_tolerance_m = float(goal_tolerance_m)
        self.sim_model = build_model(world, body.embodiment)
        self.data = mujoco.MjData(self.sim_model.model)
        self.collider = MujocoCollider(self.sim_model, self.data)
        self.camera: RayCamera | None = None
        if camera is not None:
            forward = (
                body.embodiment.length / 2.0 if camera_forward_m is None else camera_forward_m
            )
            self.camera = RayCamera(
                self.sim_model,
                self.data,
                world,
                camera,
                body.camera_height,
                math.radians(body.camera_pitch_deg),
                forward,
                seed,
            )
        self.odometry = Odometry(drift, seed)
        self.reset()

    @property
    def intrinsics(self) -> np.ndarray:
        if self.camera is None:
            raise ValueError('this Simulator was built with camera=None; pass a CameraConfig')
        return self.camera.K.copy()

    @property
    def goal(self) -> tuple[float, float]:
        return self.world.goal

    def reset(self, pose: tuple[float, float, float] | None = None) -> None:
        """Place the body at ``pose`` (default: the world's start) at rest, time 0."""
        x, y, yaw = self.world.start if pose is None else pose
        self.x, self.y, self.yaw, self.v, self.w = float(x), float(y), float(yaw), 0.0, 0.0
        self.time_s = 0.0
        self.collision_count = 0
        self.collided = False
        self.odometry.reset(x, y, yaw)
        self.collider.place(self.x, self.y, self.yaw)
        self.arrived = self._at_goal()

    @property
    def pose(self) -> tuple[float, float, float]:
        return self.x, self.y, self.yaw

    def _at_goal(self) -> bool:
        return (
            math.hypot(self.world.goal[0] - self.x, self.world.goal[1] - self.y)
            <= self.goal_tolerance_m
        )

    def step(self, v_cmd: float, w_cmd: float) -> StepResult:
        """Apply a (v m/s, w rad/s) command for one ``dt_s`` under the body's limits."""
        v, w = limit_command(float(v_cmd), float(w_cmd), self.v, self.w, self.body, self.dt_s)
        x, y, yaw = integrate_unicycle(self.x, self.y, self.yaw, v, w, self.dt_s)
        self.collided = self.collider.collides(x, y, yaw)
        if self.collided:
            self.collision_count += 1
            v = w = 0.0
            self.collider.place(self.x, self.y, self.yaw)
        else:
            self.x, self.y, self.yaw = x, y, yaw
        self.v, self.w = v, w
        self.odometry.update(v, w, self.dt_s)
        self.time_s += self.dt_s
        self.arrived = self._at_goal()
        return StepResult(
            self.pose, self.odometry.as_tuple(), v, w, self.collided, self.arrived, self.time_s
        )

    def render(self) -> tuple[np.ndarray, np.ndarray]:
        """(rgb (H, W, 3) uint8, depth (H, W) float32 m, NaN invalid) at the true pose."""
        if self.camera is None:
            raise ValueError('this Simulator was built with camera=None; pass a CameraConfig')
        return self.camera.render(self.x, self.y, self.yaw)
