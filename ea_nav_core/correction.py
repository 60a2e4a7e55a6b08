"""The Risk-Aware Correction output space: 19 yaw bins and the rule that picks one.

Angles are degrees, counter-clockwise positive (REP-103: x forward, y left).
"""

from __future__ import annotations

import numpy as np

__all__ = ['BINS_DEG', 'decode_correction', 'rotate_trajectory', 'verified_correction']

# -45, -40, ..., 45 degrees: theta_max = 45, bin interval 5 (paper Sec. 3.2, appendix table).
BINS_DEG: np.ndarray = np.arange(-45, 46, 5).astype(np.float64)
BINS_DEG.setflags(write=False)


def decode_correction(p, tau: float) -> float | None:
    """The feasible bin of smallest |angle|; ``None`` when no bin has ``p > tau``.

    ``p`` holds the 19 per-bin feasibility probabilities. Ties between +b and -b go to the
    negative (clockwise, turn right) bin; this is what ``argmin`` gives over ``BINS_DEG`` sorted
    ascending, and it is fixed so that replays are deterministic.
    """
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    if p.shape != BINS_DEG.shape:
        raise ValueError(f'correction probabilities must have {BINS_DEG.size} bins, got {p.size}')
    feasible = p > tau
    if not feasible.any():
        return None
    cost = np.where(feasible, np.abs(BINS_DEG), np.inf)
    return float(BINS_DEG[int(np.argmin(cost))])


def verified_correction(p, bin_min_distance_m, tau: float, min_clearance_m: float):
    """``decode_correction`` over the bins that also clear ``min_clearance_m``: bin i counts
    only when ``p[i] > tau`` and ``bin_min_distance_m[i]`` (Spatial Perception's smallest
    predicted distance along the plan rotated by bin i, metres) >= ``min_clearance_m``.
    ``None`` when no bin passes both."""
    p = np.asarray(p, dtype=np.float64).reshape(-1)
    d = np.asarray(bin_min_distance_m, dtype=np.float64).reshape(-1)
    if d.shape != BINS_DEG.shape:
        raise ValueError(f'bin distances must have {BINS_DEG.size} bins, got {d.size}')
    ok = d >= float(min_clearance_m)  # NaN never clears
    if not ok.any():
        return None
    return decode_correction(np.where(ok, p, -np.inf), tau)


def rotate_trajectory(waypoints, angle_deg: float, origin=None) -> np.ndarray:
    """Rotate the whole trajectory about w0 by ``angle_deg`` (CCW positive).

    ``waypoints``: (H, 2) or (..., H, 2) in metres. By default w0 is the trajectory's first point
    (docs/DESIGN.md, "Correction bins"). The policy's plans hold w1..wH in the base frame with
    the robot at the origin, so it passes ``origin=(0, 0)``: the robot is w0. Returns a new
    float64 array.
    """
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim < 2 or w.shape[-1] != 2:
        raise ValueError(f'waypoints must be (..., H, 2), got {w.shape}')
    a = np.deg2rad(angle_deg)
    c, s = np.cos(a), np.sin(a)
    rot = np.array([[c, -s], [s, c]])
    w0 = w[..., :1, :] if origin is None else np.asarray(origin, dtype=np.float64).reshape(1, 2)
    return (w - w0) @ rot.T + w0
