"""The node's parameters for running beside a real robot stack: TF, the goal topic, the action.

Declared by the node next to ``ea_nav_ros.params`` (docs/DESIGN.md, "Parameters"); all are
read-only (they choose subscriptions and servers at start-up).

=========================  ========================  ==========================================
parameter                  default                   meaning
=========================  ========================  ==========================================
``use_tf``                 true                      read ``/tf`` and ``/tf_static``: goals in
                                                     any frame TF connects (map, ...), the
                                                     camera mount check
``transform_tolerance``    1.0                       a dynamic TF edge older than this [s]
                                                     cannot place a goal (the robot stops)
``goal_topic``             ``goal_pose``             PoseStamped goals; empty: no subscription
                                                     (beside Nav2, whose bt_navigator also
                                                     listens on goal_pose)
``action_name``            ``~/navigate_to_pose``    nav2_msgs/action/NavigateToPose server;
                                                     empty: none. Private, so it never collides
                                                     with bt_navigator's ``navigate_to_pose``
``action_abort_timeout``   10.0                      an action goal is aborted after this long
                                                     [s] without progress (stale input, TF
                                                     missing, blocked, policy error)
``diagnostic_period``      1.0                       the /diagnostics status every this many
                                                     seconds [s], and at once when its level,
                                                     state or cause changes; 0: every tick
                                                     (the bag replay records each tick)
``camera_height``          -1.0                      the camera mount when TF has none: height
                                                     [m] of the camera above the base origin;
                                                     negative: unknown (no mount check)
``camera_pitch_deg``       0.0                       ... its pitch [deg], positive looks down
``camera_forward``         0.0                       ... its offset ahead of the base [m]
=========================  ========================  ==========================================

The trained mount the camera is compared with comes from the checkpoint's metadata
(``camera_height_m``, ``camera_pitch_deg``, ``camera_forward_m``: ``ea_nav_core.train``
writes them), else from the robot profile (``ea_nav_ros.tf.trained_mount``).
"""

from __future__ import annotations

from dataclasses import dataclass

from rcl_interfaces.msg import ParameterType

from ea_nav_ros.params import ParameterError, double_descriptor, plain_descriptor
from msg_adapters.topics import TOPIC_GOAL

__all__ = ['DEFAULT_ACTION_NAME', 'RobotSettings', 'declare_robot_parameters']

DEFAULT_ACTION_NAME = '~/navigate_to_pose'  # /ea_nav/navigate_to_pose; Nav2's is navigate_to_pose


@dataclass(frozen=True)
class RobotSettings:
    use_tf: bool
    transform_tolerance: float  # s
    goal_topic: str  # '' = off
    action_name: str  # '' = off
    action_abort_timeout: float  # s
    diagnostic_period: float = 1.0  # s; 0 = every tick
    camera_mount: tuple[float, float, float] | None = None  # (height m, pitch deg, forward m)


def _definitions():
    string, boolean = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL
    return {
        'use_tf': (
            True,
            plain_descriptor(
                'Read /tf and /tf_static: goals in any frame TF connects to odom or the base '
                '(map, ...), placed again every tick; the camera mount check.',
                boolean,
                read_only=True,
            ),
        ),
        'transform_tolerance': (
            1.0,
            double_descriptor(
                'A dynamic TF transform older than this [s] cannot place a goal; the robot '
                'stops with a warning naming the frames.',
                0.01,
                60.0,
                read_only=True,
            ),
        ),
        'goal_topic': (
            TOPIC_GOAL,
            plain_descriptor(
                'geometry_msgs/PoseStamped goal topic; empty: none (e.g. beside Nav2, whose '
                'bt_navigator also reads goal_pose).',
                string,
                read_only=True,
            ),
        ),
        'action_name': (
            DEFAULT_ACTION_NAME,
            plain_descriptor(
                'nav2_msgs/action/NavigateToPose server name; empty: none. The default is '
                "private (/ea_nav/navigate_to_pose) so it never collides with Nav2's.",
                string,
                read_only=True,
            ),
        ),
        'action_abort_timeout': (
            10.0,
            double_descriptor(
                'An action goal without progress (stale input, missing TF, blocked, policy '
                'error) for this long [s] is aborted.',
                0.1,
                3600.0,
                read_only=True,
            ),
        ),
        'diagnostic_period': (
            1.0,
            double_descriptor(
                'Publish the aggregated /diagnostics status every this many seconds [s], and '
                'at once when its level, state or cause changes; 0: every control tick.',
                0.0,
                60.0,
                read_only=True,
            ),
        ),
        'camera_height': (
            -1.0,
            double_descriptor(
                'Camera mount when no TF gives it: height [m] of the camera above the base '
                'origin; negative: unknown (no mount check without TF).',
                -1.0,
                5.0,
                read_only=True,
            ),
        ),
        'camera_pitch_deg': (
            0.0,
            double_descriptor(
                'Camera mount when no TF gives it: pitch [deg], positive looks down.',
                -90.0,
                90.0,
                read_only=True,
            ),
        ),
        'camera_forward': (
            0.0,
            double_descriptor(
                'Camera mount when no TF gives it: offset ahead of the base origin [m].',
                -5.0,
                5.0,
                read_only=True,
            ),
        ),
    }


def declare_robot_parameters(node) -> RobotSettings:
    """Declare the parameters above on ``node``; ParameterError (one line) for a bad override."""
    values = {}
    try:
        for name, (default, descriptor) in _definitions().items():
            values[name] = node.declare_parameter(name, default, descriptor).value
    except Exception as exc:  # rclpy's InvalidParameterValueException and type errors
        raise ParameterError(f'invalid parameter: {exc}') from None
    return RobotSettings(
        use_tf=bool(values['use_tf']),
        transform_tolerance=float(values['transform_tolerance']),
        goal_topic=str(values['goal_topic']).strip(),
        action_name=str(values['action_name']).strip(),
        action_abort_timeout=float(values['action_abort_timeout']),
        diagnostic_period=float(values['diagnostic_period']),
        camera_mount=(
            None
            if values['camera_height'] < 0.0
            else (
                float(values['camera_height']),
                float(values['camera_pitch_deg']),
                float(values['camera_forward']),
            )
        ),
    )
