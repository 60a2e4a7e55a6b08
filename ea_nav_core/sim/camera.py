"""RGB-D pinhole camera rendered by MuJoCo ray casting (``mujoco.mj_multiRay``, one call a frame).

Frames: the camera optical frame is z forward, x right, y down (REP-103 ``*_optical_frame``);
the camera sits ``forward_m`` ahead of the base centre at ``height_m`` above the floor, pitched
down by ``pitch_rad``. Pixel (u, v) has its centre at (u, v) in the image, so
K = [[f, 0, (W-1)/2], [0, f, (H-1)/2], [0, 0, 1]] with f = (W/2) / tan(hfov/2) (square pixels).

Depth is z-depth (along the optical axis, not ray length) in metres, NaN where nothing was hit
within ``max_range_m`` or closer than ``min_range_m``, or where dropout removed it. Noise, when
on, is Gaussian with sigma = ``depth_noise_per_m`` * z^2 (RealSense-like, grows with z^2).
RGB = surface colour x (ambient + diffuse * |cos(angle between ray and surface normal)|), with a
checker on the floor and stripes / checker patterns on boxes, all computed from the hit point.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco
import numpy as np

from ea_nav_core.sim.mjcf import BODY_GROUP, FLOOR_GROUP, OBSTACLE_GROUP, SimModel
from ea_nav_core.sim.worlds import World

__all__ = ['CameraConfig', 'RayCamera', 'intrinsics_matrix']

SKY_RGB = np.array([0.72, 0.82, 0.93])
_AMBIENT = 0.35
_STRIPE_M = 0.1
_BOX_CHECKER_M = 0.2
_FLOOR_PATTERN = 3


@dataclass(frozen=True)
class CameraConfig:
    """Image size in pixels, horizontal field of view, range limits and sensor noise."""

    width: int = 64
    height: int = 64
    hfov_deg: float = 87.0  # RealSense D435 depth field of view
    max_range_m: float = 10.0
    min_range_m: float = 0.05
    depth_noise_per_m: float = 0.0  # sigma_z = this * z^2 (m); ~0.003 resembles a D435
    dropout: float = 0.0  # probability a depth pixel is invalid (NaN)

    def __post_init__(self) -> None:
        if int(self.width) <= 0 or int(self.height) <= 0:
            raise ValueError(
                f'camera width/height must be > 0 pixels, got {self.width}x{self.height}'
            )
        if not 1.0 <= self.hfov_deg < 179.0:
            raise ValueError(f'camera hfov_deg must be in [1, 179), got {self.hfov_deg}')
        if not 0.0 <= self.min_range_m < self.max_range_m:
            raise ValueError(
                'camera needs 0 <= min_range_m < max_range_m, got '
                f'{self.min_range_m} and {self.max_range_m}'
            )
        if self.depth_noise_per_m < 0.0 or not 0.0 <= self.dropout < 1.0:
            raise ValueError('camera depth_noise_per_m must be >= 0 and dropout in [0, 1)')


def intrinsics_matrix(config: CameraConfig) -> np.ndarray:
    """(3, 3) float64 pinhole K for ``config`` (see the module docstring)."""
    f = (config.width / 2.0) / math.tan(math.radians(config.hfov_deg) / 2.0)
    return np.array(
        [[f, 0.0, (config.width - 1) / 2.0], [0.0, f, (config.height - 1) / 2.0], [0.0, 0.0, 1.0]]
    )


class RayCamera:
    """Renders (rgb uint8 (H, W, 3), depth float32 (H, W)) from a floor pose of the body."""

    def __init__(
        self,
        sim_model: SimModel,
        data: mujoco.MjData,
        world: World,
        config: CameraConfig,
        height_m: float,
        pitch_rad: float,
        forward_m: float = 0.0,
        seed: int = 0,
    ):
        self.config = config
        self.height_m, self.pitch_rad, self.forward_m = (
            float(height_m),
            float(pitch_rad),
            forward_m,
        )
        self.K = intrinsics_matrix(config)
        self._model, self._data = sim_model.model, data
        self._body_id = sim_model.body_id
        self._rng = np.random.default_rng([int(seed), 11])
        n = config.width * config.height
        self._n = n
        u, v = np.meshgrid(np.arange(config.width), np.arange(config.height))
        f, cx, cy = self.K[0, 0], self.K[0, 2], self.K[1, 2]
        optical = np.stack([(u - cx) / f, (v - cy) / f, np.ones_like(u, float)], -1).reshape(-1, 3)
        norm = np.linalg.norm(optical, axis=1)
        self._cos_axis = 1.0 / norm  # z-depth = ray length * cos(angle to the optical axis)
        optical /= norm[:, None]
        # optical -> base (x fwd, y left, z up), then pitch down about base y
        base = np.stack([optical[:, 2], -optical[:, 0], -optical[:, 1]], -1)
        cp, sp = math.cos(self.pitch_rad), math.sin(self.pitch_rad)
        self._rays_base = np.stack(
            [cp * base[:, 0] + sp * base[:, 2], base[:, 1], -sp * base[:, 0] + cp * base[:, 2]], -1
        )
        self._vec = np.empty(n * 3)
        self._geomid = np.empty(n, np.int32)
        self._dist = np.empty(n)
        self._normal = np.empty(n * 3)
        self._groups = np.zeros(6, np.uint8)
        self._groups[[FLOOR_GROUP, OBSTACLE_GROUP]] = 1
        assert BODY_GROUP not in (FLOOR_GROUP, OBSTACLE_GROUP)
        ngeom = sim_model.model.ngeom
        self._geom_rgb = np.tile(SKY_RGB, (ngeom + 1, 1))  # last row: no hit
        self._geom_rgb[:ngeom] = sim_model.model.geom_rgba[:, :3]
        self._geom_pattern = np.zeros(ngeom + 1, np.int8)
        for i, box in enumerate(world.obstacles):
            self._geom_pattern[sim_model.obstacle_geoms[i]] = box.pattern
        self._geom_pattern[sim_model.floor_geom] = _FLOOR_PATTERN
        self._floor_rgb = np.array(world.floor_rgb, np.float64)
        self._floor_checker_m = world.floor_checker_m

    def origin(self, x_m: float, y_m: float, yaw_rad: float) -> np.ndarray:
        """Camera centre in the world frame for a body pose."""
        return np.array(
            [
                x_m + self.forward_m * math.cos(yaw_rad),
                y_m + self.forward_m * math.sin(yaw_rad),
                self.height_m,
            ]
        )

    def render(self, x_m: float, y_m: float, yaw_rad: float):
        c, s = math.cos(yaw_rad), math.sin(yaw_rad)
        rb = self._rays_base
        vec = self._vec.reshape(-1, 3)
        vec[:, 0] = c * rb[:, 0] - s * rb[:, 1]
        vec[:, 1] = s * rb[:, 0] + c * rb[:, 1]
        vec[:, 2] = rb[:, 2]
        pnt = self.origin(x_m, y_m, yaw_rad)
        mujoco.mj_multiRay(
            self._model,
            self._data,
            pnt,
            self._vec,
            self._groups,
            1,
            self._body_id,
            self._geomid,
            self._dist,
            self._normal,
            self._n,
            self.config.max_range_m,
        )
        hit = self._geomid >= 0
        dist = np.where(hit, self._dist, np.nan)
        z = dist * self._cos_axis
        cfg = self.config
        if cfg.depth_noise_per_m > 0.0:
            z = z + self._rng.standard_normal(self._n) * (cfg.depth_noise_per_m * z * z)
        invalid = ~(z >= cfg.min_range_m) | (z > cfg.max_range_m)
        if cfg.dropout > 0.0:
            invalid |= self._rng.random(self._n) < cfg.dropout
        z[invalid] = np.nan
        depth = z.astype(np.float32).reshape(cfg.height, cfg.width)

        gid = np.where(hit, self._geomid, len(self._geom_rgb) - 1)
        rgb = self._geom_rgb[gid]
        pattern = self._geom_pattern[gid]
        point = pnt + vec * np.where(hit, self._dist, 0.0)[:, None]
        floor = pattern == _FLOOR_PATTERN
        if floor.any():
            q = np.floor(point[floor, :2] / self._floor_checker_m).astype(np.int64)
            rgb[floor] = self._floor_rgb[(q[:, 0] + q[:, 1]) & 1]
        stripes = pattern == 1
        if stripes.any():
            dark = (np.floor(point[stripes, 2] / _STRIPE_M).astype(np.int64) & 1) == 1
            rgb[np.flatnonzero(stripes)[dark]] *= 0.7
        checker = pattern == 2
        if checker.any():
            q = np.floor(point[checker] / _BOX_CHECKER_M).astype(np.int64)
            dark = (q.sum(axis=1) & 1) == 1
            rgb[np.flatnonzero(checker)[dark]] *= 0.6
        normal = self._normal.reshape(-1, 3)
        cos = np.abs(np.einsum('ij,ij->i', normal, vec))
        shade = np.where(hit, _AMBIENT + (1.0 - _AMBIENT) * cos, 1.0)
        rgb = np.clip(rgb * shade[:, None] * 255.0, 0.0, 255.0).astype(np.uint8)
        return rgb.reshape(cfg.height, cfg.width, 3), depth
