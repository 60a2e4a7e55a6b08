"""What the node publishes, and on which publishers: cmd_vel, ~/plan, ~/markers, /diagnostics.

Every message is built with ``msg_adapters.builders`` (the same builders the sim bridge and the
recorder use). The functions here are pure (plan in, message or values out) and are tested
without DDS; :class:`NodeOutputs` owns the four publishers.
"""

from __future__ import annotations

import math
from collections import deque

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist, TwistStamped
from nav_msgs.msg import Path as PathMsg
from visualization_msgs.msg import MarkerArray

from ea_nav_ros.qos import QUIET_PUB
from msg_adapters import builders
from msg_adapters.topics import (
    DIAGNOSTIC_NAME,
    PLAN_MARKER_NS,
    RAW_PLAN_MARKER_NS,
    TOPIC_CMD_VEL,
    TOPIC_DIAGNOSTICS,
    TOPIC_MARKERS,
    TOPIC_PLAN,
)

__all__ = [
    'RAW_PLAN_COLOUR',
    'Latencies',
    'STOP_VALUES',
    'NodeOutputs',
    'distance_colour',
    'plan_markers',
    'plan_path',
    'tick_values',
]

WAYPOINT_DIAMETER_M = 0.06
RAW_PLAN_WIDTH_M = 0.02
RAW_PLAN_COLOUR = (0.6, 0.6, 0.6, 0.8)  # grey, a little transparent
# the diagnostic values of a zero command published outside a tick (watchdog, shutdown)
STOP_VALUES = {
    'state': 'stopped',
    'cmd.linear_x_mps': '0.000000',
    'cmd.angular_z_radps': '0.000000',
}


def distance_colour(distance_m: float, risk_threshold_m: float) -> tuple[float, ...]:
    """(r, g, b, a) of a waypoint with predicted clearance ``distance_m`` [m]: red at or below
    zero clearance, yellow at the risk threshold, green at twice it (NaN: red)."""
    scale = max(risk_threshold_m, 1e-3)
    t = float(np.clip(distance_m / (2.0 * scale), 0.0, 1.0)) if math.isfinite(distance_m) else 0.0
    red = 1.0 if t < 0.5 else 2.0 * (1.0 - t)
    green = 2.0 * t if t < 0.5 else 1.0
    return red, green, 0.0, 1.0


def _waypoints(points) -> np.ndarray:
    return np.asarray(points, dtype=np.float64).reshape(-1, 2)


def plan_path(plan, stamp_ns: int, frame_id: str, types=None):
    """nav_msgs/Path of the plan's (corrected) waypoints in the base frame ``frame_id``; each
    pose heads the way it is reached from the robot at the origin."""
    return builders.path_msg(
        _waypoints(plan.waypoints), stamp_ns, frame_id, types, start_xy=(0.0, 0.0)
    )


def plan_markers(plan, stamp_ns: int, frame_id: str, risk_threshold_m: float, types=None):
    """MarkerArray: the waypoints as spheres coloured by predicted clearance
    (:func:`distance_colour`), and the raw plan as a grey line from the robot."""
    waypoints = _waypoints(plan.waypoints)
    distances = np.asarray(plan.distances, dtype=np.float64).reshape(-1)
    colours = [
        distance_colour(float(distances[i]) if i < distances.size else math.nan, risk_threshold_m)
        for i in range(len(waypoints))
    ]
    spheres = builders.sphere_list_marker(
        waypoints, colours, PLAN_MARKER_NS, 0, WAYPOINT_DIAMETER_M, stamp_ns, frame_id, types
    )
    raw = np.concatenate([np.zeros((1, 2)), _waypoints(plan.raw_waypoints)])
    line = builders.line_strip_marker(
        raw, RAW_PLAN_COLOUR, RAW_PLAN_MARKER_NS, 1, RAW_PLAN_WIDTH_M, stamp_ns, frame_id, types
    )
    return builders.marker_array([spheres, line], types)


class Latencies:
    """The last ``window`` tick latencies and frame-to-command latencies [s]."""

    def __init__(self, window: int = 200) -> None:
        self.tick_s: deque[float] = deque(maxlen=window)
        self.frame_to_cmd_s: deque[float] = deque(maxlen=window)

    def add(self, tick_s: float, frame_to_cmd_s: float | None) -> None:
        self.tick_s.append(tick_s)
        if frame_to_cmd_s is not None:
            self.frame_to_cmd_s.append(frame_to_cmd_s)


def _median(values) -> str:
    ordered = sorted(values)
    return f'{ordered[len(ordered) // 2]:.6f}' if ordered else 'n/a'


def tick_values(
    cmd,
    state: str,
    plan,
    *,
    tick_s: float,
    frame_latency_s: float | None,
    latencies: Latencies,
    intrinsics: np.ndarray | None,
    goal_base: np.ndarray | None,
    time_jumps: int,
    watchdog_trips: int,
    embodiment,
) -> dict[str, str]:
    """The key -> value pairs of one tick's diagnostic status (units in the keys)."""
    values = {
        'state': str(state),
        'cmd.linear_x_mps': f'{cmd[0]:.6f}',
        'cmd.angular_z_radps': f'{cmd[1]:.6f}',
        'tick_latency_s': f'{tick_s:.6f}',
        'tick_latency_p50_s': _median(latencies.tick_s),
        'frame_to_cmd_latency_s': 'n/a' if frame_latency_s is None else f'{frame_latency_s:.6f}',
        'frame_to_cmd_latency_p50_s': _median(latencies.frame_to_cmd_s),
        'camera_fx_fy_cx_cy_px': (
            'missing'
            if intrinsics is None
            else ' '.join(
                f'{v:.1f}'
                for v in (intrinsics[0, 0], intrinsics[1, 1], intrinsics[0, 2], intrinsics[1, 2])
            )
        ),
        'goal_distance_m': 'n/a' if goal_base is None else f'{float(np.hypot(*goal_base)):.3f}',
        'time_jumps': str(time_jumps),
        'watchdog_trips': str(watchdog_trips),
        'embodiment_m': ' '.join(f'{v:.3f}' for v in embodiment.as_vector()),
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


class NodeOutputs:
    """The node's publishers (no QoS event handlers: ``ea_nav_ros.qos`` says why)."""

    def __init__(self, node, *, cmd_vel_stamped: bool, hardware_id: str) -> None:
        self.stamped = cmd_vel_stamped
        self.hardware_id = hardware_id  # DiagnosticStatus.hardware_id: the robot profile
        cmd_type = TwistStamped if cmd_vel_stamped else Twist
        self.cmd_vel = node.create_publisher(cmd_type, TOPIC_CMD_VEL, 10, **QUIET_PUB)
        self.plan = node.create_publisher(PathMsg, TOPIC_PLAN, 10, **QUIET_PUB)
        self.markers = node.create_publisher(MarkerArray, TOPIC_MARKERS, 10, **QUIET_PUB)
        self.diagnostics = node.create_publisher(
            DiagnosticArray, TOPIC_DIAGNOSTICS, 10, **QUIET_PUB
        )

    @property
    def publishers(self) -> dict:
        """'cmd_vel', 'plan', 'markers', 'diagnostics' -> publisher."""
        return {
            'cmd_vel': self.cmd_vel,
            'plan': self.plan,
            'markers': self.markers,
            'diagnostics': self.diagnostics,
        }

    def publish_cmd(self, cmd, stamp_ns: int, base_frame: str) -> None:
        """One command (v [m/s], w [rad/s]): Twist, or TwistStamped in ``base_frame``."""
        v, w = float(cmd[0]), float(cmd[1])
        if self.stamped:
            msg = builders.twist_stamped(v, w, stamp_ns, base_frame)
        else:
            msg = builders.twist(v, w)
        self.cmd_vel.publish(msg)

    def publish_plan(self, plan, stamp_ns: int, base_frame: str, risk_threshold_m: float):
        """~/plan and ~/markers; each is built only when someone subscribes (saves ~1 ms)."""
        if self.plan.get_subscription_count() > 0:
            self.plan.publish(plan_path(plan, stamp_ns, base_frame))
        if self.markers.get_subscription_count() > 0:
            self.markers.publish(plan_markers(plan, stamp_ns, base_frame, risk_threshold_m))

    def publish_diagnostics(self, level, message: str, values: dict, stamp_ns: int) -> None:
        """One DiagnosticStatus named DIAGNOSTIC_NAME; ``level`` 0 OK, 1 WARN, 2 ERROR."""
        status = builders.diagnostic_status(
            int(level), DIAGNOSTIC_NAME, message, values, self.hardware_id
        )
        self.diagnostics.publish(builders.diagnostic_array([status], stamp_ns))
