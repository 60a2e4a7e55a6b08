"""Robot body geometry m = [L, W, H, P_max] and the robot profiles the node ships with.

The embodiment vector is the paper's m (Sec. 3.1): length along the heading, width across it,
height, and the maximum traversable height P_max (the tallest step the body climbs over).
All values are metres.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

__all__ = ['Embodiment', 'RobotProfile', 'ROBOT_PROFILES', 'robot_profile']


@dataclass(frozen=True)
class Embodiment:
    """A rectangular body. Frame: base, x forward, y left, z up (REP-103)."""

    length: float  # m, along the heading (x)
    width: float  # m, across the heading (y)
    height: float  # m, ground to the top of the body (z)
    max_traversable_height: float  # m, P_max: obstacles at or below this are driven over

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)):
                raise ValueError(f'embodiment.{f.name} must be a number in metres, got {value!r}')
            value = float(value)
            object.__setattr__(self, f.name, value)
            if not math.isfinite(value):
                raise ValueError(f'embodiment.{f.name} must be finite, got {value!r}')
        for name in ('length', 'width', 'height'):
            if getattr(self, name) <= 0.0:
                raise ValueError(f'embodiment.{name} must be > 0 m, got {getattr(self, name)!r}')
        if self.max_traversable_height < 0.0:
            raise ValueError(
                'embodiment.max_traversable_height must be >= 0 m, got '
                f'{self.max_traversable_height!r}'
            )
        if self.max_traversable_height >= self.height:
            raise ValueError(
                'embodiment.max_traversable_height must be below embodiment.height '
                f'({self.max_traversable_height!r} >= {self.height!r}): a body cannot step over '
                'something taller than itself'
            )

    def as_vector(self) -> np.ndarray:
        """m = [L, W, H, P_max] as float32, metres."""
        return np.array(
            [self.length, self.width, self.height, self.max_traversable_height], dtype=np.float32
        )

    @classmethod
    def from_vector(cls, m) -> Embodiment:
        m = np.asarray(m, dtype=np.float64).reshape(-1)
        if m.shape != (4,):
            raise ValueError(
                f'embodiment vector must have 4 values [L, W, H, P_max], got {m.shape}'
            )
        return cls(*(float(v) for v in m))

    def scaled(self, factor: float) -> Embodiment:
        """The same body with length and width multiplied (the paper's Body+ / Body++)."""
        return Embodiment(
            self.length * factor, self.width * factor, self.height, self.max_traversable_height
        )

    @classmethod
    def preset(cls, name: str) -> Embodiment:
        """Default body of a shipped robot profile (see ``ROBOT_PROFILES``)."""
        return robot_profile(name).embodiment


@dataclass(frozen=True)
class RobotProfile:
    """Defaults for one robot: body, speed limits and where its RGB-D camera sits."""

    name: str
    embodiment: Embodiment
    max_linear_speed: float  # m/s
    max_angular_speed: float  # rad/s
    max_linear_accel: float  # m/s^2
    max_angular_accel: float  # rad/s^2
    camera_height: float  # m above the ground
    camera_pitch_deg: float  # degrees, positive looks down


# Dimensions from the manufacturers' spec sheets; speed limits are the conservative values the
# vendors' own navigation stacks ship with, not the hardware maxima.
ROBOT_PROFILES: dict[str, RobotProfile] = {
    'turtlebot3_burger': RobotProfile(
        'turtlebot3_burger',
        Embodiment(0.138, 0.178, 0.192, 0.01),
        max_linear_speed=0.22,
        max_angular_speed=2.84,
        max_linear_accel=2.5,
        max_angular_accel=3.2,
        camera_height=0.17,
        camera_pitch_deg=10.0,
    ),
    'turtlebot4': RobotProfile(
        'turtlebot4',
        Embodiment(0.342, 0.339, 0.351, 0.015),
        max_linear_speed=0.31,
        max_angular_speed=1.90,
        max_linear_accel=1.0,
        max_angular_accel=3.0,
        camera_height=0.33,
        camera_pitch_deg=10.0,
    ),
    'go2': RobotProfile(
        'go2',
        Embodiment(0.70, 0.31, 0.40, 0.15),
        max_linear_speed=1.0,
        max_angular_speed=1.5,
        max_linear_accel=1.5,
        max_angular_accel=3.0,
        camera_height=0.32,
        camera_pitch_deg=15.0,
    ),
}


def robot_profile(name: str) -> RobotProfile:
    try:
        return ROBOT_PROFILES[name]
    except KeyError:
        raise ValueError(
            f'unknown robot {name!r}; choose one of {sorted(ROBOT_PROFILES)}'
        ) from None
