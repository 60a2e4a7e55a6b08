"""Embodiment catalogue: pretraining categories with randomisation, and the evaluation sizes.

Each category gives nominal values and a relative spread; ``sample_body`` draws a
``RobotProfile`` (body, speed and acceleration limits, camera height and pitch) from it.
Dimensions are plausible adult / animal / vehicle figures, in metres, m/s, rad/s and degrees.

Evaluation sizes (the paper's Tables 2 and 3, rescaled to these worlds):
- ``Body``, ``Body+``, ``Body++``: a robot profile with length and width x1, x1.5 and x2
  (``BODY_SCALE_FACTORS``); height, P_max, speeds and camera unchanged. The paper does not give
  its factors; these make Body++ of a TurtleBot 4 (0.68 m x 0.68 m) miss the 0.45-0.60 m gaps.
- ``S``, ``S+``, ``M``, ``M+``, ``L``: square footprints of 0.2, 0.3, 0.4, 0.5, 0.6 m
  (``SIZE_FOOTPRINTS_M``). The paper uses equal length and width of 0.5 ... 2.5 m on i2Nav
  street scenes; its 1:2:3:4:5 progression would make S 0.1 m here, so we keep the 0.1 m step
  and start at 0.2 m. With the expert's 5 cm margin, in ``gap`` worlds (gaps 0.45-0.60 m)
  S and S+ take the gap on every seed checked (0-7), M only where the gap is widest, M+ and L
  always detour; in ``gap`` the TurtleBot 4 Body takes the gap on 6 of those 8 seeds and its
  Body+ / Body++ never.
  Height, P_max, speeds and camera come from the base profile (default ``turtlebot4``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ea_nav_core.embodiment import Embodiment, RobotProfile, robot_profile

__all__ = [
    'Category',
    'CATEGORIES',
    'sample_body',
    'sample_scaled_robot',
    'SCALED_ROBOT',
    'BODY_SCALE_FACTORS',
    'SIZE_FOOTPRINTS_M',
    'body_sizes',
    'square_sizes',
]


@dataclass(frozen=True)
class Category:
    """Nominal body of a category and how much to randomise it.

    ``spread`` is the relative half-range applied to L, W, H and P_max (uniform in
    [1 - spread, 1 + spread]); speeds get half of it; camera height follows H, camera pitch is
    drawn in ``pitch_range_deg``.
    """

    name: str
    length_m: float
    width_m: float
    height_m: float
    p_max_m: float
    max_linear_speed: float  # m/s
    max_angular_speed: float  # rad/s
    max_linear_accel: float  # m/s^2
    max_angular_accel: float  # rad/s^2
    camera_height_m: float
    pitch_range_deg: tuple[float, float]
    spread: float = 0.15


def _from_profile(name: str, spread: float = 0.05) -> Category:
    p = robot_profile(name)
    e = p.embodiment
    return Category(
        name,
        e.length,
        e.width,
        e.height,
        e.max_traversable_height,
        p.max_linear_speed,
        p.max_angular_speed,
        p.max_linear_accel,
        p.max_angular_accel,
        p.camera_height,
        (p.camera_pitch_deg - 3.0, p.camera_pitch_deg + 3.0),
        spread,
    )


CATEGORIES: dict[str, Category] = {
    # a walking adult filmed from a chest camera; shoulder width across, step height P_max
    'person': Category('person', 0.35, 0.50, 1.70, 0.20, 1.2, 1.8, 1.0, 3.0, 1.45, (15.0, 30.0)),
    # powered wheelchair with its user; small kerbs only
    'wheelchair': Category(
        'wheelchair', 1.05, 0.65, 1.30, 0.05, 1.0, 1.2, 0.8, 2.0, 1.15, (10.0, 25.0)
    ),
    'cat': Category('cat', 0.45, 0.18, 0.25, 0.12, 1.0, 3.0, 2.0, 6.0, 0.20, (0.0, 10.0)),
    'dog': Category('dog', 0.80, 0.30, 0.60, 0.20, 1.5, 2.5, 2.0, 5.0, 0.50, (5.0, 15.0)),
    # a six-wheeled sidewalk delivery robot
    'delivery_robot': Category(
        'delivery_robot', 0.70, 0.55, 0.70, 0.05, 0.8, 1.2, 0.8, 2.0, 0.60, (10.0, 20.0)
    ),
    'turtlebot3_burger': _from_profile('turtlebot3_burger'),
    'turtlebot4': _from_profile('turtlebot4'),
    'go2': _from_profile('go2'),
}


def sample_body(category: str, rng: np.random.Generator) -> RobotProfile:
    """A randomised body of ``category`` (one of ``CATEGORIES`` or ``SCALED_ROBOT``),
    reproducible from ``rng``."""
    if category == SCALED_ROBOT:
        return sample_scaled_robot(rng)
    try:
        c = CATEGORIES[category]
    except KeyError:
        raise ValueError(
            f'unknown category {category!r}; choose one of {sorted(CATEGORIES)}'
        ) from None
    f = rng.uniform(1.0 - c.spread, 1.0 + c.spread, 4)
    fs = rng.uniform(1.0 - c.spread / 2, 1.0 + c.spread / 2, 2)
    height = c.height_m * f[2]
    p_max = min(c.p_max_m * f[3], 0.9 * height)
    body = Embodiment(c.length_m * f[0], c.width_m * f[1], height, p_max)
    return RobotProfile(
        name=category,
        embodiment=body,
        max_linear_speed=c.max_linear_speed * fs[0],
        max_angular_speed=c.max_angular_speed * fs[1],
        max_linear_accel=c.max_linear_accel,
        max_angular_accel=c.max_angular_accel,
        camera_height=min(c.camera_height_m * f[2], 0.95 * height),
        camera_pitch_deg=float(rng.uniform(*c.pitch_range_deg)),
    )


# Pseudo-category of the policy's training data: a shipped robot (``SCALED_ROBOT_BASES``) with
# its own speeds, height, P_max and low camera, but length and width each scaled by a factor in
# ``SCALED_ROBOT_RANGE`` (the same factor for both half of the time, independent otherwise).
# It covers what the evaluation drives (Body, Body+ = 1.5x, Body++ = 2x of a TurtleBot 4 or a
# Go2) and what no natural category has: wide bodies that see the world from 0.2-0.3 m.
SCALED_ROBOT = 'scaled_robot'
SCALED_ROBOT_BASES = ('turtlebot3_burger', 'turtlebot4', 'go2')
SCALED_ROBOT_RANGE = (1.0, 2.2)


def sample_scaled_robot(rng: np.random.Generator) -> RobotProfile:
    """A ``SCALED_ROBOT`` body (see there), reproducible from ``rng``."""
    base = sample_body(SCALED_ROBOT_BASES[int(rng.integers(len(SCALED_ROBOT_BASES)))], rng)
    e = base.embodiment
    f_len = float(rng.uniform(*SCALED_ROBOT_RANGE))
    f_wid = f_len if rng.random() < 0.5 else float(rng.uniform(*SCALED_ROBOT_RANGE))
    body = Embodiment(e.length * f_len, e.width * f_wid, e.height, e.max_traversable_height)
    return _with_body(base, SCALED_ROBOT, body)


BODY_SCALE_FACTORS = {'Body': 1.0, 'Body+': 1.5, 'Body++': 2.0}
SIZE_FOOTPRINTS_M = {'S': 0.2, 'S+': 0.3, 'M': 0.4, 'M+': 0.5, 'L': 0.6}


def _with_body(p: RobotProfile, name: str, body: Embodiment) -> RobotProfile:
    return RobotProfile(
        name,
        body,
        p.max_linear_speed,
        p.max_angular_speed,
        p.max_linear_accel,
        p.max_angular_accel,
        p.camera_height,
        p.camera_pitch_deg,
    )


def body_sizes(robot: str = 'turtlebot4') -> dict[str, RobotProfile]:
    """'Body', 'Body+', 'Body++' of a shipped robot (``ROBOT_PROFILES``) as profiles."""
    p = robot_profile(robot)
    return {
        k: _with_body(p, f'{robot}:{k}', p.embodiment.scaled(f))
        for k, f in BODY_SCALE_FACTORS.items()
    }


def square_sizes(base: str = 'turtlebot4') -> dict[str, RobotProfile]:
    """'S', 'S+', 'M', 'M+', 'L' square footprints on the height and limits of ``base``."""
    p = robot_profile(base)
    e = p.embodiment
    return {
        k: _with_body(p, f'{base}:{k}', Embodiment(s, s, e.height, e.max_traversable_height))
        for k, s in SIZE_FOOTPRINTS_M.items()
    }
