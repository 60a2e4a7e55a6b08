"""The ea_nav node's parameters: declarations, descriptors, run-time validation, robot profiles.

Every parameter has a type, a default and a description; ranges live in the
``ParameterDescriptor`` so that rclpy itself rejects negative or non-finite values and wrong
types. Rules spanning several parameters (P_max below the body height, a goal of two finite
numbers) are checked by :func:`validate_update`, which the node's on-set callback calls.

``robot`` selects a profile from ``ea_nav_core.embodiment.ROBOT_PROFILES``: its body and speed
limits are the defaults of ``embodiment.*``, ``max_linear_speed`` and ``max_angular_speed``;
values given explicitly (``-p``, a params file) override them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.node import Node
from rclpy.parameter import Parameter

from ea_nav_core.checkpoints import default_checkpoint_path
from ea_nav_core.control import (
    DEFAULT_GOAL_CAPTURE_RADIUS_M,
    DEFAULT_GOAL_TOLERANCE_M,
    DEFAULT_RISK_THRESHOLD_M,
    DEFAULT_SPEED_LOOKAHEAD_STEPS,
)
from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment, robot_profile
from ea_nav_core.inference import INFERENCE_MODES
from ea_nav_core.policy import DEFAULT_CORRECTION_THRESHOLD  # the one default of tau
from ea_nav_core.safety import DEFAULT_GUARD_MARGIN_M
from ea_nav_ros.input_checks import MAX_GOAL_DISTANCE_M

__all__ = [
    'DEFAULT_CORRECTION_THRESHOLD',
    'EMBODIMENT_FIELDS',
    'NodeSettings',
    'default_settings',
    'ParameterError',
    'declare_correction_threshold',
    'declare_parameters',
    'double_descriptor',
    'embodiment_descriptors',
    'embodiment_parameters',
    'integer_descriptor',
    'plain_descriptor',
    'validate_update',
]

DEFAULT_ROBOT = 'turtlebot3_burger'

# parameter name -> Embodiment field
EMBODIMENT_FIELDS = {
    'embodiment.length': 'length',
    'embodiment.width': 'width',
    'embodiment.height': 'height',
    'embodiment.max_traversable_height': 'max_traversable_height',
}


class ParameterError(ValueError):
    """A parameter given at start-up is invalid; the message names it."""


# the node's defaults of the two prediction-based options, both off (README, "Obstacle safety");
# ``decision.control_settings`` maps them to None for ``ea_nav_core.control``
CORRECTION_MIN_CLEARANCE_OFF = -1.0  # negative: a correction bin needs no predicted clearance
RISK_SPEED_FLOOR_OFF = 1.0  # 1: no speed cap


@dataclass(frozen=True)
class NodeSettings:
    """A consistent snapshot of the node's parameters (units in the names' comments)."""

    robot: str
    embodiment: Embodiment  # m
    max_linear_speed: float  # m/s
    max_angular_speed: float  # rad/s
    control_rate_hz: float  # Hz
    risk_threshold: float  # m, predicted clearance below which a plan is risky (paper delta)
    correction_threshold: float  # tau, probability above which a correction bin is feasible
    use_correction: bool
    checkpoint: str
    device: str
    sensor_timeout: float  # s
    goal_tolerance: float  # m
    goal: tuple[float, float] | None  # m, relative to the start pose (first odometry)
    cmd_vel_stamped: bool
    rgb_compressed: bool
    sync_slop: float  # s
    watchdog_factor: float  # deadline = watchdog_factor / control_rate_hz
    inference: str = 'reference'  # Policy inference path (ea_nav_core.inference.INFERENCE_MODES)
    # m: inside it a plan without risk becomes the arc to the goal (ea_nav_core.control); 0: off
    goal_capture_radius: float = DEFAULT_GOAL_CAPTURE_RADIUS_M
    # m: a correction bin needs this predicted clearance along its plan (ea_nav_core.control);
    # negative: off (the paper's rule, p > tau alone)
    correction_min_clearance: float = CORRECTION_MIN_CLEARANCE_OFF
    # fraction: the forward speed cap never goes below it near predicted obstacles; 1: no cap
    risk_speed_floor: float = RISK_SPEED_FLOOR_OFF
    # actions: the forward speed sent is a risk-free plan's v this many actions ahead
    # (ea_nav_core.control.command_lookahead); 0: the first action
    speed_lookahead_steps: int = DEFAULT_SPEED_LOOKAHEAD_STEPS
    depth_guard: bool = True  # ea_nav_core.safety.DepthGuard checks every command
    depth_guard_margin: float = DEFAULT_GUARD_MARGIN_M  # m the guard's sweep must keep
    start_scan: bool = True  # look around before driving to each goal (ea_nav_core.heading_scan)

    @property
    def control_period_s(self) -> float:
        return 1.0 / self.control_rate_hz

    @property
    def tick_deadline_s(self) -> float:
        return self.watchdog_factor / self.control_rate_hz


def plain_descriptor(description: str, kind: int, read_only: bool = False) -> ParameterDescriptor:
    """A parameter of ``kind`` (a ParameterType) without a range."""
    return ParameterDescriptor(description=description, type=kind, read_only=read_only)


def double_descriptor(
    description: str, low: float, high: float, read_only: bool = False
) -> ParameterDescriptor:
    """A double parameter in [low, high] (rclpy rejects values outside, NaN and inf)."""
    descriptor = plain_descriptor(description, ParameterType.PARAMETER_DOUBLE, read_only)
    descriptor.floating_point_range = [FloatingPointRange(from_value=low, to_value=high)]
    return descriptor


def integer_descriptor(
    description: str, low: int, high: int, read_only: bool = False
) -> ParameterDescriptor:
    """An integer parameter in [low, high]."""
    descriptor = plain_descriptor(description, ParameterType.PARAMETER_INTEGER, read_only)
    descriptor.integer_range = [IntegerRange(from_value=low, to_value=high, step=1)]
    return descriptor


_double, _plain = double_descriptor, plain_descriptor


_STRING = ParameterType.PARAMETER_STRING
_BOOL = ParameterType.PARAMETER_BOOL


def _descriptors() -> dict[str, tuple[Any, ParameterDescriptor]]:
    """name -> (default, descriptor) for everything but the profile-dependent parameters."""
    return {
        'control_rate_hz': (
            10.0,
            _double(
                'Policy ticks per second [Hz]; each tick publishes one cmd_vel.',
                0.5,
                100.0,
                read_only=True,
            ),
        ),
        'risk_threshold': (
            DEFAULT_RISK_THRESHOLD_M,
            _double(
                'Predicted clearance [m] below which a plan counts as risky and is corrected '
                "(the paper's delta_s).",
                0.0,
                5.0,
            ),
        ),
        'use_correction': (
            True,
            _plain(
                'Apply risk-aware correction to risky plans (false: raw action prediction).', _BOOL
            ),
        ),
        'checkpoint': (
            str(default_checkpoint_path()),
            _plain(
                'Path of the .safetensors checkpoint (model config in its metadata).',
                _STRING,
                read_only=True,
            ),
        ),
        'device': (
            'cpu',
            _plain('Torch device for the policy: cpu or cuda.', _STRING, read_only=True),
        ),
        'inference': (
            'reference',
            _plain(
                'Policy inference path: reference (fp32) or fast (bf16 weights where the '
                'device multiplies bf16 natively, else int8 linear layers on a CPU for the '
                'paper preset, fp32 otherwise; RGB frames encoded off the control tick; '
                'ea_nav_core.inference).',
                _STRING,
                read_only=True,
            ),
        ),
        'sensor_timeout': (
            0.5,
            _double(
                'RGB, depth or odometry older than this [s] (header stamp vs node clock) '
                'stops the robot.',
                0.01,
                60.0,
            ),
        ),
        'goal_tolerance': (
            DEFAULT_GOAL_TOLERANCE_M,
            _double('Distance to the goal [m] at which it counts as reached.', 0.01, 100.0),
        ),
        'goal_capture_radius': (
            DEFAULT_GOAL_CAPTURE_RADIUS_M,
            _double(
                'Within this distance of the goal [m] a plan with no predicted risk is replaced '
                'by the arc through the goal (the learned plan under-turns at close range); '
                '0 turns it off.',
                0.0,
                10.0,
            ),
        ),
        'correction_min_clearance': (
            CORRECTION_MIN_CLEARANCE_OFF,
            _double(
                'A correction bin is taken only when Spatial Perception also predicts at least '
                'this clearance [m] along its rotated plan; no such bin: stop and turn in place. '
                "A negative value turns the check off (the paper's rule: p_corr > tau alone).",
                -1.0,
                5.0,
            ),
        ),
        'risk_speed_floor': (
            RISK_SPEED_FLOOR_OFF,
            _double(
                "The forward speed is capped at max_linear_speed x the final plan's predicted "
                'clearance / risk_threshold, never below this fraction of max_linear_speed; '
                '1 turns the cap off.',
                0.0,
                1.0,
            ),
        ),
        'speed_lookahead_steps': (
            DEFAULT_SPEED_LOOKAHEAD_STEPS,
            integer_descriptor(
                "The forward speed sent is the plan's v this many actions ahead instead of its "
                'first, for plans Spatial Perception sees no risk along (the policy cannot see '
                'its own speed, so its plan starts slow from any frame); 0: the first action.',
                0,
                7,
            ),
        ),
        'depth_guard': (
            True,
            _plain(
                'Check every command against the obstacles seen in depth over the last '
                'seconds (ea_nav_core.safety): a move that would come within depth_guard_margin '
                'is slowed, turned in place or stopped. Needs camera_info.',
                _BOOL,
            ),
        ),
        'depth_guard_margin': (
            DEFAULT_GUARD_MARGIN_M,
            _double(
                'Clearance [m] the depth guard keeps between the footprint and what depth saw.',
                0.0,
                1.0,
            ),
        ),
        'start_scan': (
            True,
            _plain(
                'Before driving to a new goal, turn in place once and face the heading the '
                'policy drives fastest on with clear predicted distances (it cannot see a detour '
                'behind it; ea_nav_core.heading_scan); skipped when the start heading already '
                'scores well. State scanning.',
                _BOOL,
            ),
        ),
        'cmd_vel_stamped': (
            False,
            _plain(
                'Publish geometry_msgs/TwistStamped on cmd_vel (Nav2 Jazzy) instead of Twist.',
                _BOOL,
                read_only=True,
            ),
        ),
        'rgb_compressed': (
            False,
            _plain(
                'Subscribe to camera/color/image_raw/compressed (jpeg, png) instead of the raw '
                'image.',
                _BOOL,
                read_only=True,
            ),
        ),
        'sync_slop': (
            0.05,
            _double(
                'Largest RGB/depth stamp difference [s] that still pairs two frames.', 0.0, 1.0
            ),
        ),
        'watchdog_factor': (
            3.0,
            _double(
                'A tick not finished within watchdog_factor / control_rate_hz [s] makes the '
                'watchdog publish zero velocity.',
                1.0,
                50.0,
            ),
        ),
    }


def embodiment_descriptors(
    body: Embodiment, read_only: bool = False
) -> dict[str, tuple[float, ParameterDescriptor]]:
    """The four ``embodiment.*`` parameters with ``body`` as their defaults (the node's, and the
    sim bridge's, which makes them read-only)."""

    def entry(value: float, what: str, low: float = 0.01):
        return value, _double(f'{what}; default from robot.', low, 10.0, read_only=read_only)

    return {
        'embodiment.length': entry(body.length, 'Body length along the heading [m]'),
        'embodiment.width': entry(body.width, 'Body width across the heading [m]'),
        'embodiment.height': entry(body.height, 'Body height above the ground [m]'),
        'embodiment.max_traversable_height': entry(
            body.max_traversable_height,
            'P_max: tallest obstacle the body drives over [m], below embodiment.height',
            low=0.0,
        ),
    }


def embodiment_parameters(body: Embodiment) -> dict[str, float]:
    """The four ``embodiment.*`` parameter values [m] of ``body`` (overrides for a node)."""
    return {name: float(getattr(body, field)) for name, field in EMBODIMENT_FIELDS.items()}


def _profile_descriptors(profile_name: str) -> dict[str, tuple[Any, ParameterDescriptor]]:
    profile = robot_profile(profile_name)
    return {
        **embodiment_descriptors(profile.embodiment),
        'max_linear_speed': (
            profile.max_linear_speed,
            _double('Largest |v| published [m/s]; default from robot.', 0.01, 10.0),
        ),
        'max_angular_speed': (
            profile.max_angular_speed,
            _double('Largest |w| published [rad/s]; default from robot.', 0.01, 20.0),
        ),
    }


def _get(node: Node, name: str):
    return node.get_parameter(name).value


def declare_parameters(node: Node) -> NodeSettings:
    """Declare every parameter on ``node`` and return the validated settings.

    Raises :class:`ParameterError` (one line naming the parameter) when an override is out of
    its range, of the wrong type, or the combination is invalid.
    """
    try:
        robot = node.declare_parameter(
            'robot',
            DEFAULT_ROBOT,
            _plain(
                f'Robot profile: one of {sorted(ROBOT_PROFILES)}; sets the default body and speed '
                'limits.',
                _STRING,
                read_only=True,
            ),
        ).value
        if robot not in ROBOT_PROFILES:
            raise ParameterError(
                f'parameter robot: unknown robot {robot!r}; choose one of {sorted(ROBOT_PROFILES)}'
            )
        for name, (default, descriptor) in {
            **_profile_descriptors(robot),
            **_descriptors(),
        }.items():
            node.declare_parameter(name, default, descriptor)
        node.declare_parameter(
            'goal',
            Parameter.Type.DOUBLE_ARRAY,
            _plain(
                'Goal [x, y] in metres relative to the start pose (the first odometry message), '
                'x forward, y left; unset: wait for goal_pose.',
                ParameterType.PARAMETER_DOUBLE_ARRAY,
            ),
        )
    except ParameterError:
        raise
    except Exception as exc:  # rclpy's InvalidParameterValueException and type errors
        hint = ''
        if 'INTEGER' in str(exc) and 'DOUBLE' in str(exc):
            hint = ' (write numbers with a decimal point: 1.0, [2.0, 0.0])'
        raise ParameterError(f'invalid parameter: {exc}{hint}') from None
    values = {
        name: _get(node, name)
        for name in (
            'robot',
            *EMBODIMENT_FIELDS,
            *_descriptors(),
            'max_linear_speed',
            'max_angular_speed',
        )
    }
    values['correction_threshold'] = DEFAULT_CORRECTION_THRESHOLD  # see declare_correction_...
    try:
        values['goal'] = _get(node, 'goal')
    except ParameterUninitializedException:
        values['goal'] = None
    try:
        return settings_from_values(values)
    except ValueError as exc:
        raise ParameterError(str(exc)) from None


def declare_correction_threshold(node: Node, settings: NodeSettings, default: float):
    """Declare ``correction_threshold`` once the policy is loaded: its default is the
    checkpoint's calibrated tau (``default``), an explicit value overrides it. Returns the
    settings with the value in force; raises ParameterError for an invalid override."""
    default = float(default) if math.isfinite(float(default)) else DEFAULT_CORRECTION_THRESHOLD
    default = min(max(default, 0.0), 1.0)
    try:
        value = node.declare_parameter(
            'correction_threshold',
            default,
            _double(
                'tau: a correction bin is feasible when its probability exceeds this; default: '
                "the checkpoint's calibrated tau (metadata correction_threshold), else 0.5.",
                0.0,
                1.0,
            ),
        ).value
    except Exception as exc:  # rclpy's InvalidParameterValueException and type errors
        raise ParameterError(f'invalid parameter: {exc}') from None
    return replace(settings, correction_threshold=float(value))


def _goal_tuple(value) -> tuple[float, float] | None:
    if value is None:
        return None
    goal = tuple(float(v) for v in value)
    if len(goal) != 2 or not all(math.isfinite(v) for v in goal):
        raise ValueError(
            f'parameter goal must be two finite numbers [x, y] in metres, got {list(value)!r}'
        )
    if math.hypot(*goal) > MAX_GOAL_DISTANCE_M:
        raise ValueError(
            f'parameter goal {list(goal)!r} is {math.hypot(*goal):.3g} m away, more than '
            f'{MAX_GOAL_DISTANCE_M:g} m (ea_nav is a local planner: a unit or frame error?)'
        )
    return goal  # type: ignore[return-value]


def default_settings(robot: str, **changes) -> NodeSettings:
    """The settings of a node for ``robot`` with every parameter at its declared default (no
    goal, tau 0.5), then ``changes`` (parameter name -> value); for tools and tests."""
    values = {name: default for name, (default, _) in _descriptors().items()}
    values.update({name: d for name, (d, _) in _profile_descriptors(robot).items()})
    values.update(robot=robot, goal=None, correction_threshold=0.5)
    values.update(changes)
    return settings_from_values(values)


def settings_from_values(values: dict[str, Any]) -> NodeSettings:
    """Build settings from parameter values; raises ValueError naming the bad parameter."""
    body = Embodiment(**{field: values[name] for name, field in EMBODIMENT_FIELDS.items()})
    device = str(values['device'])
    if device != 'cpu' and not device.startswith('cuda'):
        raise ValueError(f'parameter device must be cpu or cuda[:N], got {device!r}')
    inference = str(values.get('inference', 'reference'))
    if inference not in INFERENCE_MODES:
        raise ValueError(
            f'parameter inference must be one of {INFERENCE_MODES}, got {inference!r}'
        )
    return NodeSettings(
        robot=str(values['robot']),
        embodiment=body,
        max_linear_speed=float(values['max_linear_speed']),
        max_angular_speed=float(values['max_angular_speed']),
        control_rate_hz=float(values['control_rate_hz']),
        risk_threshold=float(values['risk_threshold']),
        correction_threshold=float(values['correction_threshold']),
        use_correction=bool(values['use_correction']),
        checkpoint=str(values['checkpoint']),
        device=device,
        sensor_timeout=float(values['sensor_timeout']),
        goal_tolerance=float(values['goal_tolerance']),
        goal_capture_radius=float(values['goal_capture_radius']),
        correction_min_clearance=float(values['correction_min_clearance']),
        risk_speed_floor=float(values['risk_speed_floor']),
        speed_lookahead_steps=int(values['speed_lookahead_steps']),
        depth_guard=bool(values['depth_guard']),
        depth_guard_margin=float(values['depth_guard_margin']),
        start_scan=bool(values['start_scan']),
        goal=_goal_tuple(values['goal']),
        cmd_vel_stamped=bool(values['cmd_vel_stamped']),
        rgb_compressed=bool(values['rgb_compressed']),
        sync_slop=float(values['sync_slop']),
        watchdog_factor=float(values['watchdog_factor']),
        inference=inference,
    )


_RUNTIME_FIELDS = {
    'max_linear_speed',
    'max_angular_speed',
    'risk_threshold',
    'correction_threshold',
    'use_correction',
    'sensor_timeout',
    'goal_tolerance',
    'goal_capture_radius',
    'correction_min_clearance',
    'risk_speed_floor',
    'speed_lookahead_steps',
    'depth_guard',
    'depth_guard_margin',
    'start_scan',
    'sync_slop',
    'watchdog_factor',
}


def validate_update(current: NodeSettings, updates: dict[str, Any]) -> NodeSettings:
    """The settings after applying ``updates`` (name -> value), or ValueError with the reason.

    Single-parameter ranges and types were already enforced by the descriptors; this checks
    what spans parameters: the four embodiment values together (P_max below the height) and
    the goal's shape. Parameters this node does not own (``use_sim_time``...) are ignored.
    """
    body = {field: getattr(current.embodiment, field) for field in EMBODIMENT_FIELDS.values()}
    changes: dict[str, Any] = {}
    for name, value in updates.items():
        if name in EMBODIMENT_FIELDS:
            body[EMBODIMENT_FIELDS[name]] = value
        elif name == 'goal':
            changes['goal'] = _goal_tuple(value)
        elif name in _RUNTIME_FIELDS:
            if isinstance(value, float) and not math.isfinite(value):
                raise ValueError(f'parameter {name} must be finite, got {value!r}')
            changes[name] = value
    return replace(current, embodiment=Embodiment(**body), **changes)
