"""One simulated robot with its RGB-D camera and odometry, on an exact sensor schedule (no rclpy).

Shared by the sim bridge node (rclpy messages, ``types=None``) and the bag recorder (rosbags
messages, ``types=<Typestore>``): both call :meth:`SimRig.advance` and turn the returned
:class:`SensorEvent` into the node's input topics (docs/DESIGN.md, ``msg_adapters.topics``) with
:func:`sensor_messages`.

Time: sim time in integer nanoseconds from 0 at reset. The physics steps at a base rate that
both the camera and the odometry rate divide (their least common multiple, so 15 Hz camera and
20 Hz odometry step at 60 Hz); a camera frame or an odometry message is due on the steps whose
time is a multiple of its period, so stamps are exact (k / rate) and never jitter.

Frames: ``odom`` = the world frame at reset (``ea_nav_core.sim.simulator``), base
``base_link`` (x forward, y left), camera ``camera_color_optical_frame`` and
``camera_depth_optical_frame`` (z forward, x right, y down; depth registered to colour, same K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ea_nav_core.control import DEFAULT_GOAL_TOLERANCE_M
from ea_nav_core.embodiment import Embodiment, RobotProfile, robot_profile
from ea_nav_core.sim import CameraConfig, OdometryDrift, Simulator, make_world
from ea_nav_core.sim.worlds import World
from msg_adapters import builders
from msg_adapters.bags import bag_metadata
from msg_adapters.stamps import NS_PER_S
from msg_adapters.topics import (
    BASE_FRAME,
    COLOR_FRAME,
    DEPTH_FRAME,
    ODOM_FRAME,
    TOPIC_CAMERA_INFO,
    TOPIC_DEPTH,
    TOPIC_ODOM,
    TOPIC_RGB,
)

__all__ = [
    'CONTACT_MERGE_S',
    'DEFAULT_RIG',
    'MAX_BASE_RATE_HZ',
    'RigConfig',
    'SensorEvent',
    'SimRig',
    'episode_metadata',
    'goal_message',
    'robot_with_body',
    'sensor_messages',
]

MAX_BASE_RATE_HZ = 600  # physics steps per sim second at most (lcm of the two sensor rates)
CONTACT_MERGE_S = 0.5  # rejected moves closer together than this are one contact (pushing)


@dataclass(frozen=True)
class RigConfig:
    """What to simulate. Rates in Hz (whole numbers), sizes in pixels, lengths in metres.

    ``body_scale`` multiplies the robot's length and width (the paper's Body+ = 1.5, Body++ = 2);
    ``embodiment`` (L, W, H, P_max) replaces the robot's body altogether when given.
    """

    world: str = 'gap'
    seed: int = 0
    robot: str = 'turtlebot4'
    body_scale: float = 1.0
    embodiment: tuple[float, float, float, float] | None = None
    image_width: int = 64
    image_height: int = 64
    hfov_deg: float = 87.0  # RealSense D435 depth field of view
    camera_rate_hz: int = 15
    odom_rate_hz: int = 30
    depth_noise_per_m: float = 0.0  # sigma_z = this * z^2 [m]; about 0.003 for a D435
    depth_dropout: float = 0.0  # probability a depth pixel is invalid
    odometry_drift: bool = False
    goal_tolerance_m: float = DEFAULT_GOAL_TOLERANCE_M

    def __post_init__(self) -> None:
        for name in ('camera_rate_hz', 'odom_rate_hz'):
            value = getattr(self, name)
            if isinstance(value, bool) or int(value) != value or value <= 0:
                raise ValueError(f'{name} must be a whole number of Hz > 0, got {value!r}')
        if not (math.isfinite(self.body_scale) and self.body_scale > 0.0):
            raise ValueError(f'body_scale must be a finite number > 0, got {self.body_scale!r}')
        if self.base_rate_hz > MAX_BASE_RATE_HZ:
            raise ValueError(
                f'camera_rate_hz {self.camera_rate_hz} and odom_rate_hz {self.odom_rate_hz} '
                f'need a {self.base_rate_hz} Hz physics step (their least common multiple), '
                f'above {MAX_BASE_RATE_HZ} Hz; pick rates that divide each other (15/30, 30/60)'
            )

    @property
    def base_rate_hz(self) -> int:
        return math.lcm(int(self.camera_rate_hz), int(self.odom_rate_hz))

    def profile(self) -> RobotProfile:
        """The robot's profile (limits, camera mount) with the configured body."""
        body = None if self.embodiment is None else Embodiment(*self.embodiment)
        return robot_with_body(self.robot, self.body_scale, body)


DEFAULT_RIG = RigConfig()  # the defaults of the sim bridge, the recorder and the demo


def robot_with_body(robot: str, scale: float = 1.0, body: Embodiment | None = None):
    """``robot``'s profile with its length and width scaled, or with ``body`` instead."""
    base = robot_profile(robot)
    body = base.embodiment.scaled(scale) if body is None else body
    if body == base.embodiment:
        return base
    return RobotProfile(
        f'{robot}:{body.length:.3f}x{body.width:.3f}',
        body,
        base.max_linear_speed,
        base.max_angular_speed,
        base.max_linear_accel,
        base.max_angular_accel,
        min(base.camera_height, 0.95 * body.height),
        base.camera_pitch_deg,
    )


@dataclass
class SensorEvent:
    """What became due at one physics step (``rgb``/``depth`` only on camera steps)."""

    stamp_ns: int
    odom: tuple[float, float, float, float, float] | None = None  # x, y, yaw, v, w (odom)
    rgb: np.ndarray | None = None  # (H, W, 3) uint8
    depth_m: np.ndarray | None = None  # (H, W) float32 m, NaN invalid
    collided: bool = False  # a collision happened on a step since the previous event
    arrived: bool = False
    pose: tuple[float, float, float] = (0.0, 0.0, 0.0)  # true world pose x_m, y_m, yaw_rad
    extra: dict = field(default_factory=dict)


class SimRig:
    """A :class:`~ea_nav_core.sim.Simulator` stepped at ``config.base_rate_hz`` with the
    command held between calls to :meth:`set_command` (a robot base's zero-order hold)."""

    def __init__(self, config: RigConfig, world: World | None = None):
        self.config = config
        self.world = make_world(config.world, config.seed) if world is None else world
        self.profile = config.profile()
        self.camera_config = CameraConfig(
            width=int(config.image_width),
            height=int(config.image_height),
            hfov_deg=config.hfov_deg,
            depth_noise_per_m=config.depth_noise_per_m,
            dropout=config.depth_dropout,
        )
        self.base_rate_hz = config.base_rate_hz
        self.sim = Simulator(
            self.world,
            self.profile,
            camera=self.camera_config,
            drift=OdometryDrift() if config.odometry_drift else None,
            goal_tolerance_m=config.goal_tolerance_m,
            dt_s=1.0 / self.base_rate_hz,
            seed=config.seed,
        )
        self._camera_every = self.base_rate_hz // int(config.camera_rate_hz)
        self._odom_every = self.base_rate_hz // int(config.odom_rate_hz)
        self.reset()

    def reset(self) -> None:
        self.sim.reset()
        self.step_index = 0
        self.command = (0.0, 0.0)
        self.collisions = 0  # physics steps on which a commanded move was rejected
        self.collision_events = 0  # contacts: colliding steps less than CONTACT_MERGE_S apart
        self.collision_points: list[tuple[float, float]] = []  # world xy of each contact
        self.trajectory: list[tuple[float, float, float]] = [self.sim.pose]  # at odom steps
        self.arrival_ns: int | None = 0 if self.sim.arrived else None
        self.path_length_m = 0.0  # true distance travelled, world frame
        self._collided_since_event = False
        self._last_collision_ns: int | None = None

    @property
    def now_ns(self) -> int:
        """Sim time of the current state [ns]."""
        return self.step_index * NS_PER_S // self.base_rate_hz

    @property
    def goal(self) -> tuple[float, float]:
        """Goal in the odom (= world at reset) frame [m]."""
        return self.world.goal

    @property
    def intrinsics(self) -> np.ndarray:
        return self.sim.intrinsics

    def set_command(self, v_m_s: float, w_rad_s: float) -> None:
        """Hold (v, w) from now on; non-finite values raise ValueError naming them."""
        if not (math.isfinite(v_m_s) and math.isfinite(w_rad_s)):
            raise ValueError(f'cmd_vel must be finite, got v={v_m_s!r}, w={w_rad_s!r}')
        self.command = (float(v_m_s), float(w_rad_s))

    def initial_event(self) -> SensorEvent:
        """Everything due at sim time 0: odometry and a camera frame of the start pose."""
        return self._event(camera=True, odom=True)

    def advance(self) -> SensorEvent | None:
        """Step the physics once; the event due at the new time, or None if nothing is."""
        x0, y0, _ = self.sim.pose
        result = self.sim.step(*self.command)
        self.step_index += 1
        self.path_length_m += math.hypot(result.pose[0] - x0, result.pose[1] - y0)
        if result.collided:
            self.collisions += 1
            last = self._last_collision_ns
            if last is None or self.now_ns - last > CONTACT_MERGE_S * NS_PER_S:
                self.collision_events += 1
                self.collision_points.append((result.pose[0], result.pose[1]))
            self._last_collision_ns = self.now_ns
            self._collided_since_event = True
        if result.arrived and self.arrival_ns is None:
            self.arrival_ns = self.now_ns
        camera = self.step_index % self._camera_every == 0
        odom = self.step_index % self._odom_every == 0
        if odom:
            self.trajectory.append(self.sim.pose)
        if not (camera or odom):
            return None
        return self._event(camera=camera, odom=odom)

    def _event(self, camera: bool, odom: bool) -> SensorEvent:
        event = SensorEvent(
            self.now_ns,
            collided=self._collided_since_event,
            arrived=self.sim.arrived,
            pose=self.sim.pose,
        )
        self._collided_since_event = False
        if odom:
            event.odom = self.sim.odometry.as_tuple()
        if camera:
            event.rgb, event.depth_m = self.sim.render()
        return event


def sensor_messages(rig: SimRig, event: SensorEvent, types=None) -> list[tuple[str, object]]:
    """(topic, message) pairs of ``event``: RGB rgb8, depth 16UC1 mm, camera info, odometry.

    ``types`` None builds rclpy messages, a rosbags Typestore builds rosbags ones.
    """
    out: list[tuple[str, object]] = []
    stamp = event.stamp_ns
    if event.rgb is not None:
        cfg = rig.camera_config
        out.append((TOPIC_RGB, builders.rgb_to_image(event.rgb, stamp, COLOR_FRAME, types=types)))
        out.append(
            (TOPIC_DEPTH, builders.depth_to_image(event.depth_m, stamp, DEPTH_FRAME, types=types))
        )
        info = builders.intrinsics_to_camera_info(
            rig.intrinsics, cfg.width, cfg.height, stamp, COLOR_FRAME, types=types
        )
        out.append((TOPIC_CAMERA_INFO, info))
    if event.odom is not None:
        x, y, yaw, v, w = event.odom
        out.append(
            (
                TOPIC_ODOM,
                builders.odometry(x, y, yaw, v, w, stamp, ODOM_FRAME, BASE_FRAME, types=types),
            )
        )
    return out


def goal_message(rig: SimRig, stamp_ns: int, types=None):
    """geometry_msgs/PoseStamped of the world's goal in the odom frame (heading 0)."""
    gx, gy = rig.goal
    return builders.pose_stamped(gx, gy, 0.0, stamp_ns, ODOM_FRAME, types=types)


def episode_metadata(
    generator: str, world: str, seed: int, robot: str, body: Embodiment, **extra
) -> dict[str, str]:
    """A simulated episode's bag custom_data: world, seed, robot (``ea-nav-replay`` picks its
    config by it), ``embodiment_m`` [L W H P_max], then ``extra``."""
    body_m = ' '.join(f'{v:.4f}' for v in body.as_vector())
    return bag_metadata(
        generator, world=world, seed=seed, robot=robot, embodiment_m=body_m, **extra
    )
