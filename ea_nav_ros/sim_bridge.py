"""ea_nav_sim_bridge: a simulated robot driver, so the navigation node cannot tell it from a robot.

Node ``ea_nav_sim_bridge`` runs one ``ea_nav_core.sim`` world with one body (``SimRig``) and
publishes the DESIGN topics under their relative names (remappable):

| topic | type | rate |
|---|---|---|
| ``camera/color/image_raw`` | sensor_msgs/Image rgb8 | ``camera_rate_hz`` (15) |
| ``camera/depth/image_rect_raw`` | sensor_msgs/Image 16UC1 mm (0 = no return) | camera rate |
| ``camera/color/camera_info`` | sensor_msgs/CameraInfo (plumb_bob, d = 0) | camera rate |
| ``odom`` | nav_msgs/Odometry odom -> base_link | ``odom_rate_hz`` (30) |
| ``goal_pose`` | geometry_msgs/PoseStamped, odom, transient local | start, new subscribers |
| ``/clock`` | rosgraph_msgs/Clock | with every sensor message, when ``publish_clock`` |
| ``~/status`` | std_msgs/String, one JSON object | ``status_rate_hz`` + on collision/arrival |

and subscribes ``cmd_vel`` (geometry_msgs/Twist, or TwistStamped with ``cmd_vel_stamped``). A
command older than ``cmd_vel_timeout_s`` of sim time is dropped to zero, as robot bases do.

Time. With ``publish_clock`` (default) the bridge owns sim time: it steps the physics by sim time
and publishes /clock; every stamp is sim time, so the node runs with ``use_sim_time:=true``.
``real_time_factor`` sets how fast sim time runs against the wall clock (2.0: twice as fast;
0: as fast as the CPU allows). With ``lockstep`` the bridge also waits, at every multiple of
``control_period_s`` of sim time, until a cmd_vel arrives for that tick (at most
``lockstep_timeout_s`` of wall time, and not at all while nobody publishes cmd_vel): a slow
policy then slows the simulation instead of falling behind it. ``wait_for_controller`` holds
sim time at 0 (re-sending the start state twice a second) until a cmd_vel publisher appears,
so an episode starts when its controller is up. Without ``publish_clock`` the
simulation runs at wall speed and stamps are the node clock at start plus sim time.

Status JSON keys: ``sim_time_s``, ``world``, ``seed``, ``robot``, ``embodiment_m`` [L, W, H,
P_max], ``pose`` [x_m, y_m, yaw_rad] (true, world = odom at start), ``goal`` [x_m, y_m],
``distance_to_goal_m``, ``arrived``, ``arrival_time_s`` (null until arrived), ``collisions``
(contacts), ``collision_steps``, ``collided`` (during the last status period),
``path_length_m``, ``cmd`` [v, w], ``waiting_for_cmd_vel``, ``event`` (null, 'collision' or
'arrived').
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time

import rclpy
from geometry_msgs.msg import PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment, robot_profile
from ea_nav_core.sim import WORLD_KINDS
from ea_nav_ros import sim_rig
from ea_nav_ros.events import QUIET_PUB, QUIET_SUB
from ea_nav_ros.params import embodiment_descriptors
from ea_nav_ros.sim_rig import RigConfig, SimRig, goal_message, sensor_messages

__all__ = ['NODE_NAME', 'SimBridge', 'main']

NODE_NAME = 'ea_nav_sim_bridge'
TIMER_PERIOD_S = 0.005  # wall period of the stepping timer; each call catches up on sim time
MAX_CATCH_UP_S = 0.25  # sim time stepped per timer call at most (a stalled process resyncs)
_NS = 1_000_000_000


def _double(description: str, low: float, high: float, read_only: bool = True):
    return ParameterDescriptor(
        description=description,
        type=ParameterType.PARAMETER_DOUBLE,
        floating_point_range=[FloatingPointRange(from_value=low, to_value=high, step=0.0)],
        read_only=read_only,
    )


def _int(description: str, low: int, high: int):
    return ParameterDescriptor(
        description=description,
        type=ParameterType.PARAMETER_INTEGER,
        integer_range=[IntegerRange(from_value=low, to_value=high, step=1)],
        read_only=True,
    )


def _plain(description: str, kind: int, read_only: bool = True):
    return ParameterDescriptor(description=description, type=kind, read_only=read_only)


def _parameters(robot: str) -> dict:
    """name -> (default, descriptor); the embodiment defaults come from ``robot``."""
    body = robot_profile(robot).embodiment
    return {
        'world': (
            'gap',
            _plain(f'World kind: one of {list(WORLD_KINDS)}.', ParameterType.PARAMETER_STRING),
        ),
        'seed': (0, _int('World seed (same seed, same world).', 0, 2**31 - 1)),
        'body_scale': (
            1.0,
            _double('Multiplies embodiment length and width (Body+ 1.5, Body++ 2.0).', 0.1, 5.0),
        ),
        **embodiment_descriptors(body, read_only=True),
        'image_width': (64, _int('Camera image width [px].', 8, 1280)),
        'image_height': (64, _int('Camera image height [px].', 8, 960)),
        'hfov_deg': (
            87.0,
            _double('Horizontal field of view [deg] (D435 depth: 87).', 10.0, 170.0),
        ),
        'camera_rate_hz': (15, _int('RGB, depth and camera info rate [Hz] (sim time).', 1, 60)),
        'odom_rate_hz': (30, _int('Odometry rate [Hz] (sim time).', 1, 200)),
        'depth_noise_per_m': (0.0, _double('Depth noise sigma = this * z^2 [m].', 0.0, 0.1)),
        'depth_dropout': (0.0, _double('Probability a depth pixel is invalid.', 0.0, 0.99)),
        'odometry_drift': (
            False,
            _plain('Wheel-odometry drift on.', ParameterType.PARAMETER_BOOL),
        ),
        'goal_tolerance': (0.25, _double('Arrival radius around the goal [m].', 0.01, 10.0)),
        'publish_clock': (
            True,
            _plain('Own sim time: publish /clock.', ParameterType.PARAMETER_BOOL),
        ),
        'real_time_factor': (
            1.0,
            _double(
                'Sim seconds per wall second with publish_clock; 0: as fast as possible.',
                0.0,
                100.0,
            ),
        ),
        'lockstep': (
            False,
            _plain(
                'Wait for a cmd_vel at every control period of sim time.',
                ParameterType.PARAMETER_BOOL,
            ),
        ),
        'wait_for_controller': (
            False,
            ParameterDescriptor(
                description='Hold sim time at 0 until something publishes cmd_vel.',
                type=ParameterType.PARAMETER_BOOL,
                read_only=True,
            ),
        ),
        'control_period_s': (
            0.1,
            _double('Controller period [s] of sim time that lockstep waits on.', 0.005, 10.0),
        ),
        'lockstep_timeout_s': (
            1.0,
            _double('Longest wall wait [s] for a cmd_vel in lockstep.', 0.01, 60.0),
        ),
        'cmd_vel_stamped': (
            False,
            _plain(
                'Subscribe geometry_msgs/TwistStamped on cmd_vel.', ParameterType.PARAMETER_BOOL
            ),
        ),
        'cmd_vel_timeout_s': (
            0.5,
            _double(
                'A cmd_vel older than this [s of sim time] is replaced by zero.',
                0.01,
                60.0,
                read_only=False,
            ),
        ),
        'status_rate_hz': (2.0, _double('~/status messages per sim second.', 0.1, 50.0)),
    }


class SimBridge(Node):
    """The simulated robot driver (see the module docstring); ``rig`` is exposed for tests."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        robot = self.declare_parameter(
            'robot',
            'turtlebot4',
            _plain(
                f'Robot profile: one of {sorted(ROBOT_PROFILES)}.', ParameterType.PARAMETER_STRING
            ),
        ).value
        if robot not in ROBOT_PROFILES:
            raise ValueError(
                f'parameter robot: unknown robot {robot!r}; choose one of {sorted(ROBOT_PROFILES)}'
            )
        values = {'robot': robot}
        for name, (default, descriptor) in _parameters(robot).items():
            values[name] = self.declare_parameter(name, default, descriptor).value
        world = values['world']
        if world not in WORLD_KINDS:
            raise ValueError(f'parameter world: {world!r} is unknown; choose one of {WORLD_KINDS}')
        scale = float(values['body_scale'])
        body = Embodiment(
            float(values['embodiment.length']) * scale,
            float(values['embodiment.width']) * scale,
            float(values['embodiment.height']),
            float(values['embodiment.max_traversable_height']),
        )
        self.rig_config = RigConfig(
            world=world,
            seed=int(values['seed']),
            robot=robot,
            embodiment=tuple(float(v) for v in body.as_vector()),
            image_width=int(values['image_width']),
            image_height=int(values['image_height']),
            hfov_deg=float(values['hfov_deg']),
            camera_rate_hz=int(values['camera_rate_hz']),
            odom_rate_hz=int(values['odom_rate_hz']),
            depth_noise_per_m=float(values['depth_noise_per_m']),
            depth_dropout=float(values['depth_dropout']),
            odometry_drift=bool(values['odometry_drift']),
            goal_tolerance_m=float(values['goal_tolerance']),
        )
        self.rig = SimRig(self.rig_config)
        self._publish_clock = bool(values['publish_clock'])
        self._rtf = float(values['real_time_factor'])
        self._lockstep = bool(values['lockstep'])
        self._holding = bool(values['wait_for_controller'])
        self._last_hold_publish_s = -math.inf
        self._control_period_ns = int(round(float(values['control_period_s']) * _NS))
        self._lockstep_timeout_s = float(values['lockstep_timeout_s'])
        self._status_period_ns = int(_NS / float(values['status_rate_hz']))
        self._base_dt_ns = _NS / self.rig.base_rate_hz
        if not self._publish_clock and self._rtf != 1.0:
            self.get_logger().warn(
                f'parameter real_time_factor {self._rtf} ignored: without publish_clock the '
                'simulation runs at wall speed (1.0)'
            )
            self._rtf = 1.0

        self._lock = threading.Lock()
        self._cmd = (0.0, 0.0)
        self._cmd_sim_ns: int | None = None  # sim time the last cmd_vel arrived at
        self.cmd_count = 0  # cmd_vel messages received
        self._waiting_since: float | None = None  # wall time a lockstep wait began
        self._wait_cmd_count = 0
        self._next_tick_ns = self._control_period_ns
        self._sim_debt_ns = 0.0
        self._last_wall_s: float | None = None
        self._next_status_ns = 0
        self._goal_subscribers = 0
        self._last_collisions = 0
        self._arrival_logged = False
        self._collided_in_period = False
        self._stamp_offset_ns = 0 if self._publish_clock else self.get_clock().now().nanoseconds
        self.events_published = 0
        self._paused = False

        sensor = qos_profile_sensor_data
        self._pubs = {
            sim_rig.TOPIC_RGB: self.create_publisher(
                Image, sim_rig.TOPIC_RGB, sensor, **QUIET_PUB
            ),
            sim_rig.TOPIC_DEPTH: self.create_publisher(
                Image, sim_rig.TOPIC_DEPTH, sensor, **QUIET_PUB
            ),
            sim_rig.TOPIC_CAMERA_INFO: self.create_publisher(
                CameraInfo, sim_rig.TOPIC_CAMERA_INFO, sensor, **QUIET_PUB
            ),
            sim_rig.TOPIC_ODOM: self.create_publisher(
                Odometry, sim_rig.TOPIC_ODOM, sensor, **QUIET_PUB
            ),
        }
        latched = QoSProfile(
            depth=1,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self._goal_pub = self.create_publisher(
            PoseStamped, sim_rig.TOPIC_GOAL, latched, **QUIET_PUB
        )
        self._clock_pub = (
            self.create_publisher(ClockMsg, '/clock', 10, **QUIET_PUB)
            if self._publish_clock
            else None
        )
        self._status_pub = self.create_publisher(String, '~/status', 10, **QUIET_PUB)
        cmd_type = TwistStamped if bool(values['cmd_vel_stamped']) else Twist
        self._cmd_group = MutuallyExclusiveCallbackGroup()
        self._step_group = MutuallyExclusiveCallbackGroup()
        self.create_subscription(
            cmd_type,
            sim_rig.TOPIC_CMD_VEL,
            self._on_cmd_vel,
            10,
            callback_group=self._cmd_group,
            **QUIET_SUB,
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._cmd_timeout_ns = int(float(values['cmd_vel_timeout_s']) * _NS)
        # Stepping runs on the steady clock: with use_sim_time a ROS-time timer would wait for
        # the /clock this node itself publishes.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(
            TIMER_PERIOD_S, self._on_timer, callback_group=self._step_group, clock=self._steady
        )
        self._publish_event(self.rig.initial_event())
        self._publish_goal()
        e, cfg = self.rig.profile.embodiment, self.rig_config
        speed = 'max' if self._rtf == 0.0 else f'{self._rtf:g}x'
        self.get_logger().info(
            f'sim bridge: world {world} seed {self.rig_config.seed}, robot {robot} body '
            f'L={e.length:.3f} W={e.width:.3f} H={e.height:.3f} '
            f'P_max={e.max_traversable_height:.3f} m, camera {cfg.image_width}x{cfg.image_height} '
            f'at '
            f'{self.rig_config.camera_rate_hz} Hz, odom {self.rig_config.odom_rate_hz} Hz, '
            f'physics {self.rig.base_rate_hz} Hz, '
            + (f'sim time on /clock at {speed}' if self._publish_clock else 'wall time')
            + (', lockstep' if self._lockstep else '')
            + f'; goal ({self.rig.goal[0]:.2f}, {self.rig.goal[1]:.2f}) m in odom'
        )

    # ------------------------------------------------------------------ inputs
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for p in parameters:
            if p.name == 'cmd_vel_timeout_s':
                self._cmd_timeout_ns = int(float(p.value) * _NS)
        return SetParametersResult(successful=True)

    def _on_cmd_vel(self, msg) -> None:
        twist = getattr(msg, 'twist', msg)
        v, w = float(twist.linear.x), float(twist.angular.z)
        with self._lock:
            self.cmd_count += 1
            if not (math.isfinite(v) and math.isfinite(w)):
                self._cmd = (0.0, 0.0)
                self.get_logger().warn(
                    f'cmd_vel rejected: linear.x={v!r} angular.z={w!r} not finite; stopping'
                )
                return
            self._cmd = (v, w)
            self._cmd_sim_ns = self.rig.now_ns

    # ------------------------------------------------------------------ stepping
    @property
    def sim_time_ns(self) -> int:
        return self.rig.now_ns

    @property
    def waiting_for_cmd_vel(self) -> bool:
        return self._waiting_since is not None

    def _lockstep_wait_over(self) -> bool:
        """True when no lockstep wait is on, or the awaited cmd_vel came, or the wait timed out."""
        if self._waiting_since is None:
            return True
        with self._lock:
            answered = self.cmd_count > self._wait_cmd_count
        if answered or time.monotonic() - self._waiting_since > self._lockstep_timeout_s:
            if not answered:
                self.get_logger().warn(
                    f'lockstep: no cmd_vel within {self._lockstep_timeout_s:.2f} s for the '
                    f'tick at {self.rig.now_ns / _NS:.3f} s sim time; going on with the last '
                    'command',
                    throttle_duration_sec=5.0,
                )
            self._waiting_since = None
        return self._waiting_since is None

    def pause(self) -> None:
        """Stop stepping for good (the state stays readable); for in-process callers."""
        self._paused = True

    def _on_timer(self) -> None:
        if self._paused:
            return
        now = time.monotonic()
        elapsed = 0.0 if self._last_wall_s is None else now - self._last_wall_s
        self._last_wall_s = now
        if self._rtf == 0.0:
            self._sim_debt_ns = MAX_CATCH_UP_S * _NS
        else:
            self._sim_debt_ns = min(
                self._sim_debt_ns + elapsed * self._rtf * _NS, MAX_CATCH_UP_S * _NS
            )
        self._check_goal_subscribers()
        if self._holding:
            if self.count_publishers(sim_rig.TOPIC_CMD_VEL) == 0:
                if now - self._last_hold_publish_s > 0.5:  # keep late subscribers fed
                    self._last_hold_publish_s = now
                    self._publish_event(self.rig.initial_event())
                self._sim_debt_ns = 0.0
                return
            self._holding = False
            self.get_logger().info('a controller publishes cmd_vel: sim time starts')
        while self._sim_debt_ns >= self._base_dt_ns:
            if not self._lockstep_wait_over():
                self._sim_debt_ns = 0.0  # waiting is not owed back
                return
            self._step_once()
            self._sim_debt_ns -= self._base_dt_ns

    def _step_once(self) -> None:
        rig = self.rig
        with self._lock:
            stale = (
                self._cmd_sim_ns is None or rig.now_ns - self._cmd_sim_ns > self._cmd_timeout_ns
            )
            rig.set_command(*((0.0, 0.0) if stale else self._cmd))
        event = rig.advance()
        if event is not None:
            self._publish_event(event)
        if (
            self._lockstep
            and rig.now_ns >= self._next_tick_ns
            and self.count_publishers(sim_rig.TOPIC_CMD_VEL) > 0
        ):
            with self._lock:
                self._wait_cmd_count = self.cmd_count
            self._waiting_since = time.monotonic()
            if event is None:  # the controller ticks on /clock: make sure it sees this time
                self._publish_clock_ns(rig.now_ns + self._stamp_offset_ns)
        while self._next_tick_ns <= rig.now_ns:
            self._next_tick_ns += self._control_period_ns

    def _publish_event(self, event) -> None:
        stamp_ns = event.stamp_ns + self._stamp_offset_ns
        event.stamp_ns = stamp_ns
        for topic, msg in sensor_messages(self.rig, event):
            self._pubs[topic].publish(msg)
        self._publish_clock_ns(stamp_ns)
        self.events_published += 1
        rig = self.rig
        self._collided_in_period |= event.collided
        note = None
        if rig.collision_events > self._last_collisions:
            self._last_collisions = rig.collision_events
            x, y = rig.collision_points[-1]
            self.get_logger().warn(
                f'collision {rig.collision_events} at ({x:.2f}, {y:.2f}) m, sim time '
                f'{rig.now_ns / _NS:.2f} s: the move was rejected, the body stopped'
            )
            note = 'collision'
        if rig.arrival_ns is not None and not self._arrival_logged:
            self._arrival_logged = True
            self.get_logger().info(
                f'arrived at the goal after {rig.arrival_ns / _NS:.2f} s sim time, '
                f'{rig.path_length_m:.2f} m driven, {rig.collision_events} collision(s)'
            )
            note = 'arrived'
        if note is not None or rig.now_ns >= self._next_status_ns:
            self._publish_status(note)
            while self._next_status_ns <= rig.now_ns:
                self._next_status_ns += self._status_period_ns

    def _publish_clock_ns(self, stamp_ns: int) -> None:
        if self._clock_pub is not None:
            clock = ClockMsg()
            clock.clock.sec, clock.clock.nanosec = divmod(stamp_ns, _NS)
            self._clock_pub.publish(clock)

    def _check_goal_subscribers(self) -> None:
        """Re-send the goal when a subscriber appears (volatile ones miss the latched one)."""
        count = self._goal_pub.get_subscription_count()
        if count > self._goal_subscribers:
            self._publish_goal()
        self._goal_subscribers = count

    def _publish_goal(self) -> None:
        self._goal_pub.publish(goal_message(self.rig, self.rig.now_ns + self._stamp_offset_ns))

    def status(self, event: str | None = None) -> dict:
        rig = self.rig
        x, y, yaw = rig.sim.pose
        gx, gy = rig.goal
        return {
            'sim_time_s': rig.now_ns / _NS,
            'world': self.rig_config.world,
            'seed': self.rig_config.seed,
            'robot': self.rig_config.robot,
            'embodiment_m': [round(float(v), 4) for v in rig.profile.embodiment.as_vector()],
            'pose': [x, y, yaw],
            'goal': [gx, gy],
            'distance_to_goal_m': math.hypot(gx - x, gy - y),
            'arrived': rig.arrival_ns is not None,
            'arrival_time_s': None if rig.arrival_ns is None else rig.arrival_ns / _NS,
            'collisions': rig.collision_events,
            'collision_steps': rig.collisions,
            'collided': self._collided_in_period,
            'path_length_m': rig.path_length_m,
            'cmd': list(rig.command),
            'waiting_for_cmd_vel': self.waiting_for_cmd_vel,
            'event': event,
        }

    def _publish_status(self, event: str | None) -> None:
        self._status_pub.publish(String(data=json.dumps(self.status(event))))
        self._collided_in_period = False


def main(args=None) -> int:
    """Console entry ``ea_nav_sim_bridge``; exit code 0 on Ctrl-C, 1 on a bad parameter."""
    rclpy.init(args=args)
    try:
        node = SimBridge()
    except Exception as exc:  # ValueError or rclpy's parameter exceptions: one line, exit 1
        print(f'ea_nav_sim_bridge: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    executor = MultiThreadedExecutor(num_threads=2)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
