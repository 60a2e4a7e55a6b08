"""Kinematic unicycle under speed and acceleration limits, and odometry with optional drift.

State in the world frame: x_m, y_m, yaw_rad; body-frame velocities v (m/s, along x of base)
and w (rad/s, about z, counter-clockwise positive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ea_nav_core.embodiment import RobotProfile
from ea_nav_core.frames import integrate_unicycle

__all__ = ['limit_command', 'integrate_unicycle', 'OdometryDrift', 'Odometry']


def limit_command(
    v_cmd: float, w_cmd: float, v: float, w: float, limits: RobotProfile, dt_s: float
) -> tuple[float, float]:
    """The velocities reached after ``dt_s`` from (v, w) towards a command, within limits.

    |v| <= max_linear_speed, |w| <= max_angular_speed, and each changes by at most
    accel * dt. Reversing is allowed (a policy may ask for it; the expert never does).
    """
    if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
        raise ValueError(f'velocity command must be finite, got v={v_cmd!r}, w={w_cmd!r}')
    v_target = min(max(v_cmd, -limits.max_linear_speed), limits.max_linear_speed)
    w_target = min(max(w_cmd, -limits.max_angular_speed), limits.max_angular_speed)
    dv = limits.max_linear_accel * dt_s
    dw = limits.max_angular_accel * dt_s
    v_new = min(max(v_target, v - dv), v + dv)
    w_new = min(max(w_target, w - dw), w + dw)
    return v_new, w_new


@dataclass(frozen=True)
class OdometryDrift:
    """Wheel-odometry error model, drawn once per episode from a seeded generator.

    Each episode gets a linear scale error ~ N(0, linear_scale_sigma), an angular scale error
    ~ N(0, angular_scale_sigma) and a constant yaw-rate bias ~ N(0, yaw_bias_sigma_rad_s);
    per-step white noise on v and w has the given standard deviations.
    """

    linear_scale_sigma: float = 0.02
    angular_scale_sigma: float = 0.03
    yaw_bias_sigma_rad_s: float = 0.005
    v_noise_sigma_m_s: float = 0.005
    w_noise_sigma_rad_s: float = 0.01


class Odometry:
    """Dead-reckoned pose (odom frame = world frame at reset) from the body's true velocities."""

    def __init__(self, drift: OdometryDrift | None = None, seed: int = 0):
        self.drift = drift
        self._rng = np.random.default_rng([int(seed), 7])
        self.reset(0.0, 0.0, 0.0)

    def reset(self, x: float, y: float, yaw: float) -> None:
        self.x, self.y, self.yaw, self.v, self.w = float(x), float(y), float(yaw), 0.0, 0.0
        if self.drift is None:
            self._scale_v, self._scale_w, self._bias_w = 1.0, 1.0, 0.0
        else:
            d = self.drift
            self._scale_v = 1.0 + self._rng.normal(0.0, d.linear_scale_sigma)
            self._scale_w = 1.0 + self._rng.normal(0.0, d.angular_scale_sigma)
            self._bias_w = self._rng.normal(0.0, d.yaw_bias_sigma_rad_s)

    def update(self, v_true: float, w_true: float, dt_s: float) -> None:
        moving = v_true != 0.0 or w_true != 0.0  # wheel odometry does not drift at rest
        v, w = v_true * self._scale_v, w_true * self._scale_w
        if self.drift is not None and moving:
            v += self._rng.normal(0.0, self.drift.v_noise_sigma_m_s)
            w += self._bias_w + self._rng.normal(0.0, self.drift.w_noise_sigma_rad_s)
        self.x, self.y, self.yaw = integrate_unicycle(self.x, self.y, self.yaw, v, w, dt_s)
        self.v, self.w = v, w

    def as_tuple(self) -> tuple[float, float, float, float, float]:
        """(x_m, y_m, yaw_rad, v_m_s, w_rad_s) in the odom frame."""
        return self.x, self.y, self.yaw, self.v, self.w
