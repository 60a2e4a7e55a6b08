"""Input Encoder (paper Fig. 2, left): RGB history, depth, goal g and geometry m -> context.

z_context = [z_rgb (k * n_f), z_depth (n_d), z_g (1), z_m (1)] (B, N_c, d), then H action
query tokens join them in one transformer under the unidirectional mask (the paper's Uni-Mask):
queries attend to the context and to each other, context tokens attend to the context only, so
the context output does not depend on the queries and stays clean for the downstream heads.
"""

from __future__ import annotations

import torch
from torch import nn

from .encoders import build_encoders
from .layers import MLP, Transformer

__all__ = ['InputEncoder']


def _param(*shape: int) -> nn.Parameter:
    p = nn.Parameter(torch.zeros(*shape))
    nn.init.trunc_normal_(p, std=0.02)
    return p


class InputEncoder(nn.Module):
    def __init__(self, cfg, load_pretrained: bool = True) -> None:
        super().__init__()
        d = cfg.width
        self.cfg = cfg
        self.rgb_encoder, self.depth_encoder = build_encoders(cfg, load_pretrained)
        self.rgb_proj = nn.Sequential(
            nn.LayerNorm(self.rgb_encoder.out_dim), nn.Linear(self.rgb_encoder.out_dim, d)
        )
        self.depth_proj = nn.Sequential(
            nn.LayerNorm(self.depth_encoder.out_dim), nn.Linear(self.depth_encoder.out_dim, d)
        )
        self.rgb_pos = _param(1, 1, cfg.rgb_tokens_per_frame, d)  # where in the frame
        self.rgb_time = _param(1, cfg.history, 1, d)  # which history slot (0 = oldest)
        self.depth_pos = _param(1, cfg.num_depth_tokens, d)
        self.goal_mlp = MLP(2, d, d, layers=2)
        self.geometry_mlp = MLP(4, d, d, layers=2)
        self.geometry_constant = _param(1, 1, d)  # z_m when use_embodiment_token is False
        self.action_queries = _param(1, cfg.horizon, d)
        self.transformer = Transformer(
            d, cfg.heads, cfg.encoder_layers, cfg.mlp_ratio, cfg.dropout
        )
        n_c, n_all = cfg.num_context_tokens, cfg.num_context_tokens + cfg.horizon
        allowed = torch.ones(n_all, n_all, dtype=torch.bool)  # True: row may attend to column
        if cfg.uni_mask:
            allowed[:n_c, n_c:] = False
        self.register_buffer('attention_allowed', allowed, persistent=False)
        self.set_frozen(rgb=cfg.freeze_rgb_encoder, depth=cfg.freeze_depth_encoder)

    def set_frozen(self, rgb: bool | None = None, depth: bool | None = None) -> None:
        """Freeze (True) or unfreeze (False) the image encoders; None leaves one as it is."""
        for enc, frozen in ((self.rgb_encoder, rgb), (self.depth_encoder, depth)):
            if frozen is not None:
                enc.requires_grad_(not frozen)

    @property
    def rgb_frozen(self) -> bool:
        return not any(p.requires_grad for p in self.rgb_encoder.parameters())

    def encode_frames(self, rgb: torch.Tensor) -> torch.Tensor:
        """(B, T, 3, S, S) normalised -> (B, T, n_f, C_enc) per-frame features (cacheable)."""
        B, T = rgb.shape[:2]
        flat = rgb.reshape(B * T, *rgb.shape[2:])
        if self.rgb_frozen:
            with torch.no_grad():
                feats = self.rgb_encoder(flat)
        else:
            feats = self.rgb_encoder(flat)
        return feats.reshape(B, T, *feats.shape[1:])

    def encode_depth(self, depth01: torch.Tensor) -> torch.Tensor:
        """(B, 1, S, S) normalised depth -> (B, n_d, d) depth tokens z_depth."""
        return self.depth_proj(self.depth_encoder(depth01)) + self.depth_pos

    def forward(
        self,
        rgb_feats: torch.Tensor,
        depth_tokens: torch.Tensor,
        goal: torch.Tensor,
        embodiment: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """Normalised inputs -> (z*_context (B, N_c, d), z*_action (B, H, d)).

        rgb_feats (B, k, n_f, C_enc) oldest frame first; depth_tokens (B, n_d, d);
        goal (B, 2); embodiment (B, 4).
        """
        B, k = rgb_feats.shape[:2]
        if k != self.cfg.history:
            raise ValueError(f'rgb history must hold k={self.cfg.history} frames, got {k}')
        z_rgb = (self.rgb_proj(rgb_feats) + self.rgb_pos + self.rgb_time).reshape(
            B, -1, self.cfg.width
        )  # (B, k * n_f, d)
        z_g = self.goal_mlp(goal).unsqueeze(1)  # (B, 1, d)
        if self.cfg.use_embodiment_token:
            z_m = self.geometry_mlp(embodiment).unsqueeze(1)
        else:
            z_m = self.geometry_constant.expand(B, -1, -1)
        queries = self.action_queries.expand(B, -1, -1)
        return self.run_transformer(torch.cat([z_rgb, depth_tokens, z_g, z_m], dim=1), queries)

    def run_transformer(
        self, context: torch.Tensor, queries: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """The masked transformer alone: (B, N_c, d), (B, H, d) -> same shapes."""
        n_c = context.shape[1]
        out = self.transformer(torch.cat([context, queries], dim=1), self.attention_allowed)
        return out[:, :n_c], out[:, n_c:]
