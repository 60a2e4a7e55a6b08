"""EA-Nav training objectives: behaviour cloning, distance regression, multi-hot bin BCE."""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ['action_loss', 'distance_loss', 'gate_loss', 'correction_loss', 'masked_mean']


def masked_mean(per_sample: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean of (B,) values over ``mask`` (B,) bool; 0 (still on the graph) when none is set."""
    mask = mask.to(per_sample.dtype)
    return (per_sample * mask).sum() / mask.sum().clamp(min=1.0)


def action_loss(
    pred_deltas_n: torch.Tensor, target_deltas_n: torch.Tensor, dim_weights=None
) -> torch.Tensor:
    """BC: mean squared error over (B, H, 3) normalised (dx, dy, dyaw), each of the three
    terms multiplied by ``dim_weights`` (3,) when given (mean over B and H, sum over the three
    divided by 3, so weights of 1 give the plain MSE)."""
    if dim_weights is None:
        return F.mse_loss(pred_deltas_n, target_deltas_n)
    w = torch.as_tensor(dim_weights, dtype=pred_deltas_n.dtype, device=pred_deltas_n.device)
    return ((pred_deltas_n - target_deltas_n) ** 2 * w).mean()


def distance_loss(
    pred_m: torch.Tensor,
    target_m: torch.Tensor,
    mask: torch.Tensor,
    max_distance_m: float,
    beta_m: float,
    near_gain: float = 0.0,
    near_scale_m: float = 0.5,
) -> torch.Tensor:
    """Huber (smooth L1, ``beta_m``) on (B, H) distances; targets clipped at ``max_distance_m``.

    Each waypoint's term is weighted ``1 + near_gain * exp(-max(target, 0) / near_scale_m)``
    (``near_gain`` 0: the plain mean), so errors near and inside obstacles weigh more.
    """
    target = target_m.clamp(max=max_distance_m)
    per = F.smooth_l1_loss(pred_m, target, beta=beta_m, reduction='none')
    if near_gain > 0.0:
        per = per * (1.0 + near_gain * torch.exp(-target.clamp(min=0.0) / near_scale_m))
    return masked_mean(per.mean(dim=-1), mask)


def gate_loss(
    pred_m: torch.Tensor,
    target_m: torch.Tensor,
    mask: torch.Tensor,
    delta_m: float,
    temperature_m: float,
) -> torch.Tensor:
    """Logistic loss of the risk gate's own decision: is the trajectory's predicted minimum
    distance (B, H) -> (B,) under ``delta_m`` exactly when its label's minimum is.

    ``sigmoid((delta - min_pred) / temperature)`` is the predicted probability of "high risk",
    the label ``min(target) < delta``; the gradient reaches the waypoint that holds the minimum.
    The per-waypoint Huber of ``distance_loss`` spends itself on every waypoint alike, far
    ones included; this term is spent where the node's gate decides.
    """
    logits = (delta_m - pred_m.min(dim=-1).values) / temperature_m
    label = (target_m.min(dim=-1).values < delta_m).to(logits.dtype)
    per = F.binary_cross_entropy_with_logits(logits, label, reduction='none')
    return masked_mean(per, mask)


def correction_loss(
    logits: torch.Tensor, feasible: torch.Tensor, mask: torch.Tensor
) -> torch.Tensor:
    """Multi-hot binary cross-entropy over (B, 19) bins, on the samples in ``mask``."""
    per = F.binary_cross_entropy_with_logits(
        logits, feasible.to(logits.dtype), reduction='none'
    ).mean(dim=-1)
    return masked_mean(per, mask)
