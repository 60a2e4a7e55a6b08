"""Fault injection against the real ``ea_nav_node`` process over Fast DDS.

:class:`NodeProcess` starts the console script with parameters (stderr to a file, read back for
assertions); :class:`Rig` is the robot around it: a driver node that streams RGB, depth, camera
info and odometry at ``RATE_HZ`` from a thread, optionally its own /clock (sim time), and lets a
test replace what it publishes (``rig.fault = fn``). What is asserted is what a robot would see
on cmd_vel and /diagnostics, measured by :class:`Window`: the time from the fault to the first
zero command, the longest gap between commands, moving commands while the fault lasts, the
time to move again once it ends, the diagnostic level and text. Every measured case is kept in
``TIMINGS`` and printed at the end of the run (tests/faults/conftest.py).

The node runs the seeded untrained checkpoint: it commands motion in any scene once its frame
history is full, so "moving again" is a real recovery and a zero is a real stop.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from geometry_msgs.msg import Twist
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from test_node_support import IMAGE_SIZE, K, RobotDriver

from ea_nav_ros.qos import QUIET_PUB
from msg_adapters import (
    depth_to_image,
    intrinsics_to_camera_info,
    odometry,
    rgb_to_compressed,
    rgb_to_image,
)
from msg_adapters.stamps import ns_to_stamp

RATE_HZ = 15.0  # sensor rate of the rig
PERIOD_S = 0.1  # the node's control period (control_rate_hz 10)
NODE_EXE = Path(sys.executable).with_name('ea_nav_node')
# Thresholds for a loaded 2-core machine (CI, other jobs). Each still fails the misbehaviour
# the issue measured (seconds of driving on, gaps of 0.6-3.8 s, no command at all).
ARRIVAL_FAULT_S = 0.6  # a bad message is seen at arrival: zero by the next tick (0.1 s)
STALE_FAULT_S = 1.2  # stale or unpaired data: sensor_timeout (0.5 s) + a tick
WATCHDOG_FAULT_S = 0.8  # no tick (clock stalled): the watchdog deadline (0.3 s) + a check
MAX_GAP_S = 0.45  # commands every 0.1 s; 0.58 s was a starved watchdog in the issue
# no tick at all (clock faults): the watchdog's first zero comes after its deadline (0.3 s);
# before the fix there was no command at all
WATCHDOG_GAP_S = WATCHDOG_FAULT_S
RECOVERY_S = 4.0  # the k-frame history refills (0.6 s) on fresh data

TIMINGS: list[dict] = []


def record(case: str, **values) -> None:
    TIMINGS.append({'case': case, **values})


def node_env(domain: int) -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(domain),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
        OMP_NUM_THREADS='1',
        PYTHONUNBUFFERED='1',
    )
    return env


def node_command(params: dict | None = None, *extra: str) -> list[str]:
    exe = [str(NODE_EXE)] if NODE_EXE.exists() else [sys.executable, '-m', 'ea_nav_ros.node']
    args = []
    for name, value in (params or {}).items():
        text = str(value).lower() if isinstance(value, bool) else str(value)
        args += ['-p', f'{name}:={text}']
    return [*exe, '--ros-args', *args, *extra]


class NodeProcess:
    """``ea_nav_node`` as a process; ``stop()`` sends SIGINT and returns the exit code."""

    def __init__(self, domain: int, params: dict | None = None) -> None:
        self._log = tempfile.NamedTemporaryFile('w+', suffix='.log', delete=False)
        # faults, not the look-around before driving (start_scan; its own tests elsewhere)
        params = {'start_scan': False, **(params or {})}
        self.proc = subprocess.Popen(
            node_command(params),
            env=node_env(domain),
            stdout=self._log,
            stderr=subprocess.STDOUT,
            text=True,
        )

    def output(self) -> str:
        return Path(self._log.name).read_text(errors='replace')

    def alive(self) -> bool:
        return self.proc.poll() is None

    def sigint(self) -> float:
        """Send SIGINT; returns the monotonic time it was sent."""
        t = time.monotonic()
        self.proc.send_signal(signal.SIGINT)
        return t

    def wait(self, timeout_s: float = 10.0) -> int | None:
        try:
            return self.proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            return None

    def stop(self) -> int | None:
        if self.alive():
            self.sigint()
        code = self.wait(10.0)
        if code is None:
            self.proc.kill()
            self.proc.wait()
        self._log.close()
        os.unlink(self._log.name)
        return code


def good_messages(
    stamp_ns: int, rgb: np.ndarray, depth: np.ndarray, pose, compressed: bool = False
) -> dict:
    """What a healthy robot publishes at one instant (RobotDriver's scene)."""
    x, y, yaw = pose
    to_msg = rgb_to_compressed if compressed else rgb_to_image
    return {
        'rgb': to_msg(rgb, stamp_ns, 'camera_color_optical_frame'),
        'info': intrinsics_to_camera_info(
            K, IMAGE_SIZE, IMAGE_SIZE, stamp_ns, 'camera_color_optical_frame'
        ),
        'depth': depth_to_image(depth, stamp_ns, 'camera_depth_optical_frame'),
        'odom': odometry(x, y, yaw, 0.0, 0.0, stamp_ns),
    }


class Rig:
    """The robot around the node: sensors from a thread, commands and diagnostics back.

    ``fault``: None, or ``fn(stamp_ns, msgs) -> msgs`` applied to every publication (remove a
    key to stop that topic, replace a message to corrupt it). With ``sim_clock`` the rig
    publishes /clock (sim time = wall time since start + 100 s, unless ``clock_paused``) and
    stamps its messages with it.
    """

    def __init__(self, context, name: str = 'fault_rig', sim_clock: bool = False, **driver):
        self.driver = RobotDriver(context, name=name, **driver)
        self.node = self.driver.node
        self.fault = None
        self.sim_clock = sim_clock
        self.clock_paused = False
        self.clock_offset_ns = 0  # added to sim time (clock jumps)
        self._sim_ns = 100_000_000_000
        self._last_wall = time.monotonic()
        self._clock_pub = None
        if sim_clock:
            qos = QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT)
            self._clock_pub = self.node.create_publisher(Clock, '/clock', qos, **QUIET_PUB)
        self._running = False
        self._thread = threading.Thread(target=self._loop, daemon=True)
        self._pub_lock = threading.Lock()

    # ------------------------------------------------------------------ streaming
    def now_ns(self) -> int:
        if not self.sim_clock:
            return self.driver.now_ns()
        return self._sim_ns + self.clock_offset_ns

    def start(self) -> None:
        self._running = True
        self._thread.start()

    def close(self) -> None:
        self._running = False
        self._thread.join(2.0)

    def _tick_clock(self) -> None:
        wall = time.monotonic()
        if not self.clock_paused:
            self._sim_ns += int((wall - self._last_wall) * 1e9)
        self._last_wall = wall
        if not self.clock_paused:
            self._clock_pub.publish(Clock(clock=ns_to_stamp(self.now_ns())))

    def publish_once(self) -> None:
        with self._pub_lock:
            if self.sim_clock:
                self._tick_clock()
            stamp = self.now_ns()
            d = self.driver
            msgs = good_messages(stamp, d.rgb, d.depth, d.pose, d.compressed)
            if self.fault is not None:
                msgs = self.fault(stamp, msgs)
            pubs = {'rgb': d.rgb_pub, 'info': d.info_pub, 'depth': d.depth_pub, 'odom': d.odom_pub}
            for key, msg in msgs.items():
                pubs[key].publish(msg)

    def _loop(self) -> None:
        while self._running:
            t0 = time.monotonic()
            try:
                self.publish_once()
            except Exception as exc:  # a context going away at the end of a test
                if self._running:
                    print(f'rig: {exc!r}', file=sys.stderr)
            time.sleep(max(0.0, 1.0 / RATE_HZ - (time.monotonic() - t0)))

    # ------------------------------------------------------------------ observing
    def commands_since(self, t: float):
        return self.driver.commands_since(t)

    def wait_moving(self, timeout_s: float, since: float | None = None) -> float | None:
        """Monotonic time of the first moving command after ``since`` (default now), or None."""
        t0 = time.monotonic() if since is None else since
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            moving = [c for c in self.commands_since(t0) if c[1:] != (0.0, 0.0)]
            if moving:
                return moving[0][0]
            time.sleep(0.02)
        return None

    def send_goal(self, x: float = 3.0, y: float = 0.0) -> None:
        msg = self.driver
        msg.send_goal(x, y)

    def other_cmd_vel_publisher(self):
        return self.node.create_publisher(Twist, 'cmd_vel', 10, **QUIET_PUB)


@dataclass
class Window:
    """What the robot saw between ``t0`` (the fault starts) and ``t1`` (it ends)."""

    commands: list
    diagnostics: list
    t0: float
    t1: float
    stop_s: float | None = None  # fault -> first zero command
    moving_after_stop: list = field(default_factory=list)
    max_gap_s: float = 0.0

    @classmethod
    def of(cls, rig: Rig, t0: float, t1: float) -> Window:
        commands = [c for c in rig.commands_since(t0) if c[0] <= t1]
        diags = [d for d in rig.driver.diagnostics_since(t0) if d[0] <= t1]
        win = cls(commands, diags, t0, t1)
        zeros = [c for c in commands if c[1:] == (0.0, 0.0)]
        if zeros:
            win.stop_s = zeros[0][0] - t0
            win.moving_after_stop = [
                c for c in commands if c[0] > zeros[0][0] and c[1:] != (0.0, 0.0)
            ]
        times = [t0, *[c[0] for c in commands], t1]
        win.max_gap_s = max(b - a for a, b in zip(times, times[1:], strict=False))
        return win

    def warnings(self, text: str) -> list:
        """WARN-or-worse diagnostics whose message contains ``text``."""
        return [d for d in self.diagnostics if d[1] >= 1 and text in d[2]]

    def messages(self) -> list[str]:
        return sorted({d[2] for d in self.diagnostics})


def run_fault(
    rig: Rig,
    case: str,
    apply,
    undo,
    seconds: float,
    stop_within_s: float,
    warn_text: str,
    recover: bool = True,
    max_gap_s: float = MAX_GAP_S,
) -> Window:
    """Drive, inject (``apply()``), hold it for ``seconds``, end it (``undo()``), and check
    what a robot needs: a zero within ``stop_within_s``, no motion after it while the fault
    lasts, commands never more than ``max_gap_s`` apart, a WARN containing ``warn_text``, and
    (``recover``) motion again within ``RECOVERY_S``. Records the timings; returns the window."""
    assert rig.wait_moving(RECOVERY_S + 4.0) is not None, f'{case}: not driving before the fault'
    t0 = time.monotonic()
    apply()
    time.sleep(seconds)
    t1 = time.monotonic()
    undo()
    win = Window.of(rig, t0, t1)
    assert win.stop_s is not None, f'{case}: no zero command during the fault: {win.messages()}'
    assert win.stop_s <= stop_within_s, f'{case}: first zero {win.stop_s:.3f} s after the fault'
    assert not win.moving_after_stop, f'{case}: moved while the fault lasted'
    assert win.max_gap_s <= max_gap_s, f'{case}: {win.max_gap_s:.3f} s without a command'
    assert win.warnings(warn_text), f'{case}: no WARN with {warn_text!r}: {win.messages()}'
    recovery_s = None
    if recover:
        moved = rig.wait_moving(RECOVERY_S, since=t1)
        assert moved is not None, f'{case}: did not recover within {RECOVERY_S} s'
        recovery_s = moved - t1
    record(
        case,
        stop_s=round(win.stop_s, 3),
        max_gap_s=round(win.max_gap_s, 3),
        recovery_s=None if recovery_s is None else round(recovery_s, 3),
    )
    return win
