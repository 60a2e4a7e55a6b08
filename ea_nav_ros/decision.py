"""What one control tick decides, without ROS: ``ea_nav_core.control`` on the node's inputs.

The node calls :func:`tick_decision` every tick; ``tests/test_control.py`` feeds it and the
closed-loop evaluation's controller the same plans and checks that they command the same.
"""

from __future__ import annotations

from ea_nav_core.control import ControlDecision, ControlSettings, decide, plan_and_decide
from ea_nav_ros.params import NodeSettings
from ea_nav_ros.sync import FramePair

__all__ = ['control_settings', 'tick_decision']


def control_settings(settings: NodeSettings) -> ControlSettings:
    """The node's parameters that ``ea_nav_core.control`` decides with."""
    return ControlSettings(
        max_linear_speed=settings.max_linear_speed,
        max_angular_speed=settings.max_angular_speed,
        use_correction=settings.use_correction,
        goal_tolerance_m=settings.goal_tolerance,
        goal_capture_radius_m=settings.goal_capture_radius,
        correction_min_clearance_m=(
            None if settings.correction_min_clearance < 0 else settings.correction_min_clearance
        ),
        risk_speed_floor=None if settings.risk_speed_floor >= 1.0 else settings.risk_speed_floor,
        speed_lookahead_steps=settings.speed_lookahead_steps,
        risk_threshold_m=settings.risk_threshold,
        correction_threshold=settings.correction_threshold,
    )


def tick_decision(
    policy,
    pair: FramePair | None,
    goal_base,
    reasons: list[str],
    settings: NodeSettings,
    scan=None,
    yaw: float | None = None,
) -> tuple[ControlDecision, object | None]:
    """``ea_nav_core.control.plan_and_decide`` with ``policy.step`` on the RGB/depth ``pair``
    (stamp: the RGB frame's), ``goal_base`` (2,) [m] in the base frame and the ``reasons`` the
    inputs cannot be used. An exception from the policy stops the robot (zero, ERROR), not the
    node. ``scan`` (``ea_nav_core.heading_scan.HeadingScan``, with ``yaw`` the odometry yaw
    [rad]): looking around before driving, as in ``plan_and_decide``; None or no yaw: off.
    Returns (decision, plan or None)."""
    control = control_settings(settings)

    def step(**kwargs):
        return policy.step(
            pair.rgb.data,
            pair.depth.data,
            goal_base,
            settings.embodiment,
            pair.stamp_ns * 1e-9,
            **kwargs,
        )

    try:
        if scan is None or yaw is None:
            return plan_and_decide(step, goal_base, reasons, control)
        return plan_and_decide(step, goal_base, reasons, control, scan, yaw, policy.reset)
    except Exception as exc:  # a failing model must stop the robot, not the node
        message = f'Policy.step failed: {type(exc).__name__}: {exc}; zero velocity'
        return decide(None, goal_base, reasons, control, policy_error=message), None
