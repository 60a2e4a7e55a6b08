"""Action Prediction (paper Fig. 2): 2-layer MLP, H x d -> H x 3.

The three numbers per step are (dx, dy, dyaw) in network scale: the motion of step i in the
frame of pose i-1, divided by (v_s dt, v_s dt, w_s dt) (``Normaliser.delta_scale``). They become
the (v, w) action with ``kinematics.deltas_to_actions`` (heading change and chord length) and
the waypoints w1..wH by integrating those actions exactly (``kinematics.actions_to_waypoints``),
so the trajectory handed to Spatial Perception is always drivable by a unicycle.
"""

from __future__ import annotations

import torch
from torch import nn

from .layers import MLP

__all__ = ['ActionPrediction']


class ActionPrediction(nn.Module):
    def __init__(self, cfg) -> None:
        super().__init__()
        self.mlp = MLP(cfg.width, cfg.width, 3, layers=2)

    def forward(self, action_tokens: torch.Tensor) -> torch.Tensor:
        """(B, H, d) -> (B, H, 3) normalised (dx, dy, dyaw)."""
        return self.mlp(action_tokens)
