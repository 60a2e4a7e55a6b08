"""The paper's evaluation metrics (Sec. 4.1, Tables 2-4).

- Spatial Perception: TPR, TPR*, FAR, MAE (:func:`perception_metrics`).
- Risk-Aware Correction: CSR, MDA, IoU_bin (:func:`correction_metrics`) and the random
  correction baseline of Table 3 (:func:`random_correction_baseline`).
- Navigation: SR, CR, SPL (:func:`navigation_metrics`).
- Uncertainty of a rate: the Wilson score interval (:func:`wilson_interval`) and Newcombe's
  interval for the difference of two rates built from it (:func:`rate_difference_interval`).

Fractions are in [0, 1] (the paper prints percent). A fraction whose denominator is empty
(no truly high-risk sample for TPR, no episode for SR, ...) is NaN, never an exception.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M
from ea_nav_core.correction import BINS_DEG

__all__ = [
    'Episode',
    'correction_metrics',
    'navigation_metrics',
    'paired_difference',
    'paired_rate_difference_interval',
    'perception_metrics',
    'random_correction_baseline',
    'rate_difference_interval',
    'wilson_interval',
]


def _fraction(numerator, mask) -> float:
    n = int(np.count_nonzero(mask))
    return float(np.count_nonzero(numerator & mask)) / n if n else math.nan


def _distances(values, name: str) -> np.ndarray:
    a = np.asarray(values, dtype=np.float64)
    if a.ndim == 0 or a.ndim > 2:
        raise ValueError(
            f'{name} must be (N,) minimum distances or (N, H) per-waypoint '
            f'distances in metres, got shape {a.shape}'
        )
    if np.isnan(a).any():
        raise ValueError(f'{name} holds NaN')
    return a


def perception_metrics(pred_min, true_min, delta: float = DEFAULT_RISK_THRESHOLD_M) -> dict:
    """TPR, TPR_star, FAR and MAE of predicted against true minimum distances (metres).

    ``pred_min``, ``true_min``: (N,) minimum obstacle distance of each trajectory, or (N, H)
    per-waypoint distances (the minimum over H is then taken for the risk classes and MAE is
    taken over all N x H values, as the model predicts one distance per waypoint). A sample is
    high-risk when its minimum is < ``delta`` (the paper's delta_s = 0.5 m).

    - ``TPR``: truly high-risk samples predicted high-risk / truly high-risk samples;
    - ``TPR_star``: the same over the true collisions (true minimum < 0), same threshold;
    - ``FAR``: truly safe samples predicted high-risk / truly safe samples;
    - ``MAE``: mean absolute error in metres over all samples.

    Each is NaN when its denominator is empty. True distances may be +inf (no obstacle); such
    samples are safe and, being unbounded, left out of MAE.
    """
    pred = _distances(pred_min, 'pred_min')
    true = _distances(true_min, 'true_min')
    if pred.shape != true.shape:
        raise ValueError(f'pred_min {pred.shape} and true_min {true.shape} must match')
    if not math.isfinite(delta):
        raise ValueError(f'delta must be finite, got {delta!r}')
    if pred.ndim == 2:
        p_min, t_min = pred.min(axis=1), true.min(axis=1)
    else:
        p_min, t_min = pred, true
    pred_high = p_min < delta
    true_high = t_min < delta
    err = np.abs(pred - true)
    finite = np.isfinite(err)
    return {
        'TPR': _fraction(pred_high, true_high),
        'TPR_star': _fraction(pred_high, t_min < 0.0),
        'FAR': _fraction(pred_high, ~true_high),
        'MAE': float(err[finite].mean()) if finite.any() else math.nan,
    }


def _bins(values, name: str, dtype) -> np.ndarray:
    a = np.asarray(values, dtype=dtype)
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, BINS_DEG.size)
    if a.ndim != 2 or a.shape[1] != BINS_DEG.size:
        raise ValueError(
            f'{name} must be (N, {BINS_DEG.size}) over the correction bins, got shape {a.shape}'
        )
    return a


def _decode(p: np.ndarray, tau: float) -> np.ndarray:
    """(N,) index of the decoded bin (smallest |angle| with p > tau, ties to the negative,
    as :func:`ea_nav_core.correction.decode_correction`), -1 where none."""
    feasible = p > tau
    cost = np.where(feasible, np.abs(BINS_DEG)[None, :], np.inf)
    idx = np.argmin(cost, axis=1)
    return np.where(feasible.any(axis=1), idx, -1)


def correction_metrics(p, feasible, tau: float, high_risk=None) -> dict:
    """CSR, MDA and IoU_bin of predicted bin probabilities against feasible-bin labels.

    ``p``: (N, 19) probabilities over ``BINS_DEG``; ``feasible``: (N, 19) bool labels;
    ``tau``: the feasibility threshold. The samples are the high-risk samples (all of them,
    or those where the optional (N,) bool ``high_risk`` is True).

    - ``CSR``: fraction whose decoded bin (smallest |angle| with p > tau) is feasible; a sample
      with no bin above tau counts as a failure;
    - ``MDA``: mean |angle| in degrees of the decoded corrections (samples with one);
    - ``IoU_bin``: micro IoU of ``p > tau`` against ``feasible`` over all samples and bins.

    NaN where a denominator is empty (no sample; no decoded bin for MDA; no bin predicted or
    labelled feasible for IoU_bin).
    """
    p = _bins(p, 'p', np.float64)
    feas = _bins(feasible, 'feasible', bool)
    if p.shape != feas.shape:
        raise ValueError(f'p {p.shape} and feasible {feas.shape} must match')
    if np.isnan(p).any():
        raise ValueError('p holds NaN')
    if high_risk is not None:
        mask = np.asarray(high_risk, dtype=bool).reshape(-1)
        if mask.shape != (len(p),):
            raise ValueError(f'high_risk must be ({len(p)},) bool, got {mask.shape}')
        p, feas = p[mask], feas[mask]
    n = len(p)
    idx = _decode(p, tau)
    decoded = idx >= 0
    ok = decoded & feas[np.arange(n), np.maximum(idx, 0)]
    predicted = p > tau
    union = int(np.count_nonzero(predicted | feas))
    return {
        'CSR': float(ok.sum()) / n if n else math.nan,
        'MDA': float(np.abs(BINS_DEG[idx[decoded]]).mean()) if decoded.any() else math.nan,
        'IoU_bin': float(np.count_nonzero(predicted & feas)) / union if union else math.nan,
    }


def random_correction_baseline(feasible, rng=None, *, seed: int = 0) -> dict:
    """Table 3's random correction: an angle uniform in [-45, 45] degrees per sample.

    The angle is applied as the nearest bin (5 degree steps; the bin edges at +-2.5, +-7.5, ...
    are hit with probability 0). ``CSR``: fraction of samples whose bin is feasible; ``MDA``:
    mean |angle| in degrees of the continuous angles drawn (expected 22.5); ``IoU_bin``: NaN,
    undefined for a policy that predicts no feasibility (the paper's "--"). ``rng``: a numpy
    Generator (default: ``np.random.default_rng(seed)``).
    """
    feas = _bins(feasible, 'feasible', bool)
    gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(seed)
    n = len(feas)
    angle = gen.uniform(-45.0, 45.0, size=n)
    idx = np.clip(np.rint((angle - BINS_DEG[0]) / 5.0).astype(np.int64), 0, BINS_DEG.size - 1)
    ok = feas[np.arange(n), idx]
    return {
        'CSR': float(ok.mean()) if n else math.nan,
        'MDA': float(np.abs(angle).mean()) if n else math.nan,
        'IoU_bin': math.nan,
    }


@dataclass(frozen=True)
class Episode:
    """One navigation episode's outcome (what :func:`navigation_metrics` reads).

    ``success``: reached the goal within tolerance (an episode that collided and is ended by the
    evaluator should have ``success=False``); ``collided``: the body touched an obstacle;
    ``path_length_m``: distance the robot travelled, p; ``shortest_path_m``: the shortest
    collision-free path from start to goal for this body, l (> 0).
    """

    success: bool
    collided: bool
    path_length_m: float
    shortest_path_m: float


def _field(ep, name: str, i: int):
    if isinstance(ep, Mapping):
        if name not in ep:
            raise ValueError(f'episode {i} has no {name!r}')
        return ep[name]
    if not hasattr(ep, name):
        raise ValueError(f'episode {i} has no {name!r}')
    return getattr(ep, name)


def navigation_metrics(episodes: Iterable) -> dict:
    """SR, CR and SPL over episodes (:class:`Episode` objects or mappings with its fields).

    ``SR`` = mean success, ``CR`` = mean collided, ``SPL`` = mean of S * l / max(p, l)
    (Anderson et al. 2018). NaN for all three when there is no episode.
    """
    rows = list(episodes)
    if not rows:
        return {'SR': math.nan, 'CR': math.nan, 'SPL': math.nan}
    s = np.empty(len(rows))
    c = np.empty(len(rows))
    spl = np.empty(len(rows))
    for i, ep in enumerate(rows):  # loop over episodes
        success = bool(_field(ep, 'success', i))
        collided = bool(_field(ep, 'collided', i))
        p = float(_field(ep, 'path_length_m', i))
        ell = float(_field(ep, 'shortest_path_m', i))
        if not (math.isfinite(ell) and ell > 0.0):
            raise ValueError(f'episode {i}: shortest_path_m must be > 0, got {ell!r}')
        if not (math.isfinite(p) and p >= 0.0):
            raise ValueError(f'episode {i}: path_length_m must be >= 0, got {p!r}')
        s[i], c[i] = success, collided
        spl[i] = success * ell / max(p, ell)
    return {'SR': float(s.mean()), 'CR': float(c.mean()), 'SPL': float(spl.mean())}


def wilson_interval(successes: int, n: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval (lo, hi) of a binomial rate ``successes`` / ``n``; z = 1.96: 95 %.

    With p = k / n: centre (p + z^2 / 2n) / (1 + z^2 / n), half-width
    z * sqrt(p (1 - p) / n + z^2 / 4n^2) / (1 + z^2 / n). Unlike p +- z sqrt(p (1 - p) / n) it
    stays inside [0, 1] and does not collapse to a point at 0 / n or n / n (0 / 10 gives
    [0, 0.278]). (nan, nan) when ``n`` is 0.
    """
    k, n = int(successes), int(n)
    if n < 0 or not 0 <= k <= max(n, 0):
        raise ValueError(f'need 0 <= successes <= n, got {successes} of {n}')
    if not (math.isfinite(z) and z > 0):
        raise ValueError(f'z must be finite and > 0, got {z!r}')
    if n == 0:
        return math.nan, math.nan
    p = k / n
    z2 = z * z
    denom = 1.0 + z2 / n
    centre = (p + z2 / (2.0 * n)) / denom
    half = z * math.sqrt(p * (1.0 - p) / n + z2 / (4.0 * n * n)) / denom
    return max(0.0, centre - half), min(1.0, centre + half)


def rate_difference_interval(
    k1: int, n1: int, k2: int, n2: int, z: float = 1.96
) -> tuple[float, float, float]:
    """(d, lo, hi) for d = k1 / n1 - k2 / n2, Newcombe's hybrid score interval (his method 10).

    From the two Wilson intervals (l_i, u_i): lo = d - sqrt((p1 - l1)^2 + (u2 - p2)^2), hi =
    d + sqrt((u1 - p1)^2 + (p2 - l2)^2). It treats the two rates as independent; for rates on
    the same worlds that are positively correlated it is conservative (wider than needed).
    (nan, nan, nan) when either n is 0.
    """
    if int(n1) == 0 or int(n2) == 0:
        return math.nan, math.nan, math.nan
    p1, p2 = int(k1) / int(n1), int(k2) / int(n2)
    l1, u1 = wilson_interval(k1, n1, z)
    l2, u2 = wilson_interval(k2, n2, z)
    d = p1 - p2
    lo = d - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2)
    hi = d + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2)
    return d, lo, hi


def paired_rate_difference_interval(
    both: int, a_only: int, b_only: int, neither: int, z: float = 1.96
) -> tuple[float, float, float]:
    """(d, lo, hi) for d = (a_only - b_only) / n, two rates measured on the same n units.

    Newcombe's hybrid score interval for paired proportions (Statistics in Medicine 17, 2635,
    1998: his method 10). With the Wilson intervals (l1, u1) of rate a = (both + a_only) / n
    and (l2, u2) of rate b = (both + b_only) / n and phi the correlation of the 2 x 2 table,
    A / sqrt of the product of its four margins, where A = both * neither - a_only * b_only
    is shrunk by n / 2 towards 0 when positive (0 if under n / 2, Newcombe's adjustment; 0 too
    when a margin is 0): lo = d - sqrt((a - l1)^2 - 2 phi (a - l1)(u2 - b) + (u2 - b)^2), hi = d +
    sqrt((u1 - a)^2 - 2 phi (u1 - a)(b - l2) + (b - l2)^2). With phi = 0 it is
    :func:`rate_difference_interval`; for methods run on the same worlds phi is positive and
    the interval narrower, without collapsing when no world is discordant (10 worlds, 5 with
    both and 5 with neither: [-0.167, +0.167]). (nan, nan, nan) when n is 0.
    """
    cells = [int(both), int(a_only), int(b_only), int(neither)]
    if min(cells) < 0:
        raise ValueError(f'paired counts must be >= 0, got {cells}')
    k11, k10, k01, k00 = cells
    n = sum(cells)
    if n == 0:
        return math.nan, math.nan, math.nan
    a, b = (k11 + k10) / n, (k11 + k01) / n
    l1, u1 = wilson_interval(k11 + k10, n, z)
    l2, u2 = wilson_interval(k11 + k01, n, z)
    margins = (k11 + k10) * (k01 + k00) * (k11 + k01) * (k10 + k00)
    cross = k11 * k00 - k10 * k01
    if cross > 0:
        cross = max(0.0, cross - n / 2)
    phi = cross / math.sqrt(margins) if margins else 0.0
    d = (k10 - k01) / n
    lo = d - math.sqrt(max(0.0, (a - l1) ** 2 - 2 * phi * (a - l1) * (u2 - b) + (u2 - b) ** 2))
    hi = d + math.sqrt(max(0.0, (u1 - a) ** 2 - 2 * phi * (u1 - a) * (b - l2) + (b - l2) ** 2))
    return d, lo, hi


def paired_difference(fa, fb) -> dict:
    """Rate of the flags ``fa`` minus that of ``fb``, the two paired episode by episode.

    Returns n, the rates a and b, d, lo, hi (:func:`rate_difference_interval`, which treats
    the two as independent: conservative), ``lo_paired`` / ``hi_paired``
    (:func:`paired_rate_difference_interval`, which uses the pairing) and the discordant pairs:
    ``a_only`` (a has the flag, b not) and ``b_only``.
    """
    fa, fb = [bool(x) for x in fa], [bool(y) for y in fb]
    if len(fa) != len(fb):
        raise ValueError(f'paired_difference: {len(fa)} flags against {len(fb)}')
    n = len(fa)
    d, lo, hi = rate_difference_interval(sum(fa), n, sum(fb), n)
    both = sum(x and y for x, y in zip(fa, fb, strict=True))
    a_only = sum(x and not y for x, y in zip(fa, fb, strict=True))
    b_only = sum(y and not x for x, y in zip(fa, fb, strict=True))
    _, lo_p, hi_p = paired_rate_difference_interval(
        both, a_only, b_only, n - both - a_only - b_only
    )
    return {
        'n': n,
        'a': sum(fa) / n if n else math.nan,
        'b': sum(fb) / n if n else math.nan,
        'd': d,
        'lo': lo,
        'hi': hi,
        'lo_paired': lo_p,
        'hi_paired': hi_p,
        'a_only': a_only,
        'b_only': b_only,
    }
