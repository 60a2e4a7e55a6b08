"""Risk-Aware Correction (paper Fig. 2): feasibility of the 19 global yaw offsets.

z = Transformer([z*_context, z_dist + e_dist, MLP(z_traj)])
s = AttnPool_8->1(z at the distance positions)         distance summary (B, d)
c = AttnPool_9->1([s, z at the trajectory positions])  token aggregation (B, d)
logits = MLP_3(c) (B, 19); p_corr = sigmoid(logits), one independent probability per bin
(multi-hot: several directions may be feasible).
"""

from __future__ import annotations

import torch
from torch import nn

from .layers import MLP, AttentionPool, Transformer

__all__ = ['RiskAwareCorrection']


class RiskAwareCorrection(nn.Module):
    def __init__(self, cfg) -> None:
        super().__init__()
        d = cfg.width
        self.traj_encoder = MLP(2, d, d, layers=2)
        self.traj_pos = nn.Parameter(torch.zeros(1, cfg.horizon, d))
        self.dist_embed = nn.Parameter(torch.zeros(1, 1, d))  # marks the distance tokens
        nn.init.trunc_normal_(self.traj_pos, std=0.02)
        nn.init.trunc_normal_(self.dist_embed, std=0.02)
        self.transformer = Transformer(
            d, cfg.heads, cfg.correction_layers, cfg.mlp_ratio, cfg.dropout
        )
        self.distance_pool = AttentionPool(d, cfg.heads)
        self.token_pool = AttentionPool(d, cfg.heads)
        self.head = MLP(d, d, cfg.num_bins, layers=3)

    def forward(
        self, context: torch.Tensor, z_dist: torch.Tensor, traj: torch.Tensor
    ) -> torch.Tensor:
        """context (B, N_c, d), z_dist (B, H, d), normalised traj (B, H, 2) -> logits (B, 19)."""
        H = traj.shape[1]
        tokens = self.traj_encoder(traj) + self.traj_pos
        z = self.transformer(
            torch.cat([context, z_dist + self.dist_embed, tokens], dim=1), keep_last=2 * H
        )
        z_dist_out, z_corr = z[:, :H], z[:, H:]
        summary = self.distance_pool(z_dist_out)  # (B, d)
        pooled = self.token_pool(torch.cat([summary.unsqueeze(1), z_corr], dim=1))  # (B, d)
        return self.head(pooled)
