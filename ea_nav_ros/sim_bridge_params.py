"""The sim bridge's parameters: the table (default, descriptor), their declaration, the rig.

The bridge's counterpart of ``ea_nav_ros.params``; it shares that module's descriptor helpers
and its ``embodiment.*`` parameters (read-only here: a simulated body does not change size).
"""

from __future__ import annotations

from functools import partial
from typing import Any

from rcl_interfaces.msg import ParameterType

from ea_nav_core.embodiment import ROBOT_PROFILES, Embodiment, robot_profile
from ea_nav_core.sim import WORLD_KINDS
from ea_nav_ros.params import (
    double_descriptor,
    embodiment_descriptors,
    integer_descriptor,
    plain_descriptor,
)
from ea_nav_ros.sim_rig import DEFAULT_RIG, RigConfig

__all__ = ['DEFAULT_ROBOT', 'bridge_parameters', 'declare_bridge_parameters', 'rig_config']

DEFAULT_ROBOT = DEFAULT_RIG.robot
_BOOL, _STRING = ParameterType.PARAMETER_BOOL, ParameterType.PARAMETER_STRING
_double = partial(double_descriptor, read_only=True)
_int = partial(integer_descriptor, read_only=True)
_bool = partial(plain_descriptor, kind=_BOOL, read_only=True)


def bridge_parameters(robot: str) -> dict[str, tuple[Any, Any]]:
    """name -> (default, descriptor); the embodiment defaults come from ``robot``."""
    body = robot_profile(robot).embodiment
    return {
        'world': (
            DEFAULT_RIG.world,
            plain_descriptor(f'World kind: one of {list(WORLD_KINDS)}.', _STRING, True),
        ),
        'seed': (DEFAULT_RIG.seed, _int('World seed (same seed, same world).', 0, 2**31 - 1)),
        'body_scale': (
            DEFAULT_RIG.body_scale,
            _double('Multiplies embodiment length and width (Body+ 1.5, Body++ 2.0).', 0.1, 5.0),
        ),
        **embodiment_descriptors(body, read_only=True),
        'image_width': (DEFAULT_RIG.image_width, _int('Camera image width [px].', 8, 1280)),
        'image_height': (DEFAULT_RIG.image_height, _int('Camera image height [px].', 8, 960)),
        'hfov_deg': (
            DEFAULT_RIG.hfov_deg,
            _double('Horizontal field of view [deg] (D435 depth: 87).', 10.0, 170.0),
        ),
        'camera_rate_hz': (
            DEFAULT_RIG.camera_rate_hz,
            _int('RGB, depth and camera info rate [Hz] (sim time).', 1, 60),
        ),
        'odom_rate_hz': (DEFAULT_RIG.odom_rate_hz, _int('Odometry rate [Hz] (sim time).', 1, 200)),
        'depth_noise_per_m': (
            DEFAULT_RIG.depth_noise_per_m,
            _double('Depth noise sigma = this * z^2 [m].', 0.0, 0.1),
        ),
        'depth_dropout': (
            DEFAULT_RIG.depth_dropout,
            _double('Probability a depth pixel is invalid.', 0.0, 0.99),
        ),
        'odometry_drift': (DEFAULT_RIG.odometry_drift, _bool('Wheel-odometry drift on.')),
        'goal_tolerance': (
            DEFAULT_RIG.goal_tolerance_m,
            _double('Arrival radius around the goal [m].', 0.01, 10.0),
        ),
        'publish_clock': (True, _bool('Own sim time: publish /clock.')),
        'real_time_factor': (
            1.0,
            _double(
                'Sim seconds per wall second with publish_clock; 0: as fast as possible.',
                0.0,
                100.0,
            ),
        ),
        'lockstep': (False, _bool('Wait for a cmd_vel at every control period of sim time.')),
        'wait_for_controller': (
            False,
            _bool('Hold sim time at 0 until something publishes cmd_vel.'),
        ),
        'control_period_s': (
            0.1,
            _double('Controller period [s] of sim time that lockstep waits on.', 0.005, 10.0),
        ),
        'lockstep_timeout_s': (
            1.0,
            _double('Longest wall wait [s] for a cmd_vel in lockstep.', 0.01, 60.0),
        ),
        'cmd_vel_stamped': (False, _bool('Subscribe geometry_msgs/TwistStamped on cmd_vel.')),
        'publish_tf': (
            True,
            _bool(
                'Publish /tf (odom -> base_link with each odometry message) and /tf_static '
                '(base_link -> camera_link -> the optical frames, the simulated mount).'
            ),
        ),
        'cmd_vel_timeout_s': (
            0.5,
            double_descriptor(
                'A cmd_vel older than this [s of sim time] is replaced by zero.', 0.01, 60.0
            ),
        ),
        'status_rate_hz': (2.0, _double('~/status messages per sim second.', 0.1, 50.0)),
    }


def declare_bridge_parameters(node) -> dict[str, Any]:
    """Declare ``robot`` and then every parameter of :func:`bridge_parameters` on ``node``;
    returns name -> value. ValueError naming the parameter for an unknown robot or world."""
    robot = node.declare_parameter(
        'robot',
        DEFAULT_ROBOT,
        plain_descriptor(f'Robot profile: one of {sorted(ROBOT_PROFILES)}.', _STRING, True),
    ).value
    if robot not in ROBOT_PROFILES:
        raise ValueError(
            f'parameter robot: unknown robot {robot!r}; choose one of {sorted(ROBOT_PROFILES)}'
        )
    values = {'robot': robot}
    for name, (default, descriptor) in bridge_parameters(robot).items():
        values[name] = node.declare_parameter(name, default, descriptor).value
    if values['world'] not in WORLD_KINDS:
        raise ValueError(
            f'parameter world: {values["world"]!r} is unknown; choose one of {WORLD_KINDS}'
        )
    return values


def rig_config(values: dict[str, Any]) -> RigConfig:
    """The simulated robot the parameter ``values`` describe (``body_scale`` applied to the
    embodiment's length and width)."""
    scale = float(values['body_scale'])
    body = Embodiment(
        float(values['embodiment.length']) * scale,
        float(values['embodiment.width']) * scale,
        float(values['embodiment.height']),
        float(values['embodiment.max_traversable_height']),
    )
    return RigConfig(
        world=values['world'],
        seed=int(values['seed']),
        robot=values['robot'],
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
