"""The ea_nav node: RGB-D + odometry + goal in, cmd_vel out, through ``ea_nav_core.policy``.

One class, :class:`EANavNode` (node name ``ea_nav``); all wiring is in ``__init__``. Topics and
parameters are docs/DESIGN.md's "The node". The node only connects ROS to the modules that hold
the roles (``ea_nav_ros/__init__.py`` lists them): params, startup, inputs, sync, goal,
decision (``ea_nav_core.control``), outputs, watchdog. Its callbacks are grouped by role in
mixins: ``input_callbacks`` (sensors and goal_pose), ``watchdog_callbacks`` (the wall-time
watchdog timer), ``robot_wiring`` (TF and the NavigateToPose action) and ``diagnostics`` (the
~1 Hz status); this file keeps start-up, parameters, the control tick and the outputs.
``_configure`` builds everything; ``ea_nav_ros.lifecycle_node`` calls it on configure.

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
Images are not decoded on the executor: their callbacks hand the message to one decoder thread
that keeps only the newest pending message per topic (``ea_nav_ros.decoding``), so decoding can
never starve the tick or the watchdog.

Safety: every control tick publishes exactly one command. What it is comes from
``ea_nav_core.control`` (the same decisions the closed-loop evaluation runs): zero whenever a
required input (RGB, depth, odometry) is missing, older than ``sensor_timeout`` or last arrived
malformed, when there is no goal or the goal is reached, while the policy's frame history fills
and when the policy fails; no forward motion when no correction is feasible (``Plan.stopped``).
The node adds what is about time and plausibility (README "Safety behaviour"): inputs that
decode but cannot be planned on (``ea_nav_ros.input_checks``: depth without a valid pixel,
frames stamped in the future, RGB/depth pairs that stopped forming or show different views,
odometry jumps, oversized images refused from their header) and a second publisher on cmd_vel
stop the robot with a WARN naming the cause; the watchdog runs on wall time (a steady-clock
timer) and publishes zero every control period while no tick completes (a hung model, a /clock
that stalled or never came); SIGINT or SIGTERM publish a final zero within a second, after
which nothing is published on cmd_vel, even when the process inherited SIGINT ignored
(``ea_nav_ros.shutdown``).
"""

from __future__ import annotations

import os
import sys

from ea_nav_ros import shutdown  # light (signal, threading): installed before torch loads

if __name__ == '__main__' or os.path.basename(sys.argv[0]) == 'ea_nav_node':
    shutdown.install()  # Ctrl-C is answered from the first line on (ea_nav_ros.shutdown)

import threading
import time

import numpy as np
import rclpy
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry
from rcl_interfaces.msg import SetParametersResult
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import qos_profile_sensor_data
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from ea_nav_core.control import Level, State
from ea_nav_core.heading_scan import HeadingScan
from ea_nav_ros import params, robot_params
from ea_nav_ros.decision import tick_decision
from ea_nav_ros.decoding import LatestDecoder
from ea_nav_ros.diagnostics import DiagnosticsReport, InputRates, StatusThrottle
from ea_nav_ros.goal import GoalTracker
from ea_nav_ros.guard_wiring import NodeGuard
from ea_nav_ros.input_callbacks import InputCallbacks
from ea_nav_ros.input_checks import (
    OdometryGuard,
    pair_problem,
)
from ea_nav_ros.inputs import ClockWatch, InputBook
from ea_nav_ros.outputs import STOP_VALUES, Latencies, NodeOutputs
from ea_nav_ros.params import NodeSettings, ParameterError
from ea_nav_ros.qos import QUIET_SUB
from ea_nav_ros.robot_wiring import RobotWiring
from ea_nav_ros.sim_time import use_quiet_time_source
from ea_nav_ros.spinning import TimerGate, spin, startup_failed
from ea_nav_ros.startup import StartupError, checkpoint_is_untrained, load_policy, ready_line
from ea_nav_ros.sync import RgbDepthPairer
from ea_nav_ros.watchdog import ClockStall, TickWatchdog
from ea_nav_ros.watchdog_callbacks import WatchdogCallbacks
from msg_adapters import (
    topics,
)

__all__ = ['EANavNode', 'main']


class EANavNode(InputCallbacks, WatchdogCallbacks, RobotWiring, DiagnosticsReport, Node):
    """The ea_nav node. ``policy``: an object with ``reset()`` and ``step(...)`` as
    ``ea_nav_core.policy.Policy``; ``None`` loads the ``checkpoint`` parameter."""

    MANAGED = False  # the lifecycle variant (ea_nav_ros.lifecycle_node) configures later

    def __init__(self, *, policy=None, watchdog_clock: str = 'wall', **node_kwargs) -> None:
        """``watchdog_clock``: 'wall' (the default, and what a robot needs: the watchdog sees a
        stalled /clock too) or 'node', only for a driver that steps the node clock tick by tick
        itself (the deterministic bag replay), so that a slow machine cannot change what it
        records."""
        if watchdog_clock not in ('wall', 'node'):
            raise ValueError(f"watchdog_clock must be 'wall' or 'node', got {watchdog_clock!r}")
        super().__init__(topics.NODE_NAME, **node_kwargs)
        use_quiet_time_source(self)  # use_sim_time without a busy /clock subscription
        self._wall_watchdog = watchdog_clock == 'wall'
        if not self.MANAGED:
            self._configure(policy)

    def _configure(self, policy=None) -> None:
        """Parameters, the policy, state, I/O and timers: the whole node (the lifecycle node's
        configure). A managed node starts inactive: its timers' gate closed, commands held."""
        settings = self._settings = self._declare(policy)
        try:  # TF, the goal topic, the NavigateToPose action (ea_nav_ros.robot_params)
            self._robot = robot_params.declare_robot_parameters(self)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        self._lock = threading.Lock()  # guards everything below that callbacks share
        self._inputs = InputBook(
            topics.TOPIC_RGB_COMPRESSED if settings.rgb_compressed else topics.TOPIC_RGB
        )
        self._pairer = RgbDepthPairer(settings.sync_slop)
        self._goal = GoalTracker(param_goal_pending=settings.goal is not None)
        self._clock_watch = ClockWatch()
        self._reset_policy = False  # set by callbacks, done by the control tick
        self._new_scan = False  # a new goal: the tick starts a new look-around (start_scan)
        self._scan: HeadingScan | None = None  # this goal's, None before the first goal
        self._intrinsics: np.ndarray | None = None
        self._camera_info_size: tuple[int, int] | None = None  # (width, height) of camera_info
        self._guard = NodeGuard()
        self._time_jump_note: str | None = None
        self._watchdog = TickWatchdog(
            settings.tick_deadline_s, self._watchdog_now() if self._wall_watchdog else None
        )
        self._watchdog_reason: str | None = None
        self._watchdog_zero_ns = 0  # wall time of the watchdog's last zero command
        self._clock_stall = ClockStall()
        self._odom_guard = OdometryGuard()
        self._cmd_vel_peers: str | None = None  # other cmd_vel publishers (a reason) or None
        self._peers_checked_ns = 0
        self._cmd_lock = threading.Lock()  # orders commands: nothing follows the final zero
        self._final_zero_sent = False
        self._held = self.MANAGED  # inactive: no command until activate (lifecycle_node)
        self._latencies = Latencies()
        self._rates = InputRates()  # arrival rates for /diagnostics (ea_nav_ros.diagnostics)
        self._status = StatusThrottle(self._robot.diagnostic_period, settings.control_period_s / 2)
        self._timer_gate = TimerGate()  # stop() closes it before the executor shuts down
        if self.MANAGED:
            self._timer_gate.stop(0.0)  # opened by activate
        self._tick_lock = threading.Lock()  # held by the running control tick
        self.tick_count = 0  # completed control ticks (replay waits on this)
        self.ticks_skipped = 0  # timer calls that found the previous tick still running
        self.commands_published = 0
        self.last_plan = None
        self.last_state = 'starting'

        self._outputs = NodeOutputs(
            self, cmd_vel_stamped=settings.cmd_vel_stamped, hardware_id=settings.robot
        )
        # images are decoded off the executor, newest per topic (ea_nav_ros.decoding)
        self._decoder = LatestDecoder(self._decode_image, self._image_dropped)
        self.input_topics = self._subscribe(settings)
        self._wire_robot(settings)
        self.add_on_set_parameters_callback(self._validate_parameters)
        self.add_post_set_parameters_callback(self._apply_parameters)
        # rclpy converts the period the same way; the replay steps /clock by this many ns.
        self.control_period_ns = int(settings.control_period_s * 1e9)
        self._control_timer = self.create_timer(
            settings.control_period_s,
            self._on_control_tick,
            callback_group=ReentrantCallbackGroup(),  # overlap prevented by _tick_lock
        )
        self._watchdog_timer = self.create_timer(
            settings.control_period_s / 2.0,
            self._on_watchdog,
            callback_group=MutuallyExclusiveCallbackGroup(),
            # wall time: it fires when /clock stalls or never comes (use_sim_time)
            clock=Clock(clock_type=ClockType.STEADY_TIME) if self._wall_watchdog else None,
        )
        self.get_logger().info(ready_line(settings, self._inputs.rgb_topic, self._policy))

    # ------------------------------------------------------------------ start-up
    def _declare(self, policy) -> NodeSettings:
        """Declare the parameters and load the policy (its tau is correction_threshold's
        default); raises StartupError with one line."""
        try:
            settings = params.declare_parameters(self)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None
        if policy is None:
            policy, metadata = load_policy(settings)
            if checkpoint_is_untrained(metadata):
                self.get_logger().warn(
                    f'checkpoint {settings.checkpoint} is UNTRAINED (metadata trained=false): '
                    'the robot will move, but not towards the goal in any useful way'
                )
        self._policy = policy
        default_tau = getattr(policy, 'correction_threshold', params.DEFAULT_CORRECTION_THRESHOLD)
        try:
            return params.declare_correction_threshold(self, settings, default_tau)
        except ParameterError as exc:
            raise StartupError(str(exc)) from None

    def _subscribe(self, settings: NodeSettings) -> dict[str, str]:
        """The input subscriptions (sensors: ``qos_profile_sensor_data``); returns resolved
        name (after remapping) -> the relative name used by :meth:`received_count`."""
        rgb = self._inputs.rgb_topic
        rgb_type = CompressedImage if settings.rgb_compressed else Image
        quiet = QUIET_SUB['event_callbacks']  # no QoS event handlers (ea_nav_ros.qos)
        group = ReentrantCallbackGroup()  # the callbacks only touch state under the lock
        subscriptions = {
            rgb: (rgb_type, self._on_rgb, qos_profile_sensor_data),
            topics.TOPIC_DEPTH: (Image, self._on_depth, qos_profile_sensor_data),
            topics.TOPIC_CAMERA_INFO: (CameraInfo, self._on_camera_info, qos_profile_sensor_data),
            topics.TOPIC_ODOM: (Odometry, self._on_odometry, qos_profile_sensor_data),
            topics.TOPIC_GOAL: (PoseStamped, self._on_goal_pose, 10),
        }
        if not self._robot.goal_topic:
            del subscriptions[topics.TOPIC_GOAL]  # goal_topic '' (beside Nav2's bt_navigator)
        topic_names = {topics.TOPIC_GOAL: self._robot.goal_topic}
        resolved = {}
        for name, (msg_type, callback, qos) in subscriptions.items():
            sub = self.create_subscription(
                msg_type,
                topic_names.get(name, name),
                callback,
                qos,
                callback_group=group,
                event_callbacks=quiet,
            )
            resolved[sub.topic_name] = name
        return resolved

    # ------------------------------------------------------------------ read-only views
    @property
    def settings(self) -> NodeSettings:
        return self._settings

    def received_count(self, topic: str) -> int:
        """Messages handled on an input topic (its relative name), good or malformed."""
        with self._lock:
            return self._inputs[topic].received

    @property
    def output_publishers(self) -> dict:
        """'cmd_vel', 'plan', 'markers', 'diagnostics' -> the node's publishers (replay)."""
        return self._outputs.publishers

    @property
    def goal_odom(self) -> tuple[float, float] | None:
        with self._lock:
            return self._goal.goal_odom

    # ------------------------------------------------------------------ parameters
    def _validate_parameters(self, parameters) -> SetParametersResult:
        try:
            params.validate_update(self._settings, {p.name: p.value for p in parameters})
        except (ValueError, TypeError) as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_parameters(self, parameters) -> None:
        updates = {p.name: p.value for p in parameters}
        new = params.validate_update(self._settings, updates)
        with self._lock:
            self._settings = new
            self._pairer.slop_s = new.sync_slop
            self._watchdog.deadline_s = new.tick_deadline_s
            if 'goal' in updates and new.goal is not None:
                self._new_goal_locked(self._goal.request_param_goal(new.goal))
        if 'goal' in updates and new.goal is not None and self._action is not None:
            self._action.superseded('the goal parameter')
        self._status.force()  # /diagnostics shows the new values on the next tick
        changed = ', '.join(f'{name}={value!r}' for name, value in updates.items())
        self.get_logger().info(f'parameters updated, effective next tick: {changed}')

    # ------------------------------------------------------------------ timers
    def stop(self, timeout_s: float = 2.0) -> bool:
        """Make the control and watchdog timers inert and wait (bounded) for a running one.

        Call before shutting the executor down, so that no tick publishes into a context that
        is going away. Returns False when a callback was still running after ``timeout_s``.
        """
        self._decoder.close(timeout_s)
        return self._timer_gate.stop(timeout_s)

    def _on_control_tick(self) -> None:
        if not self._tick_lock.acquire(blocking=False):
            with self._lock:
                self.ticks_skipped += 1  # the previous tick still runs; the watchdog watches it
            return
        try:
            if not self._timer_gate.enter():
                return
            try:
                self._control_tick()
            finally:
                self._timer_gate.leave()
        finally:
            self._tick_lock.release()

    # ------------------------------------------------------------------ control
    def _control_tick(self) -> None:
        wall_start = time.perf_counter()
        with self._lock:
            now_ns = self._note_time_locked()
            settings = self._settings
            reasons = self._inputs.stale_reasons(now_ns, settings, self._pairer.pair is not None)
            reasons = self._more_reasons_locked(reasons, now_ns, settings)
            tf_reason = self._goal.refresh(
                self._tf_tree, now_ns, self._robot.transform_tolerance
            )  # a goal in map, ...: placed through TF every tick
            if tf_reason is not None:
                reasons = [*reasons, tf_reason]
            mount_line = self._check_mount_locked()
            pose, odom_frame = self._goal.pose, self._goal.odom_frame
            ages = self._inputs.ages(now_ns)
            self._rates.note_inputs(now_ns, self._inputs, self.tick_count)
            pair = self._pairer.pair
            frame_pose = None if pair is None else self._goal.pose_at(pair.depth.stamp_ns)
            goal_base = None if self._goal.goal_base is None else self._goal.goal_base.copy()
            time_jump_note, self._time_jump_note = self._time_jump_note, None
            reset_policy, self._reset_policy = self._reset_policy, False
            new_scan, self._new_scan = self._new_scan, False
            base_frame = self._goal.base_frame
            intrinsics, info_size = self._intrinsics, self._camera_info_size
            mount = self._guard.mount_for(
                settings, self._mount.measured, self._mount.measured_forward_m
            )
        self._watchdog.tick_started(self._watchdog_now(now_ns))
        if mount_line is not None:
            log = self.get_logger()
            (log.warn if self._mount.differs else log.info)(mount_line)
        if reset_policy:
            self._policy.reset()
        if new_scan:
            period_s = settings.control_period_s
            self._scan = HeadingScan.for_limits(settings.max_angular_speed, period_s)
        if time_jump_note is not None:
            self._scan = None  # odometry was reset: the scan's yaw record no longer holds
        scan = self._scan if settings.start_scan else None
        yaw = None if pose is None else pose[2]
        decision, plan = tick_decision(self._policy, pair, goal_base, reasons, settings, scan, yaw)
        decision, guard_line = self._guard.apply(
            decision, pair, pose, settings, intrinsics, info_size, mount, frame_pose, now_ns
        )
        if guard_line is not None:
            self.get_logger().info(guard_line)
        cmd, state, level, message = decision.cmd, decision.state, decision.level, decision.reason
        if state == State.GOAL_REACHED:
            with self._lock:
                if not self._goal.reached:
                    self.get_logger().info(message)
                self._goal.reached = True
        elif state == State.POLICY_ERROR:
            self.get_logger().error(message, throttle_duration_sec=5.0)
        if time_jump_note is not None:
            message = f'{time_jump_note}; {message}'
            level = max(level, Level.WARN)
        if self._watchdog.tick_finished(self._watchdog_now()):
            cmd = (0.0, 0.0)
            state, level = 'watchdog_stop', Level.WARN
            message = f'{self._watchdog_reason or "tick overran"}; its command was dropped'
        if not self._publish_cmd(cmd, now_ns, base_frame):
            return  # the final zero went out: shutting down
        if self._action is not None:
            self._action.on_tick(state, message, goal_base, pose, odom_frame, now_ns)
        tick_s = time.perf_counter() - wall_start
        frame_latency_s = None
        if pair is not None and plan is not None:
            frame_latency_s = (time.monotonic_ns() - pair.newest_arrival_ns) * 1e-9
            self._outputs.publish_plan(plan, now_ns, base_frame, settings.risk_threshold)
        tick = (plan, cmd, tick_s, frame_latency_s)  # ~1 Hz, at once on a change:
        self._publish_status(level, state, message, now_ns, ages, tick)
        with self._lock:
            self._latencies.add(tick_s, frame_latency_s)
            self.last_plan = plan
            self.last_state = str(state)
            self.tick_count += 1

    def _more_reasons_locked(self, reasons: list[str], now_ns: int, settings) -> list[str]:
        """The stale reasons plus a frozen or mismatched RGB/depth pair and a second cmd_vel
        publisher (ea_nav_ros.input_checks)."""
        if not reasons:
            pairer = self._pairer
            problem = pair_problem(
                pairer.pair,
                now_ns,
                settings.sensor_timeout,
                settings.sync_slop,
                pairer.latest_rgb,
                pairer.latest_depth,
            )
            if problem is not None:
                reasons = [problem]
        if self._cmd_vel_peers is not None:
            reasons = [*reasons, self._cmd_vel_peers]
        return reasons

    # ------------------------------------------------------------------ outputs
    def _publish_cmd(self, cmd, now_ns, base_frame, final=False, hold=False) -> bool:
        """Publish ``cmd``; False (nothing sent) once the final zero went out, or while held
        (an inactive lifecycle node). ``final``: this is the final zero (it stays the last
        command, whatever a running tick does); ``hold``: nothing follows until activate."""
        with self._cmd_lock:
            if self._final_zero_sent or (self._held and not final):
                return False
            self._final_zero_sent, self._held = final, hold
            self._outputs.publish_cmd(cmd, now_ns, base_frame)
        with self._lock:
            self.commands_published += 1
        return True

    def publish_zero(self, reason: str, state='stopped', final=False, hold=False) -> None:
        """Publish one zero command and a diagnostic saying why (watchdog, shutdown,
        deactivate), that one at once when it is news (``StatusThrottle``)."""
        now_ns = self.get_clock().now().nanoseconds
        base = self._goal.base_frame
        if self._publish_cmd((0.0, 0.0), now_ns, base, final=final, hold=hold):
            due_ns = self._watchdog_now(now_ns)  # wall time: a /clock that stalled too
            if self._status.due(Level.WARN, state, reason, due_ns, force=final or hold):
                values = {**STOP_VALUES, 'state': state}
                self._outputs.publish_diagnostics(Level.WARN, reason, values, now_ns)

    def stop_for_shutdown(self, timeout_s: float = 0.5) -> None:
        """Final zero command (nothing is published on cmd_vel after it); waits (bounded) until
        reliable subscribers acknowledged it."""
        try:
            self.publish_zero('shutting down: final zero velocity', final=True)
            self._outputs.cmd_vel.wait_for_all_acked(Duration(nanoseconds=int(timeout_s * 1e9)))
        except Exception as exc:  # a dead context must not turn shutdown into a traceback
            print(f'ea_nav: could not publish the final zero command: {exc}', file=sys.stderr)


def main(args=None) -> int:
    """Console entry ``ea_nav_node``. Exit code 0 on Ctrl-C or SIGTERM, 1 when the node cannot
    start. Signals: ``ea_nav_ros.shutdown`` (rclpy's own SIGINT handler would shut the context
    down before the final zero command could be sent, so it is off)."""
    signals = shutdown.install()
    signals.enter(shutdown.Phase.STARTING)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = EANavNode()
        signals.enter(shutdown.Phase.RUNNING)
    except StartupError as exc:
        return startup_failed(topics.NODE_NAME, exc)
    except KeyboardInterrupt:
        print(
            f'{topics.NODE_NAME}: {signals.signal_name or "SIGINT"} during start-up, no command '
            'was published; exiting',
            file=sys.stderr,
        )
        rclpy.try_shutdown()
        return 0

    def final_zero() -> None:
        signals.enter(shutdown.Phase.STOPPING)
        node.stop_for_shutdown()  # first: no tick can publish after it
        node.stop(timeout_s=1.0)

    code = spin(node, num_threads=3, before_shutdown=final_zero, stop=signals.requested)
    busy = [t for t in threading.enumerate() if not t.daemon and t is not threading.main_thread()]
    if busy:  # a callback that never returns (a hung model): exit without joining it
        print(f'{topics.NODE_NAME}: a callback is still running; exiting', file=sys.stderr)
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)
    return code


if __name__ == '__main__':
    sys.exit(main())
