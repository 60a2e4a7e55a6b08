"""The ea_nav node: RGB-D + odometry + goal in, cmd_vel out, through ``ea_nav_core.policy``.

One class, :class:`EANavNode` (node name ``ea_nav``); all wiring is in ``__init__``. Topics and
parameters are DESIGN.md's "The node"; ``ea_nav_ros.params`` declares the parameters.

Frames: ``odom`` (world, from the odometry header) and the robot's base frame (x forward,
y left, the odometry ``child_frame_id``; ``base_link``/``base_footprint`` are accepted for goals).
The goal is stored in odom and re-expressed in the base frame on every odometry message (the
paper's g).

Threads: a MultiThreadedExecutor runs three callback groups: the inputs (reentrant), the
control tick (reentrant, with a non-blocking lock so ticks never overlap: an overrunning tick
makes the next timer calls return at once) and the watchdog (mutually exclusive, its own). Why
reentrant: rclpy's MultiThreadedExecutor busy-waits on a ready entity whose mutually exclusive
group is busy, which burnt a whole core here under 30 Hz input or a stalled tick. Shared state
is guarded by one lock held only to copy or store references, never while the model runs.

Safety: every control tick publishes exactly one command. It is zero whenever a required input
(RGB, depth, odometry) is missing, older than ``sensor_timeout`` or last arrived malformed, when
there is no goal or the goal is reached, and when no correction is feasible the forward speed
is zero. The watchdog publishes zero when a tick overruns its deadline. SIGINT publishes a
final zero before the node exits.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import time
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import rclpy
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, PoseStamped, Twist, TwistStamped
from nav_msgs.msg import Odometry
from nav_msgs.msg import Path as PathMsg
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import CameraInfo, CompressedImage, Image
from std_msgs.msg import ColorRGBA, Header
from visualization_msgs.msg import Marker, MarkerArray

from ea_nav_ros.events import QUIET_PUB, QUIET_SUB
from ea_nav_ros.params import (
    NodeSettings,
    ParameterError,
    declare_correction_threshold,
    declare_parameters,
    validate_update,
)
from ea_nav_ros.sync import Frame, RgbDepthPairer
from ea_nav_ros.watchdog import TickWatchdog

__all__ = ['EANavNode', 'StartupError', 'load_policy', 'main', 'shutdown_executor']

NODE_NAME = 'ea_nav'
TOPIC_RGB = 'camera/color/image_raw'
TOPIC_RGB_COMPRESSED = 'camera/color/image_raw/compressed'
TOPIC_DEPTH = 'camera/depth/image_rect_raw'
TOPIC_CAMERA_INFO = 'camera/color/camera_info'
TOPIC_ODOM = 'odom'
TOPIC_GOAL = 'goal_pose'
TOPIC_CMD_VEL = 'cmd_vel'
TOPIC_PLAN = '~/plan'
TOPIC_MARKERS = '~/markers'
TOPIC_DIAGNOSTICS = '/diagnostics'
BASE_FRAMES = ('base_link', 'base_footprint')
DIAGNOSTIC_NAME = 'ea_nav: policy'
MALFORMED_LOG_PERIOD_S = 2.0  # per topic, so a burst of bad messages cannot flood the log
_LATENCY_WINDOW = 200  # ticks kept for the diagnostics' latency percentiles
# Callbacks read the clock under the state lock, so the readings they compare are ordered; a
# step back larger than this is a real jump (a bag loop, a simulator reset), not clock jitter.
TIME_JUMP_MIN_S = 0.001


class StartupError(RuntimeError):
    """The node cannot start (bad parameter, missing or incompatible checkpoint, no CUDA)."""


def load_policy(settings: NodeSettings):
    """Load ``settings.checkpoint`` on ``settings.device``; returns (policy, metadata).

    Raises :class:`StartupError` with one line saying what is wrong and what to do.
    """
    path = Path(settings.checkpoint).expanduser()
    if not path.is_file():
        raise StartupError(
            f'parameter checkpoint: {path} does not exist; pass -p checkpoint:=<file>.safetensors '
            '(create an untrained one with python -m ea_nav_core.checkpoints.make_untrained)'
        )
    import torch

    if settings.device.startswith('cuda') and not torch.cuda.is_available():
        raise StartupError(
            f'parameter device: {settings.device!r} requested but CUDA is not '
            'available to torch here; use -p device:=cpu'
        )
    from ea_nav_core.model.checkpoint import read_metadata
    from ea_nav_core.policy import CheckpointError, Policy

    try:
        metadata = read_metadata(path)
        policy = Policy.load(str(path), device=settings.device)
    except (CheckpointError, ValueError, OSError, RuntimeError, KeyError) as exc:
        detail = ' '.join(str(exc).split()) or type(exc).__name__
        raise StartupError(f'parameter checkpoint: {path} cannot be loaded: {detail}') from None
    return policy, metadata


@dataclass
class _Topic:
    """What the node knows about one input topic."""

    name: str
    stamp_ns: int | None = None  # header stamp of the last good message
    received: int = 0  # messages seen (good or malformed)
    malformed: int = 0
    malformed_reason: str | None = None  # set while the last message was malformed
    last_log_s: float = -math.inf


def _stamp_ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _time_msg(ns: int) -> TimeMsg:
    return TimeMsg(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))


def _yaw_to_quaternion(yaw: float):
    return 0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw)


def _odom_to_base(goal_odom_xy, pose) -> np.ndarray:
    """Express an odom-frame point in the base frame of ``pose`` = (x, y, yaw)."""
    x, y, yaw = pose
    dx, dy = goal_odom_xy[0] - x, goal_odom_xy[1] - y
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([c * dx + s * dy, -s * dx + c * dy], dtype=np.float32)


def _base_to_odom(point_base_xy, pose) -> tuple[float, float]:
    x, y, yaw = pose
    c, s = math.cos(yaw), math.sin(yaw)
    return (
        x + c * point_base_xy[0] - s * point_base_xy[1],
        y + s * point_base_xy[0] + c * point_base_xy[1],
    )


def _distance_colour(distance_m: float, risk_threshold_m: float) -> ColorRGBA:
    """Red at or below zero clearance, yellow at the risk threshold, green at twice it."""
    scale = max(risk_threshold_m, 1e-3)
    t = float(np.clip(distance_m / (2.0 * scale), 0.0, 1.0)) if math.isfinite(distance_m) else 0.0
    red = 1.0 if t < 0.5 else 2.0 * (1.0 - t)
    green = 2.0 * t if t < 0.5 else 1.0
    return ColorRGBA(r=red, g=green, b=0.0, a=1.0)


class EANavNode(Node):
    """The ea_nav node. ``policy``: an object with ``reset()`` and ``step(...)`` as
    ``ea_nav_core.policy.Policy``; ``None`` loads the ``checkpoint`` parameter."""

    def __init__(self, *, policy=None, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        try:
            self._settings: NodeSettings = declare_parameters(self)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        settings = self._settings
        if policy is None:
            policy, metadata = load_policy(settings)
            if str(metadata.get('trained', 'true')).lower() in ('false', '0', 'no'):
                self.get_logger().warn(
                    f'checkpoint {settings.checkpoint} is UNTRAINED (metadata trained=false): '
                    'the robot will move, but not towards the goal in any useful way'
                )
        self._policy = policy
        try:  # after the policy: its default is the checkpoint's calibrated tau
            self._settings = declare_correction_threshold(
                self, self._settings, getattr(policy, 'correction_threshold', 0.5)
            )
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        settings = self._settings

        self._lock = threading.Lock()
        self._pairer = RgbDepthPairer(settings.sync_slop)
        rgb_topic = TOPIC_RGB_COMPRESSED if settings.rgb_compressed else TOPIC_RGB
        self._topics = {
            name: _Topic(name)
            for name in (rgb_topic, TOPIC_DEPTH, TOPIC_CAMERA_INFO, TOPIC_ODOM, TOPIC_GOAL)
        }
        self._rgb_topic = rgb_topic
        self._pose: tuple[float, float, float] | None = None  # odom frame (x, y, yaw)
        self._start_pose: tuple[float, float, float] | None = None
        self._odom_frame = 'odom'
        self._base_frame = 'base_link'
        self._goal_odom: tuple[float, float] | None = None
        self._goal_base: np.ndarray | None = None
        self._goal_from_param_pending = settings.goal is not None
        self._goal_reached = False
        self._reset_policy = False  # set by callbacks, done by the control tick
        self._intrinsics: np.ndarray | None = None
        self._last_now_ns: int | None = None
        self._time_jumps = 0
        self._time_jump_note: str | None = None
        self._watchdog = TickWatchdog(settings.tick_deadline_s)
        self._watchdog_reason: str | None = None
        self._tick_latencies_s: deque[float] = deque(maxlen=_LATENCY_WINDOW)
        self._frame_latencies_s: deque[float] = deque(maxlen=_LATENCY_WINDOW)
        self._busy = 0  # timer callbacks running now (stop() waits for them)
        self._stopping = False
        self.tick_count = 0  # completed control ticks (replay waits on this)
        self.commands_published = 0
        self.last_command: tuple[float, float] = (0.0, 0.0)
        self.last_plan = None
        self.last_state = 'starting'

        self._sensor_group = ReentrantCallbackGroup()  # callbacks only touch state under lock
        self._control_group = ReentrantCallbackGroup()  # overlap prevented by _tick_lock
        self._watchdog_group = MutuallyExclusiveCallbackGroup()
        self._tick_lock = threading.Lock()
        self.ticks_skipped = 0  # timer calls that found the previous tick still running

        # No QoS event handlers (ea_nav_ros.events says why).
        quiet_pub = QUIET_PUB
        quiet_sub = QUIET_SUB['event_callbacks']
        cmd_type = TwistStamped if settings.cmd_vel_stamped else Twist
        self._cmd_pub = self.create_publisher(cmd_type, TOPIC_CMD_VEL, 10, **quiet_pub)
        self._plan_pub = self.create_publisher(PathMsg, TOPIC_PLAN, 10, **quiet_pub)
        self._marker_pub = self.create_publisher(MarkerArray, TOPIC_MARKERS, 10, **quiet_pub)
        self._diag_pub = self.create_publisher(DiagnosticArray, TOPIC_DIAGNOSTICS, 10, **quiet_pub)

        rgb_type = CompressedImage if settings.rgb_compressed else Image
        sensor = dict(
            qos_profile=qos_profile_sensor_data,
            callback_group=self._sensor_group,
            event_callbacks=quiet_sub,
        )
        subscriptions = [
            self.create_subscription(rgb_type, rgb_topic, self._on_rgb, **sensor),
            self.create_subscription(Image, TOPIC_DEPTH, self._on_depth, **sensor),
            self.create_subscription(
                CameraInfo, TOPIC_CAMERA_INFO, self._on_camera_info, **sensor
            ),
            self.create_subscription(Odometry, TOPIC_ODOM, self._on_odometry, **sensor),
            self.create_subscription(
                PoseStamped,
                TOPIC_GOAL,
                self._on_goal_pose,
                10,
                callback_group=self._sensor_group,
                event_callbacks=quiet_sub,
            ),
        ]
        # resolved name (after remapping) -> the relative name used by received_count()
        self.input_topics = {
            sub.topic_name: name
            for sub, name in zip(
                subscriptions, (rgb_topic, TOPIC_DEPTH, TOPIC_CAMERA_INFO, TOPIC_ODOM, TOPIC_GOAL)
            )
        }

        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)

        # rclpy converts the period the same way; the replay steps /clock by this many ns.
        self.control_period_ns = int(settings.control_period_s * 1e9)
        self._control_timer = self.create_timer(
            settings.control_period_s, self._on_control_tick, callback_group=self._control_group
        )
        self._watchdog_timer = self.create_timer(
            settings.control_period_s / 2.0, self._on_watchdog, callback_group=self._watchdog_group
        )
        body = settings.embodiment
        self.get_logger().info(
            f'ea_nav ready: robot={settings.robot} body L={body.length:.3f} W={body.width:.3f} '
            f'H={body.height:.3f} P_max={body.max_traversable_height:.3f} m, '
            f'v<={settings.max_linear_speed} m/s, w<={settings.max_angular_speed} rad/s, '
            f'{settings.control_rate_hz} Hz on {settings.device}, rgb from {rgb_topic}'
        )

    # ------------------------------------------------------------------ read-only views
    @property
    def settings(self) -> NodeSettings:
        return self._settings

    def received_count(self, topic: str) -> int:
        """Messages handled on an input topic (its relative name), good or malformed."""
        with self._lock:
            return self._topics[topic].received

    @property
    def output_publishers(self) -> dict:
        """'cmd_vel', 'plan', 'markers', 'diagnostics' -> the node's publishers (replay)."""
        return {
            'cmd_vel': self._cmd_pub,
            'plan': self._plan_pub,
            'markers': self._marker_pub,
            'diagnostics': self._diag_pub,
        }

    @property
    def rgb_topic(self) -> str:
        return self._rgb_topic

    @property
    def goal_odom(self) -> tuple[float, float] | None:
        with self._lock:
            return self._goal_odom

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, parameters) -> SetParametersResult:
        try:
            validate_update(self._settings, {p.name: p.value for p in parameters})
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        updates = {p.name: p.value for p in parameters}
        new = validate_update(self._settings, updates)
        with self._lock:
            self._settings = new
            self._pairer.slop_s = new.sync_slop
            self._watchdog.deadline_s = new.tick_deadline_s
            if 'goal' in updates and new.goal is not None:
                self._goal_from_param_pending = True
                self._place_param_goal_locked()
        changed = ', '.join(f'{name}={value!r}' for name, value in updates.items())
        self.get_logger().info(f'parameters updated, effective next tick: {changed}')

    # ------------------------------------------------------------------ input callbacks
    def _note_time_locked(self, now_ns: int) -> None:
        """Reset history and buffers when the node clock goes backwards (a bag loop)."""
        last = self._last_now_ns
        self._last_now_ns = now_ns if last is None else max(now_ns, last)
        if last is None or last - now_ns <= TIME_JUMP_MIN_S * 1e9:
            return
        self._last_now_ns = now_ns
        self._time_jumps += 1
        jump_s = (last - now_ns) * 1e-9
        self._time_jump_note = (
            f'clock jumped back {jump_s:.3f} s (bag loop?): policy history, '
            'RGB/depth sync and odometry reset'
        )
        self._pairer.reset()
        self._pose = None
        for topic in self._topics.values():
            topic.stamp_ns = None
        self._watchdog.reset()
        self._reset_policy = True  # done by the tick thread, never during a step
        self.get_logger().warn(self._time_jump_note)

    def _malformed(self, topic: _Topic, exc: Exception) -> None:
        reason = ' '.join(str(exc).split()) or type(exc).__name__
        with self._lock:
            topic.received += 1
            topic.malformed += 1
            topic.malformed_reason = reason
            now_s = time.monotonic()
            if now_s - topic.last_log_s < MALFORMED_LOG_PERIOD_S:
                return
            topic.last_log_s = now_s
            count = topic.malformed
        self.get_logger().warn(
            f'malformed message on {topic.name} ({count} so far): {reason}; '
            'publishing zero velocity until a good one arrives'
        )

    def _on_image(self, msg, topic_name: str, decode, add) -> None:
        topic = self._topics[topic_name]
        try:
            data = decode(msg)
            stamp = _stamp_ns(msg.header.stamp)
        except Exception as exc:  # AdapterError; anything else must not kill the node either
            self._malformed(topic, exc)
            return
        frame = Frame(stamp, time.monotonic_ns(), data)
        with self._lock:
            now_ns = self.get_clock().now().nanoseconds  # read under the lock: see TIME_JUMP_MIN_S
            self._note_time_locked(now_ns)
            add(frame)  # the pairer itself never lets an older frame replace a newer pair
            if self._in_order_locked(topic, stamp):
                topic.stamp_ns = stamp
            topic.malformed_reason = None
            topic.received += 1

    def _on_rgb(self, msg) -> None:
        from msg_adapters import image_to_rgb

        self._on_image(msg, self._rgb_topic, image_to_rgb, self._pairer.add_rgb)

    def _on_depth(self, msg) -> None:
        from msg_adapters import image_to_depth

        self._on_image(msg, TOPIC_DEPTH, image_to_depth, self._pairer.add_depth)

    def _on_camera_info(self, msg: CameraInfo) -> None:
        from msg_adapters import camera_info_to_intrinsics

        topic = self._topics[TOPIC_CAMERA_INFO]
        try:
            intrinsics = camera_info_to_intrinsics(msg)
        except Exception as exc:
            self._malformed(topic, exc)
            return
        with self._lock:
            self._intrinsics = intrinsics
            topic.stamp_ns = _stamp_ns(msg.header.stamp)
            topic.malformed_reason = None
            topic.received += 1

    def _on_odometry(self, msg: Odometry) -> None:
        from msg_adapters import odometry_to_pose2d

        topic = self._topics[TOPIC_ODOM]
        try:
            pose = tuple(float(v) for v in odometry_to_pose2d(msg))
            if not all(math.isfinite(v) for v in pose):
                raise ValueError(f'pose.pose must be finite, got (x, y, yaw) = {pose}')
            stamp = _stamp_ns(msg.header.stamp)
        except Exception as exc:
            self._malformed(topic, exc)
            return
        with self._lock:
            now_ns = self.get_clock().now().nanoseconds  # read under the lock: see TIME_JUMP_MIN_S
            self._note_time_locked(now_ns)
            if not self._in_order_locked(topic, stamp):
                topic.received += 1  # overtaken by a newer message in another thread: drop
                return
            self._pose = pose
            if msg.header.frame_id:
                self._odom_frame = msg.header.frame_id
            if msg.child_frame_id:
                self._base_frame = msg.child_frame_id
            if self._start_pose is None:
                self._start_pose = pose
            self._place_param_goal_locked()
            if self._goal_odom is not None:
                self._goal_base = _odom_to_base(self._goal_odom, pose)
            topic.stamp_ns = stamp
            topic.malformed_reason = None
            topic.received += 1

    def _in_order_locked(self, topic: _Topic, stamp_ns: int) -> bool:
        """False for a message a little older than the newest one seen (reentrant callbacks
        can finish out of order); a jump back beyond sensor_timeout is a new timeline."""
        if topic.stamp_ns is None or stamp_ns >= topic.stamp_ns:
            return True
        return topic.stamp_ns - stamp_ns > self._settings.sensor_timeout * 1e9

    def _place_param_goal_locked(self) -> None:
        goal = self._settings.goal
        if not self._goal_from_param_pending or goal is None or self._start_pose is None:
            return
        self._goal_from_param_pending = False
        self._set_goal_locked(_base_to_odom(goal, self._start_pose), 'parameter goal')

    def _set_goal_locked(self, goal_odom: tuple[float, float], source: str) -> None:
        self._goal_odom = (float(goal_odom[0]), float(goal_odom[1]))
        self._goal_base = (
            _odom_to_base(self._goal_odom, self._pose) if self._pose is not None else None
        )
        self._goal_reached = False
        self._reset_policy = True
        self.get_logger().info(
            f'new goal from {source}: ({self._goal_odom[0]:.3f}, '
            f'{self._goal_odom[1]:.3f}) m in {self._odom_frame}'
        )

    def _on_goal_pose(self, msg: PoseStamped) -> None:
        topic = self._topics[TOPIC_GOAL]
        frame = msg.header.frame_id
        x, y = float(msg.pose.position.x), float(msg.pose.position.y)
        with self._lock:
            topic.received += 1
            if not (math.isfinite(x) and math.isfinite(y)):
                reason = f'goal_pose rejected: pose.position is not finite ({x}, {y})'
            elif frame in ('odom', self._odom_frame):
                self._set_goal_locked((x, y), f'goal_pose in {frame}')
                return
            elif frame in (*BASE_FRAMES, self._base_frame):
                if self._pose is None:
                    reason = (
                        f'goal_pose rejected: frame {frame!r} is the base frame but no '
                        f'odometry has arrived on {TOPIC_ODOM} to place it in odom'
                    )
                else:
                    self._set_goal_locked(
                        _base_to_odom((x, y), self._pose), f'goal_pose in {frame}'
                    )
                    return
            else:
                reason = (
                    f'goal_pose rejected: unknown frame {frame!r}; send it in '
                    f'{self._odom_frame!r} or {self._base_frame!r} (no TF lookup here)'
                )
            topic.malformed += 1
        self.get_logger().warn(f'{reason}; keeping the previous goal')

    # ------------------------------------------------------------------ control
    def _stale_reasons_locked(self, now_ns: int, settings: NodeSettings) -> list[str]:
        reasons = []
        for name in (self._rgb_topic, TOPIC_DEPTH, TOPIC_ODOM, TOPIC_CAMERA_INFO):
            topic = self._topics[name]
            if topic.malformed_reason is not None:
                reasons.append(f'{name} malformed: {topic.malformed_reason}')
            elif name == TOPIC_CAMERA_INFO:
                continue  # camera info is optional; only a malformed one stops the robot
            elif topic.stamp_ns is None:
                reasons.append(f'{name} missing (nothing received)')
            else:
                age_s = (now_ns - topic.stamp_ns) * 1e-9
                if abs(age_s) > settings.sensor_timeout:
                    word = 'stale' if age_s > 0 else 'stamped in the future'
                    reasons.append(
                        f'{name} {word}: age {age_s:.3f} s > sensor_timeout '
                        f'{settings.sensor_timeout:.3f} s'
                    )
        if not reasons and self._pairer.pair is None:
            reasons.append(f'no RGB/depth pair within sync_slop {settings.sync_slop:.3f} s')
        return reasons

    def _ages_locked(self, now_ns: int) -> dict[str, str]:
        ages = {}
        for name, topic in self._topics.items():
            if name == TOPIC_GOAL:
                continue
            ages[f'age_s.{name}'] = (
                'missing' if topic.stamp_ns is None else f'{(now_ns - topic.stamp_ns) * 1e-9:.3f}'
            )
        return ages

    def _enter_timer(self) -> bool:
        with self._lock:
            if self._stopping:
                return False
            self._busy += 1
            return True

    def _leave_timer(self) -> None:
        with self._lock:
            self._busy -= 1

    def stop(self, timeout_s: float = 2.0) -> bool:
        """Make the control and watchdog timers inert and wait (bounded) for a running one.

        Call before shutting the executor down, so that no tick publishes into a context that
        is going away. Returns False when a callback was still running after ``timeout_s``.
        """
        with self._lock:
            self._stopping = True  # the timers keep firing but return at once (cancelling
            # them here races the executor, which then fails calling a cancelled timer)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                if self._busy == 0:
                    return True
            time.sleep(0.005)
        return False

    def _on_control_tick(self) -> None:
        if not self._tick_lock.acquire(blocking=False):
            with self._lock:
                self.ticks_skipped += 1  # the previous tick still runs; the watchdog watches it
            return
        try:
            if not self._enter_timer():
                return
            try:
                self._control_tick()
            finally:
                self._leave_timer()
        finally:
            self._tick_lock.release()

    def _control_tick(self) -> None:
        wall_start = time.perf_counter()
        with self._lock:
            now_ns = self.get_clock().now().nanoseconds  # read under the lock: see TIME_JUMP_MIN_S
            self._note_time_locked(now_ns)
            settings = self._settings
            reasons = self._stale_reasons_locked(now_ns, settings)
            ages = self._ages_locked(now_ns)
            pair = self._pairer.pair
            goal_base = None if self._goal_base is None else self._goal_base.copy()
            time_jump_note, self._time_jump_note = self._time_jump_note, None
            reset_policy, self._reset_policy = self._reset_policy, False
            base_frame = self._base_frame
        self._watchdog.tick_started(now_ns)
        if reset_policy:
            self._policy.reset()
        level, state, message, plan = DiagnosticStatus.OK, 'driving', 'driving to the goal', None
        cmd = (0.0, 0.0)
        if reasons:
            level, state, message = DiagnosticStatus.WARN, 'inputs_bad', '; '.join(reasons)
        elif goal_base is None:
            state, message = 'waiting_for_goal', 'no goal: publish goal_pose or set goal'
        elif float(np.hypot(*goal_base)) <= settings.goal_tolerance:
            state = 'goal_reached'
            message = (
                f'goal reached: {float(np.hypot(*goal_base)):.3f} m <= goal_tolerance '
                f'{settings.goal_tolerance:.3f} m; waiting for a new goal'
            )
            with self._lock:
                if not self._goal_reached:
                    self.get_logger().info(message)
                self._goal_reached = True
        else:
            try:
                plan = self._policy.step(
                    pair.rgb.data,
                    pair.depth.data,
                    goal_base,
                    settings.embodiment,
                    pair.stamp_ns * 1e-9,
                    use_correction=settings.use_correction,
                    risk_threshold=settings.risk_threshold,
                    correction_threshold=settings.correction_threshold,
                    max_linear_speed=settings.max_linear_speed,
                    max_angular_speed=settings.max_angular_speed,
                )
            except Exception as exc:  # a failing model must stop the robot, not the node
                level, state = DiagnosticStatus.ERROR, 'policy_error'
                message = f'Policy.step failed: {type(exc).__name__}: {exc}; zero velocity'
                self.get_logger().error(message, throttle_duration_sec=5.0)
            else:
                cmd, state, message, level = self._command_from_plan(plan, settings)
        if time_jump_note is not None:
            message = f'{time_jump_note}; {message}'
            level = max(level, DiagnosticStatus.WARN)
        overran = self._watchdog.tick_finished(self.get_clock().now().nanoseconds)
        if overran:
            cmd = (0.0, 0.0)
            state, level = 'watchdog_stop', DiagnosticStatus.WARN
            message = f'{self._watchdog_reason or "tick overran"}; its command was dropped'
        self._publish_cmd(cmd, now_ns, base_frame)
        tick_s = time.perf_counter() - wall_start
        frame_latency_s = None
        if pair is not None and plan is not None:
            frame_latency_s = (time.monotonic_ns() - pair.newest_arrival_ns) * 1e-9
        if plan is not None:
            self._publish_plan(plan, now_ns, base_frame, settings)
        values = dict(ages)
        values.update(self._plan_values(plan, cmd, state, tick_s, frame_latency_s, settings))
        self._publish_diagnostics(level, message, values, now_ns)
        with self._lock:
            self._tick_latencies_s.append(tick_s)
            if frame_latency_s is not None:
                self._frame_latencies_s.append(frame_latency_s)
            self.last_plan = plan
            self.last_state = state
            self.tick_count += 1

    def _command_from_plan(self, plan, settings: NodeSettings):
        v, w = (float(plan.cmd[0]), float(plan.cmd[1]))
        if not (math.isfinite(v) and math.isfinite(w)):
            return (
                (0.0, 0.0),
                'policy_error',
                f'policy returned a non-finite command ({v}, {w})',
                DiagnosticStatus.ERROR,
            )
        level, state, message = DiagnosticStatus.OK, 'driving', 'driving to the goal'
        if not bool(getattr(plan, 'history_full', True)):
            return (
                (0.0, 0.0),
                'history_filling',
                'holding still until the k-frame history is full',
                level,
            )
        no_feasible = bool(plan.risky) and settings.use_correction and plan.correction_deg is None
        if no_feasible:
            v = 0.0  # turning on the spot stays allowed; forward motion does not
            level, state = DiagnosticStatus.WARN, 'blocked'
            message = 'risky plan and no feasible correction bin: no forward motion'
        elif bool(getattr(plan, 'stopped', False)):
            v, w = 0.0, 0.0
            level, state, message = DiagnosticStatus.WARN, 'stopped', 'policy stopped the robot'
        elif plan.risky and plan.correction_deg is not None:
            state = 'correcting'
            message = f'risky plan corrected by {plan.correction_deg:+.0f} deg'
        elif plan.risky:
            state, message = 'risky', 'risky plan, correction disabled (use_correction false)'
        v = float(np.clip(v, -settings.max_linear_speed, settings.max_linear_speed))
        w = float(np.clip(w, -settings.max_angular_speed, settings.max_angular_speed))
        return (v, w), state, message, level

    def _plan_values(self, plan, cmd, state, tick_s, frame_latency_s, settings):
        with self._lock:
            lat = sorted(self._tick_latencies_s)
            frame_lat = sorted(self._frame_latencies_s)
            intrinsics = self._intrinsics
            time_jumps = self._time_jumps
            watchdog_trips = self._watchdog.trips
            goal_base = None if self._goal_base is None else self._goal_base.copy()
        values = {
            'state': state,
            'cmd.linear_x_mps': f'{cmd[0]:.6f}',
            'cmd.angular_z_radps': f'{cmd[1]:.6f}',
            'tick_latency_s': f'{tick_s:.6f}',
            'tick_latency_p50_s': f'{lat[len(lat) // 2]:.6f}' if lat else 'n/a',
            'frame_to_cmd_latency_s': (
                'n/a' if frame_latency_s is None else f'{frame_latency_s:.6f}'
            ),
            'frame_to_cmd_latency_p50_s': (
                f'{frame_lat[len(frame_lat) // 2]:.6f}' if frame_lat else 'n/a'
            ),
            'camera_fx_fy_cx_cy_px': (
                'missing'
                if intrinsics is None
                else ' '.join(
                    f'{v:.1f}'
                    for v in (
                        intrinsics[0, 0],
                        intrinsics[1, 1],
                        intrinsics[0, 2],
                        intrinsics[1, 2],
                    )
                )
            ),
            'goal_distance_m': (
                'n/a' if goal_base is None else f'{float(np.hypot(*goal_base)):.3f}'
            ),
            'time_jumps': str(time_jumps),
            'watchdog_trips': str(watchdog_trips),
            'embodiment_m': ' '.join(f'{v:.3f}' for v in settings.embodiment.as_vector()),
        }
        if plan is not None:
            distances = np.asarray(plan.distances, dtype=np.float64).reshape(-1)
            values['policy_step_s'] = f'{float(getattr(plan, "tick_s", math.nan)):.6f}'
            values['risky'] = str(bool(plan.risky)).lower()
            values['min_predicted_distance_m'] = (
                f'{float(np.min(distances)):.4f}' if distances.size else 'n/a'
            )
            values['correction_deg'] = (
                'none' if plan.correction_deg is None else f'{float(plan.correction_deg):.1f}'
            )
        return values

    # ------------------------------------------------------------------ outputs
    def _publish_cmd(self, cmd, now_ns: int, base_frame: str) -> None:
        twist = Twist()
        twist.linear.x = float(cmd[0])
        twist.angular.z = float(cmd[1])
        if self._settings.cmd_vel_stamped:
            msg = TwistStamped()
            msg.header.stamp = _time_msg(now_ns)
            msg.header.frame_id = base_frame
            msg.twist = twist
        else:
            msg = twist
        self._cmd_pub.publish(msg)
        with self._lock:
            self.commands_published += 1
            self.last_command = (float(cmd[0]), float(cmd[1]))

    def publish_zero(self, reason: str) -> None:
        """Publish one zero command and a diagnostic saying why (watchdog, shutdown)."""
        now_ns = self.get_clock().now().nanoseconds
        self._publish_cmd((0.0, 0.0), now_ns, self._base_frame)
        self._publish_diagnostics(
            DiagnosticStatus.WARN,
            reason,
            {
                'state': 'stopped',
                'cmd.linear_x_mps': '0.000000',
                'cmd.angular_z_radps': '0.000000',
            },
            now_ns,
        )

    def _publish_plan(self, plan, now_ns: int, base_frame: str, settings: NodeSettings) -> None:
        """~/plan and ~/markers; each is built only when someone subscribes (saves ~1 ms)."""
        header = Header()
        header.stamp = _time_msg(now_ns)
        header.frame_id = base_frame
        waypoints = np.asarray(plan.waypoints, dtype=np.float64).reshape(-1, 2)
        if self._plan_pub.get_subscription_count() > 0:
            self._plan_pub.publish(self._path_msg(waypoints, header))
        if self._marker_pub.get_subscription_count() > 0:
            self._marker_pub.publish(self._marker_msg(plan, waypoints, header, settings))

    @staticmethod
    def _path_msg(waypoints: np.ndarray, header) -> PathMsg:
        path = PathMsg()
        path.header = header
        previous = np.zeros(2)
        for point in waypoints:
            pose = PoseStamped()
            pose.header = header
            pose.pose.position.x, pose.pose.position.y = float(point[0]), float(point[1])
            step = point - previous
            yaw = math.atan2(step[1], step[0]) if np.hypot(*step) > 1e-9 else 0.0
            o = pose.pose.orientation
            o.x, o.y, o.z, o.w = _yaw_to_quaternion(yaw)
            path.poses.append(pose)
            previous = point
        return path

    @staticmethod
    def _marker_msg(plan, waypoints: np.ndarray, header, settings: NodeSettings) -> MarkerArray:
        """Waypoints as spheres coloured by predicted clearance, the raw plan as a grey line."""
        distances = np.asarray(plan.distances, dtype=np.float64).reshape(-1)
        spheres = Marker()
        spheres.header = header
        spheres.ns, spheres.id = 'ea_nav_plan', 0
        spheres.type, spheres.action = Marker.SPHERE_LIST, Marker.ADD
        spheres.pose.orientation.w = 1.0
        spheres.scale.x = spheres.scale.y = spheres.scale.z = 0.06
        for i, point in enumerate(waypoints):
            spheres.points.append(Point(x=float(point[0]), y=float(point[1]), z=0.0))
            d = float(distances[i]) if i < distances.size else math.nan
            spheres.colors.append(_distance_colour(d, settings.risk_threshold))
        raw = Marker()
        raw.header = header
        raw.ns, raw.id = 'ea_nav_raw_plan', 1
        raw.type, raw.action = Marker.LINE_STRIP, Marker.ADD
        raw.pose.orientation.w = 1.0
        raw.scale.x = 0.02
        raw.color = ColorRGBA(r=0.6, g=0.6, b=0.6, a=0.8)
        raw.points.append(Point())
        for point in np.asarray(plan.raw_waypoints, dtype=np.float64).reshape(-1, 2):
            raw.points.append(Point(x=float(point[0]), y=float(point[1]), z=0.0))
        return MarkerArray(markers=[spheres, raw])

    def _publish_diagnostics(
        self, level, message: str, values: dict[str, str], now_ns: int
    ) -> None:
        status = DiagnosticStatus()
        status.level = bytes([int(level)]) if isinstance(level, int) else level
        status.name = DIAGNOSTIC_NAME
        status.hardware_id = self._settings.robot
        status.message = message
        status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
        array = DiagnosticArray()
        array.header.stamp = _time_msg(now_ns)
        array.status = [status]
        self._diag_pub.publish(array)

    # ------------------------------------------------------------------ watchdog
    def _on_watchdog(self) -> None:
        if not self._enter_timer():
            return
        try:
            reason = self._watchdog.check(self.get_clock().now().nanoseconds)
            if reason is None:
                return
            self._watchdog_reason = reason
            self.get_logger().error(f'watchdog: {reason}; publishing zero velocity')
            self.publish_zero(f'watchdog: {reason}; zero velocity published')
        finally:
            self._leave_timer()

    def stop_for_shutdown(self, timeout_s: float = 0.5) -> None:
        """Final zero command; waits (bounded) until reliable subscribers acknowledged it."""
        try:
            self.publish_zero('shutting down: final zero velocity')
            self._cmd_pub.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception as exc:  # a dead context must not turn shutdown into a traceback
            print(f'ea_nav: could not publish the final zero command: {exc}', file=sys.stderr)


def shutdown_executor(executor, timeout_s: float = 2.0) -> None:
    """Shut an executor down and wait for the callbacks it already dispatched.

    rclpy 7.1's ``Executor.shutdown`` returns without waiting for them, and a
    MultiThreadedExecutor's worker could then take from an entity that is being destroyed;
    its private thread pool is joined here when it has one.
    """
    executor.shutdown(timeout_sec=timeout_s)
    pool = getattr(executor, '_executor', None)
    if pool is not None:
        pool.shutdown(wait=True)


def _raise_keyboard_interrupt(signum, frame) -> None:
    raise KeyboardInterrupt


def main(args=None) -> int:
    """Console entry ``ea_nav_node``. Exit code 0 on Ctrl-C, 1 when the node cannot start."""
    # rclpy's own SIGINT handler would shut the context down before the final zero command
    # could be sent, so Ctrl-C and SIGTERM raise KeyboardInterrupt here instead.
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    signal.signal(signal.SIGTERM, _raise_keyboard_interrupt)
    try:
        node = EANavNode()
    except StartupError as exc:
        print(f'ea_nav: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0
    executor = MultiThreadedExecutor(num_threads=3)
    executor.add_node(node)
    try:
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
        node.stop(timeout_s=1.0)
        node.stop_for_shutdown()
        shutdown_executor(executor, timeout_s=1.0)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main())
