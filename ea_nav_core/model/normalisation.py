"""Input / output normalisation of EA-Nav, as buffers so the constants travel with the weights."""

from __future__ import annotations

import torch
from torch import nn

__all__ = ['Normaliser']


class Normaliser(nn.Module):
    """Maps physical units (metres, m/s, rad/s, raw pixels) to the network's scale and back."""

    def __init__(self, cfg) -> None:
        super().__init__()
        f32 = torch.float32
        self.register_buffer('rgb_mean', torch.tensor(cfg.rgb_mean, dtype=f32).view(1, 3, 1, 1))
        self.register_buffer('rgb_std', torch.tensor(cfg.rgb_std, dtype=f32).view(1, 3, 1, 1))
        self.register_buffer('max_depth_m', torch.tensor(cfg.max_depth_m, dtype=f32))
        self.register_buffer('goal_scale_m', torch.tensor(cfg.goal_scale_m, dtype=f32))
        self.register_buffer('embodiment_mean', torch.tensor(cfg.embodiment_mean, dtype=f32))
        self.register_buffer('embodiment_scale', torch.tensor(cfg.embodiment_scale, dtype=f32))
        self.register_buffer('traj_scale_m', torch.tensor(cfg.traj_scale_m, dtype=f32))
        self.register_buffer('distance_scale_m', torch.tensor(cfg.distance_scale_m, dtype=f32))
        dt = cfg.horizon_dt_s
        v, w = cfg.linear_speed_scale_mps, cfg.angular_speed_scale_radps
        # (dx, dy, dyaw) per step are divided by (v dt, v dt, w dt): unit scale at full speed.
        self.register_buffer('delta_scale', torch.tensor([v * dt, v * dt, w * dt], dtype=f32))

    def rgb(self, rgb01: torch.Tensor) -> torch.Tensor:
        """(..., 3, S, S) in [0, 1] -> mean/std normalised."""
        shape = rgb01.shape
        x = rgb01.reshape(-1, *shape[-3:])
        return ((x - self.rgb_mean.to(x.dtype)) / self.rgb_std.to(x.dtype)).reshape(shape)

    def depth(self, depth_m: torch.Tensor) -> torch.Tensor:
        """Metres, NaN / inf / <= 0 invalid -> [0, 1] with 0 for invalid (no return)."""
        valid = torch.isfinite(depth_m) & (depth_m > 0)
        d = torch.where(valid, depth_m, torch.zeros_like(depth_m))
        return d.clamp(max=float(self.max_depth_m)) / self.max_depth_m.to(d.dtype)

    def goal(self, goal_m: torch.Tensor) -> torch.Tensor:
        return goal_m / self.goal_scale_m.to(goal_m.dtype)

    def embodiment(self, m: torch.Tensor) -> torch.Tensor:
        return (m - self.embodiment_mean.to(m.dtype)) / self.embodiment_scale.to(m.dtype)

    def traj(self, waypoints_m: torch.Tensor) -> torch.Tensor:
        return waypoints_m / self.traj_scale_m.to(waypoints_m.dtype)

    def distance_out(self, raw: torch.Tensor) -> torch.Tensor:
        return raw * self.distance_scale_m.to(raw.dtype)

    def deltas_out(self, raw: torch.Tensor) -> torch.Tensor:
        """Network scale -> (dx [m], dy [m], dyaw [rad])."""
        return raw * self.delta_scale.to(raw.dtype)

    def deltas_in(self, deltas: torch.Tensor) -> torch.Tensor:
        return deltas / self.delta_scale.to(deltas.dtype)
