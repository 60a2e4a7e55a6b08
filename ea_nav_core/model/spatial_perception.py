"""Spatial Perception (paper Fig. 2): nearest-obstacle distance at each waypoint.

z_dist = Transformer([z*_context, MLP(z_traj)])[trajectory positions]   (B, H, d)
d_hat_i = MLP_3([z_dist_i, w_i, m])                                       (B, H), metres
The trajectory is an input, not computed here (the sequential, decoupled design): training can
feed augmented high-risk trajectories, inference feeds the predicted (or corrected) one.
"""

from __future__ import annotations

import torch
from torch import nn

from .layers import MLP, Transformer

__all__ = ['SpatialPerception']


class SpatialPerception(nn.Module):
    def __init__(self, cfg) -> None:
        super().__init__()
        d = cfg.width
        self.traj_encoder = MLP(2, d, d, layers=2)
        self.traj_pos = nn.Parameter(torch.zeros(1, cfg.horizon, d))
        nn.init.trunc_normal_(self.traj_pos, std=0.02)
        self.transformer = Transformer(
            d, cfg.heads, cfg.spatial_layers, cfg.mlp_ratio, cfg.dropout
        )
        self.head = MLP(d + 2 + 4, d, 1, layers=3)

    def forward(
        self, context: torch.Tensor, traj: torch.Tensor, embodiment: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised context (B, N_c, d), traj (B, H, 2), m (B, 4) -> (raw (B, H), z_dist)."""
        H = traj.shape[1]
        tokens = self.traj_encoder(traj) + self.traj_pos
        z_dist = self.transformer(torch.cat([context, tokens], dim=1), keep_last=H)  # (B, H, d)
        m = embodiment.unsqueeze(1).expand(-1, H, -1)
        raw = self.head(torch.cat([z_dist, traj, m], dim=-1)).squeeze(-1)
        return raw, z_dist
