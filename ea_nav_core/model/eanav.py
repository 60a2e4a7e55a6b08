"""EANav: Input Encoder -> Action Prediction -> Spatial Perception -> Risk-Aware Correction.

Units at the boundary of this module: images in [0, 1] (B, k, 3, S, S), depth in metres
(B, 1, S, S) with NaN / 0 invalid, goal (B, 2) metres in the base frame, embodiment m (B, 4)
metres, trajectories (B, H, 2) metres in the base frame, actions (B, H, 2) (v m/s, w rad/s),
distances (B, H) metres. Normalisation happens inside (``Normaliser`` buffers).

Training: ``forward(batch, stage)`` -> (loss, logs). Inference: ``encode_frames`` (once per camera
frame, cacheable), ``encode_depth``, then ``forward_from_cache`` and ``predict_distances`` /
``predict_feasibility``; ``ea_nav_core.policy.Policy`` runs the correction gate on top.
"""

from __future__ import annotations

import torch
from torch import nn

from . import kinematics, losses
from .action_prediction import ActionPrediction
from .config import GATE_TEMPERATURE_M, EANavConfig
from .input_encoder import InputEncoder
from .normalisation import Normaliser
from .risk_aware_correction import RiskAwareCorrection
from .spatial_perception import SpatialPerception

__all__ = ['EANav']

_BATCH_KEYS = ('rgb', 'depth', 'goal', 'embodiment', 'actions')
_FINETUNE_KEYS = ('traj', 'dist', 'feasible', 'dist_mask', 'corr_mask')


class EANav(nn.Module):
    def __init__(self, cfg: EANavConfig, load_pretrained: bool = True) -> None:
        """``load_pretrained``: read ``cfg.rgb_weights_path`` / ``depth_weights_path`` if set."""
        super().__init__()
        if not isinstance(cfg, EANavConfig):
            raise TypeError(f'EANav needs an EANavConfig, got {type(cfg).__name__}')
        self.cfg = cfg
        self.normaliser = Normaliser(cfg)
        self.input_encoder = InputEncoder(cfg, load_pretrained)
        self.action_prediction = ActionPrediction(cfg)
        self.spatial_perception = SpatialPerception(cfg)
        self.risk_aware_correction = RiskAwareCorrection(cfg)

    @property
    def compute_dtype(self) -> torch.dtype:
        """dtype of the transformer weights (float32, or bfloat16 on the fast path)."""
        return self.input_encoder.action_queries.dtype

    def set_frozen(self, rgb: bool | None = None, depth: bool | None = None) -> None:
        """Freeze / unfreeze the image encoders (the paper freezes both when fine-tuning)."""
        self.input_encoder.set_frozen(rgb=rgb, depth=depth)

    # --- inference pieces ------------------------------------------------------------------
    def encode_frames(self, rgb01: torch.Tensor) -> torch.Tensor:
        """(B, T, 3, S, S) in [0, 1] -> (B, T, n_f, C_enc) per-frame RGB features."""
        x = self.normaliser.rgb(rgb01.float()).to(self.compute_dtype)
        return self.input_encoder.encode_frames(x)

    def encode_depth(self, depth_m: torch.Tensor) -> torch.Tensor:
        """(B, 1, S, S) metres (NaN / 0 invalid) -> (B, n_d, d) depth tokens."""
        x = self.normaliser.depth(depth_m.float()).to(self.compute_dtype)
        return self.input_encoder.encode_depth(x)

    def encode_context(
        self,
        rgb_feats: torch.Tensor,
        depth_tokens: torch.Tensor,
        goal_m: torch.Tensor,
        embodiment_m: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """-> (z*_context (B, N_c, d), z*_action (B, H, d))."""
        dt = self.compute_dtype
        return self.input_encoder(
            rgb_feats.to(dt),
            depth_tokens.to(dt),
            self.normaliser.goal(goal_m.float()).to(dt),
            self.normaliser.embodiment(embodiment_m.float()).to(dt),
        )

    def predict_actions(self, action_tokens: torch.Tensor):
        """(B, H, d) -> (normalised deltas (B, H, 3), actions (B, H, 2), waypoints (B, H, 2)).

        Kinematics run in float32 whatever the compute dtype.
        """
        deltas_n = self.action_prediction(action_tokens).float()
        actions = kinematics.deltas_to_actions(
            self.normaliser.deltas_out(deltas_n), self.cfg.horizon_dt_s
        )
        return deltas_n, actions, kinematics.actions_to_waypoints(actions, self.cfg.horizon_dt_s)

    def predict_distances(
        self, context: torch.Tensor, traj_m: torch.Tensor, embodiment_m: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """-> (nearest-obstacle distance per waypoint (B, H) metres, z_dist (B, H, d))."""
        dt = self.compute_dtype
        raw, z_dist = self.spatial_perception(
            context,
            self.normaliser.traj(traj_m.float()).to(dt),
            self.normaliser.embodiment(embodiment_m.float()).to(dt),
        )
        return self.normaliser.distance_out(raw.float()), z_dist

    def predict_feasibility_logits(
        self, context: torch.Tensor, z_dist: torch.Tensor, traj_m: torch.Tensor
    ) -> torch.Tensor:
        """-> (B, 19) logits; sigmoid gives p_corr over ``BINS_DEG``."""
        traj = self.normaliser.traj(traj_m.float()).to(self.compute_dtype)
        return self.risk_aware_correction(context, z_dist, traj).float()

    def forward_from_cache(
        self,
        rgb_feats: torch.Tensor,
        depth_tokens: torch.Tensor,
        goal_m: torch.Tensor,
        embodiment_m: torch.Tensor,
    ) -> dict:
        """Context, the raw plan and its distances from cached encodings.

        Returns a dict of tensors: ``context`` (B, N_c, d), ``actions`` (B, H, 2),
        ``waypoints`` (B, H, 2), ``distances`` (B, H), ``z_dist`` (B, H, d).
        """
        context, action_tokens = self.encode_context(rgb_feats, depth_tokens, goal_m, embodiment_m)
        _, actions, waypoints = self.predict_actions(action_tokens)
        distances, z_dist = self.predict_distances(context, waypoints, embodiment_m)
        return {
            'context': context,
            'actions': actions,
            'waypoints': waypoints,
            'distances': distances,
            'z_dist': z_dist,
        }

    def plan(
        self,
        rgb01: torch.Tensor,
        depth_m: torch.Tensor,
        goal_m: torch.Tensor,
        embodiment_m: torch.Tensor,
    ) -> dict:
        """Everything from raw batch tensors (no cache): ``forward_from_cache`` + ``p_corr``."""
        out = self.forward_from_cache(
            self.encode_frames(rgb01), self.encode_depth(depth_m), goal_m, embodiment_m
        )
        logits = self.predict_feasibility_logits(out['context'], out['z_dist'], out['waypoints'])
        out['p_corr'] = torch.sigmoid(logits)
        return out

    # --- training ----------------------------------------------------------------------------
    def forward(self, batch: dict, stage: str = 'finetune') -> tuple[torch.Tensor, dict]:
        """Weighted training loss and float logs.

        ``stage='pretrain'``: behaviour cloning only (the action branch; spatial and correction
        heads are not run). ``stage='finetune'``: BC + distance regression on ``batch['traj']``
        (samples in ``dist_mask``) + multi-hot BCE on the bins (samples in ``corr_mask``).
        """
        if stage not in ('pretrain', 'finetune'):
            raise ValueError(f"stage must be 'pretrain' or 'finetune', got {stage!r}")
        needed = _BATCH_KEYS + (_FINETUNE_KEYS if stage == 'finetune' else ())
        missing = [k for k in needed if k not in batch]
        if missing:
            raise KeyError(f'training batch is missing {missing} for stage {stage!r}')
        cfg = self.cfg
        rgb_feats = self.encode_frames(batch['rgb'])
        depth_tokens = self.encode_depth(batch['depth'])
        context, action_tokens = self.encode_context(
            rgb_feats, depth_tokens, batch['goal'], batch['embodiment']
        )
        deltas_n, actions, waypoints = self.predict_actions(action_tokens)
        target_actions = batch['actions'].float()
        target_n = self.normaliser.deltas_in(
            kinematics.actions_to_deltas(target_actions, cfg.horizon_dt_s)
        )
        loss_action = losses.action_loss(deltas_n, target_n, cfg.action_dim_weights)
        loss = cfg.action_loss_weight * loss_action
        with torch.no_grad():
            target_wp = kinematics.actions_to_waypoints(target_actions, cfg.horizon_dt_s)
            ade = (waypoints - target_wp).norm(dim=-1).mean()
        logs = {'loss_action': float(loss_action.detach()), 'waypoint_ade_m': float(ade)}
        with torch.no_grad():  # a blind model (constant image tokens) shows as ~0 here
            logs['rgb_feature_std'] = float(rgb_feats.float().std(0).mean())
            logs['depth_token_std'] = float(depth_tokens.float().std(0).mean())
        if stage == 'finetune':
            shared = context if cfg.sub_grad else context.detach()
            dist, z_dist = self.predict_distances(shared, batch['traj'], batch['embodiment'])
            loss_dist = losses.distance_loss(
                dist,
                batch['dist'].float(),
                batch['dist_mask'].bool(),
                cfg.max_distance_m,
                cfg.distance_huber_beta_m,
                cfg.distance_near_gain,
                cfg.distance_near_scale_m,
            )
            if cfg.distance_gate_weight > 0.0:
                loss_gate = losses.gate_loss(
                    dist,
                    batch['dist'].float(),
                    batch['dist_mask'].bool(),
                    cfg.risk_threshold_m,
                    GATE_TEMPERATURE_M,
                )
                loss = loss + cfg.distance_gate_weight * loss_gate
                logs['loss_gate'] = float(loss_gate.detach())
            logits = self.predict_feasibility_logits(shared, z_dist, batch['traj'])
            loss_corr = losses.correction_loss(
                logits, batch['feasible'], batch['corr_mask'].bool()
            )
            loss = (
                loss
                + cfg.distance_loss_weight * loss_dist
                + cfg.correction_loss_weight * loss_corr
            )
            logs.update(
                loss_distance=float(loss_dist.detach()), loss_correction=float(loss_corr.detach())
            )
        logs['loss'] = float(loss.detach())
        return loss, logs
