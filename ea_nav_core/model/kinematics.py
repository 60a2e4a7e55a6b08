"""Unicycle kinematics between the three action representations EA-Nav uses (pure torch).

Frames: base frame of the robot at the planning instant, x forward, y left (REP-103); the robot
is pose w0 = (0, 0, yaw 0). Each action a_i = (v_i [m/s], w_i [rad/s]) is held for ``dt`` [s]
and integrated exactly (constant curvature arc), so waypoints are always reachable by a
differential-drive base.

- actions (..., H, 2): (v, w) per step.
- deltas (..., H, 3): the Action Prediction head's three numbers per step, (dx [m], dy [m],
  dyaw [rad]): the motion of step i expressed in the frame of pose i-1.
- waypoints (..., H, 2): positions w1..wH in the base frame.

Everything is differentiable (the sinc form has no 0/0 at w = 0).
"""

from __future__ import annotations

import math

import torch

__all__ = [
    'actions_to_deltas',
    'deltas_to_actions',
    'actions_to_waypoints',
    'waypoints_to_actions',
]

_MIN_CHORD_M = 1e-6  # below this a step is treated as standing still (heading undefined)


def _sinc(x: torch.Tensor) -> torch.Tensor:
    """sin(x) / x with the value 1 at 0."""
    return torch.sinc(x / math.pi)


def actions_to_deltas(actions: torch.Tensor, dt: float) -> torch.Tensor:
    """(v, w) -> (dx, dy, dyaw) per step in the previous pose's frame (exact arc)."""
    v, w = actions[..., 0], actions[..., 1]
    dyaw = w * dt
    chord = v * dt * _sinc(dyaw / 2)
    return torch.stack([chord * torch.cos(dyaw / 2), chord * torch.sin(dyaw / 2), dyaw], dim=-1)


def deltas_to_actions(deltas: torch.Tensor, dt: float) -> torch.Tensor:
    """(dx, dy, dyaw) -> (v, w): w = dyaw / dt, |v| from the chord length, sign of v = sign(dx).

    For a unicycle the chord direction is dyaw / 2, so (dx, dy, dyaw) over-determine (v, w); the
    heading change and the chord length are kept and the chord direction is dropped. This is the
    inverse of ``actions_to_deltas`` for |w dt| < pi.
    """
    dx, dy, dyaw = deltas[..., 0], deltas[..., 1], deltas[..., 2]
    chord = torch.sqrt(dx * dx + dy * dy + 1e-12)
    sign = torch.where(dx < 0, -torch.ones_like(dx), torch.ones_like(dx))
    v = sign * chord / (dt * _sinc(dyaw / 2))
    return torch.stack([v, dyaw / dt], dim=-1)


def actions_to_waypoints(actions: torch.Tensor, dt: float) -> torch.Tensor:
    """(..., H, 2) (v, w) -> (..., H, 2) positions w1..wH in the base frame (robot at origin)."""
    v, w = actions[..., 0], actions[..., 1]
    dyaw = w * dt
    yaw_before = torch.cumsum(dyaw, dim=-1) - dyaw  # heading at the start of each step
    chord = v * dt * _sinc(dyaw / 2)
    direction = yaw_before + dyaw / 2
    steps = torch.stack([chord * torch.cos(direction), chord * torch.sin(direction)], dim=-1)
    return torch.cumsum(steps, dim=-2)


def waypoints_to_actions(waypoints: torch.Tensor, dt: float) -> torch.Tensor:
    """(..., H, 2) positions -> (..., H, 2) (v, w) of the unicycle through every waypoint.

    The robot starts at the origin with yaw 0. Step i is the constant-curvature arc from pose
    i-1 through w_i: with the chord at angle alpha from the current heading, the arc turns by
    2 alpha and its length is chord * alpha / sin(alpha). A waypoint behind the current pose
    (local x < 0) is reached driving backwards (v < 0). A step shorter than 1 um keeps the
    heading (v = w = 0). Exact inverse of ``actions_to_waypoints`` for |w dt| < pi.
    """
    prev = torch.cat([torch.zeros_like(waypoints[..., :1, :]), waypoints[..., :-1, :]], dim=-2)
    step = waypoints - prev
    yaw = torch.zeros_like(waypoints[..., 0, 0])
    actions = []
    for i in range(waypoints.shape[-2]):
        sx, sy = step[..., i, 0], step[..., i, 1]
        c, s = torch.cos(yaw), torch.sin(yaw)
        lx, ly = c * sx + s * sy, -s * sx + c * sy  # the step in the frame of pose i-1
        chord = torch.sqrt(lx * lx + ly * ly + 1e-18)
        moving = chord > _MIN_CHORD_M
        backwards = lx < 0
        fx = torch.where(backwards, -lx, lx)
        fy = torch.where(backwards, -ly, ly)
        safe_fx = torch.where(moving, fx, torch.ones_like(fx))
        safe_fy = torch.where(moving, fy, torch.zeros_like(fy))
        alpha = torch.atan2(safe_fy, safe_fx)  # in [-pi/2, pi/2]
        length = torch.where(moving, chord, torch.zeros_like(chord)) / _sinc(alpha)
        v = torch.where(backwards, -length, length) / dt
        turn = torch.where(moving, 2 * alpha, torch.zeros_like(alpha))
        actions.append(torch.stack([v, turn / dt], dim=-1))
        yaw = yaw + turn
    return torch.stack(actions, dim=-2)
