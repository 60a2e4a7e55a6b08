"""The label of a still view (``train.scan_views``): the expert's plan from rest at a pose, and
its score as the node's look-around scores a plan. Shared by the views' generator
(``train.scan_views``) and the look-around's diagnostics (``evaluate.scan_choice``)."""

from __future__ import annotations

import numpy as np

__all__ = ['label_score', 'view_label']


def view_label(planner, body, pose, horizon: int = 8, horizon_dt_s: float = 0.2):
    """(H, 3) world-frame poses of the expert's plan from rest at ``pose`` (x, y, yaw) at the
    model's horizon steps, or None where the expert has no path from there."""
    from ea_nav_core.sim.expert import expert_plan
    from ea_nav_core.sim.simulator import CONTROL_DT_S

    stride = int(round(horizon_dt_s / CONTROL_DT_S))
    plan = expert_plan(planner, body, pose, 0.0, 0.0, horizon * stride, CONTROL_DT_S)
    if plan is None:
        return None
    return np.asarray(plan[0][stride - 1 :: stride], np.float32)


def label_score(pose, label, max_linear_speed: float, horizon_dt_s: float = 0.2) -> float:
    """A view label's score as the look-around scores a plan (``heading_scan.plan_score``
    without the risk test): its mean forward speed over the horizon / ``max_linear_speed``."""
    from ea_nav_core.data.samples import poses_to_actions

    chain = np.concatenate([np.asarray(pose, np.float64)[None], label], axis=0)
    return float(poses_to_actions(chain, horizon_dt_s)[:, 0].mean()) / max_linear_speed
