"""ea_nav_sim_bridge: a simulated robot driver, so the navigation node cannot tell it from a robot.

Node ``ea_nav_sim_bridge`` runs one ``ea_nav_core.sim`` world with one body (``SimRig``) and
publishes the node's input topics (docs/DESIGN.md; names in ``msg_adapters.topics``) under their
relative names (remappable). Parameters: ``ea_nav_ros.sim_bridge_params``.

| topic | type | rate |
|---|---|---|
| ``camera/color/image_raw`` | sensor_msgs/Image rgb8 | ``camera_rate_hz`` (15) |
| ``camera/depth/image_rect_raw`` | sensor_msgs/Image 16UC1 mm (0 = no return) | camera rate |
| ``camera/color/camera_info`` | sensor_msgs/CameraInfo (plumb_bob, d = 0) | camera rate |
| ``odom`` | nav_msgs/Odometry odom -> base_link | ``odom_rate_hz`` (30) |
| ``goal_pose`` | geometry_msgs/PoseStamped, odom, transient local | start, new subscribers |
| ``/clock`` | rosgraph_msgs/Clock | with every sensor message, when ``publish_clock`` |
| ``/tf`` | tf2_msgs/TFMessage odom -> base_link (the odometry pose) | odom rate, ``publish_tf`` |
| ``/tf_static`` | base_link -> camera_link -> both optical frames, transient local | start |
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
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rosgraph_msgs.msg import Clock as ClockMsg
from sensor_msgs.msg import CameraInfo, Image
from std_msgs.msg import String

from ea_nav_ros.qos import LATCHED, QUIET_PUB, QUIET_SUB
from ea_nav_ros.sim_bridge_params import declare_bridge_parameters, rig_config
from ea_nav_ros.sim_rig import SimRig, goal_message, sensor_messages
from ea_nav_ros.sim_time import use_quiet_time_source
from ea_nav_ros.spinning import spin, startup_failed
from ea_nav_ros.tf import simulator_mount_transforms, transform_stamped
from msg_adapters import builders
from msg_adapters.stamps import NS_PER_S, stamp_to_ns
from msg_adapters.topics import (
    BASE_FRAME,
    COLOR_FRAME,
    DEPTH_FRAME,
    SIM_BRIDGE_NODE_NAME,
    TOPIC_CAMERA_INFO,
    TOPIC_CLOCK,
    TOPIC_CMD_VEL,
    TOPIC_DEPTH,
    TOPIC_GOAL,
    TOPIC_ODOM,
    TOPIC_RGB,
    TOPIC_SIM_STATUS,
)

__all__ = ['NODE_NAME', 'SimBridge', 'main']

NODE_NAME = SIM_BRIDGE_NODE_NAME
TIMER_PERIOD_S = 0.005  # wall period of the stepping timer; each call catches up on sim time
MAX_CATCH_UP_S = 0.25  # sim time stepped per timer call at most (a stalled process resyncs)


class SimBridge(Node):
    """The simulated robot driver (see the module docstring); ``rig`` is exposed for tests."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        use_quiet_time_source(self)  # if use_sim_time is set: no busy /clock subscription
        values = declare_bridge_parameters(self)
        self.rig_config = rig_config(values)
        self.rig = SimRig(self.rig_config)
        self._set_timing(values)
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

        self._create_publishers()
        cmd_type = TwistStamped if bool(values['cmd_vel_stamped']) else Twist
        self.create_subscription(
            cmd_type,
            TOPIC_CMD_VEL,
            self._on_cmd_vel,
            10,
            callback_group=MutuallyExclusiveCallbackGroup(),
            **QUIET_SUB,
        )
        self.add_on_set_parameters_callback(self._on_set_parameters)
        # Stepping runs on the steady clock: with use_sim_time a ROS-time timer would wait for
        # the /clock this node itself publishes.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(
            TIMER_PERIOD_S,
            self._on_timer,
            callback_group=MutuallyExclusiveCallbackGroup(),
            clock=self._steady,
        )
        self._publish_event(self.rig.initial_event())
        self._publish_goal()
        self.get_logger().info(self._ready_line())

    def _set_timing(self, values: dict) -> None:
        """Sim time against wall time: rates, lockstep and the cmd_vel timeout."""
        self._publish_clock = bool(values['publish_clock'])
        self._publish_tf = bool(values['publish_tf'])
        self._rtf = float(values['real_time_factor'])
        self._lockstep = bool(values['lockstep'])
        self._holding = bool(values['wait_for_controller'])
        self._last_hold_publish_s = -math.inf
        self._control_period_ns = int(round(float(values['control_period_s']) * NS_PER_S))
        self._lockstep_timeout_s = float(values['lockstep_timeout_s'])
        self._status_period_ns = int(NS_PER_S / float(values['status_rate_hz']))
        self._base_dt_ns = NS_PER_S / self.rig.base_rate_hz
        self._cmd_timeout_ns = int(float(values['cmd_vel_timeout_s']) * NS_PER_S)
        if not self._publish_clock and self._rtf != 1.0:
            self.get_logger().warn(
                f'parameter real_time_factor {self._rtf} ignored: without publish_clock the '
                'simulation runs at wall speed (1.0)'
            )
            self._rtf = 1.0

    def _create_publishers(self) -> None:
        sensor = qos_profile_sensor_data
        self._pubs = {
            topic: self.create_publisher(msg_type, topic, sensor, **QUIET_PUB)
            for topic, msg_type in (
                (TOPIC_RGB, Image),
                (TOPIC_DEPTH, Image),
                (TOPIC_CAMERA_INFO, CameraInfo),
                (TOPIC_ODOM, Odometry),
            )
        }
        self._goal_pub = self.create_publisher(PoseStamped, TOPIC_GOAL, LATCHED, **QUIET_PUB)
        self._clock_pub = (
            self.create_publisher(ClockMsg, TOPIC_CLOCK, 10, **QUIET_PUB)
            if self._publish_clock
            else None
        )
        self._status_pub = self.create_publisher(String, TOPIC_SIM_STATUS, 10, **QUIET_PUB)
        self._tf_pub = self._tf_static_pub = None
        if self._publish_tf:
            from tf2_msgs.msg import TFMessage

            from ea_nav_ros.tf import TF_QOS, TF_STATIC_QOS, TOPIC_TF, TOPIC_TF_STATIC

            self._tf_pub = self.create_publisher(TFMessage, TOPIC_TF, TF_QOS, **QUIET_PUB)
            self._tf_static_pub = self.create_publisher(
                TFMessage, TOPIC_TF_STATIC, TF_STATIC_QOS, **QUIET_PUB
            )
            self._tf_static_pub.publish(TFMessage(transforms=self._mount_transforms()))

    def _mount_transforms(self) -> list:
        """base_link -> camera_link -> the optical frames: where the simulator's camera is."""
        profile = self.rig_config.profile()
        return simulator_mount_transforms(
            profile, BASE_FRAME, (COLOR_FRAME, DEPTH_FRAME), self._stamp_offset_ns
        )

    def _ready_line(self) -> str:
        e, cfg = self.rig.profile.embodiment, self.rig_config
        speed = 'max' if self._rtf == 0.0 else f'{self._rtf:g}x'
        return (
            f'sim bridge: world {cfg.world} seed {cfg.seed}, robot {cfg.robot} body '
            f'L={e.length:.3f} W={e.width:.3f} H={e.height:.3f} '
            f'P_max={e.max_traversable_height:.3f} m, camera {cfg.image_width}x{cfg.image_height} '
            f'at {cfg.camera_rate_hz} Hz, odom {cfg.odom_rate_hz} Hz, '
            f'physics {self.rig.base_rate_hz} Hz, '
            + (f'sim time on /clock at {speed}' if self._publish_clock else 'wall time')
            + (', lockstep' if self._lockstep else '')
            + f'; goal ({self.rig.goal[0]:.2f}, {self.rig.goal[1]:.2f}) m in odom'
        )

    # ------------------------------------------------------------------ inputs
    def _on_set_parameters(self, parameters) -> SetParametersResult:
        for p in parameters:
            if p.name == 'cmd_vel_timeout_s':
                self._cmd_timeout_ns = int(float(p.value) * NS_PER_S)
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
                    f'tick at {self.rig.now_ns / NS_PER_S:.3f} s sim time; going on with the last '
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
            self._sim_debt_ns = MAX_CATCH_UP_S * NS_PER_S
        else:
            self._sim_debt_ns = min(
                self._sim_debt_ns + elapsed * self._rtf * NS_PER_S, MAX_CATCH_UP_S * NS_PER_S
            )
        self._check_goal_subscribers()
        if self._holding:
            if self.count_publishers(TOPIC_CMD_VEL) == 0:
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
            and self.count_publishers(TOPIC_CMD_VEL) > 0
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
            if topic == TOPIC_ODOM and self._tf_pub is not None:  # odom -> base_link, same pose
                self._publish_odom_tf(msg)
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
                f'{rig.now_ns / NS_PER_S:.2f} s: the move was rejected, the body stopped'
            )
            note = 'collision'
        if rig.arrival_ns is not None and not self._arrival_logged:
            self._arrival_logged = True
            self.get_logger().info(
                f'arrived at the goal after {rig.arrival_ns / NS_PER_S:.2f} s sim time, '
                f'{rig.path_length_m:.2f} m driven, {rig.collision_events} collision(s)'
            )
            note = 'arrived'
        if note is not None or rig.now_ns >= self._next_status_ns:
            self._publish_status(note)
            while self._next_status_ns <= rig.now_ns:
                self._next_status_ns += self._status_period_ns

    def _publish_odom_tf(self, odom) -> None:
        from tf2_msgs.msg import TFMessage

        p, q = odom.pose.pose.position, odom.pose.pose.orientation
        transform = transform_stamped(
            odom.header.frame_id,
            odom.child_frame_id,
            stamp_to_ns(odom.header.stamp),
            (p.x, p.y, p.z),
            (q.x, q.y, q.z, q.w),
        )
        self._tf_pub.publish(TFMessage(transforms=[transform]))

    def _publish_clock_ns(self, stamp_ns: int) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(ClockMsg(clock=builders.ns_to_stamp(stamp_ns)))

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
            'sim_time_s': rig.now_ns / NS_PER_S,
            'world': self.rig_config.world,
            'seed': self.rig_config.seed,
            'robot': self.rig_config.robot,
            'embodiment_m': [round(float(v), 4) for v in rig.profile.embodiment.as_vector()],
            'pose': [x, y, yaw],
            'goal': [gx, gy],
            'distance_to_goal_m': math.hypot(gx - x, gy - y),
            'arrived': rig.arrival_ns is not None,
            'arrival_time_s': None if rig.arrival_ns is None else rig.arrival_ns / NS_PER_S,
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
        return startup_failed(NODE_NAME, exc)
    return spin(node, num_threads=2)


if __name__ == '__main__':
    sys.exit(main())
