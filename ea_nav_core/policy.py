"""Policy runtime: camera frames + goal + embodiment -> a checked, corrected plan and a command.

One ``Policy.step`` (a control tick):
1. The current RGB frame is encoded once and kept (feature cache, keyed by sensor stamp); the
   depth frame is encoded. The k-frame history is taken from the cache at ``frame_interval_s``
   spacing (the frame closest to t - i * interval, less than half an interval away).
2. Action Prediction gives the raw plan (v, w) x H and its waypoints; Spatial Perception gives
   the raw distances. ``risky`` = min raw distance < ``risk_threshold``.
3. Risky and ``use_correction``: Risk-Aware Correction gives p_corr (19 bins); the bin is
   ``decode_correction(p, correction_threshold)`` (smallest |angle|, ties to the negative bin).
   The whole raw trajectory is rotated about the robot (``rotate_trajectory(w, angle,
   origin=(0, 0))``) and Spatial Perception re-checks the rotated plan (``distances``; the raw
   ones stay in ``raw_distances``). No feasible bin (no p > tau): no forward motion, but a
   turn in place (see "Stop turn" below); ``stopped`` is set, all waypoints are at the origin.
   ``correction_mode='stop_only'`` (an ablation; the default ``'full'`` is the above): the
   correction head never rotates the plan; every risky plan is a stop turn (its side still
   from p_corr, as below), and ``correction_deg`` is always None.
4. (v, w) of the final plan come from ``kinematics.waypoints_to_actions``: the unicycle that
   starts at the robot (yaw 0) and passes exactly through every rotated waypoint. For a
   rotation by a the first arc ends at heading 2 * (alpha_1 + a), so the first command turns by
   about twice the correction over ``horizon_dt_s`` (then the plan is replanned next tick).
   ``cmd`` = the first action, each component clamped to +-its limit when one is given.

Verified correction (``correction_min_clearance_m`` set; ``None``, the default here, is the
paper's rule): the two heads can disagree. Measured on the shipped checkpoint in the Go2's indoor
worlds: Spatial Perception predicts 0.0-0.1 m along the raw plan for the last second before a
collision while the correction head calls bin 0 feasible, so the plan stays as it is and the body
drives into the wall at 0.8-0.9 m/s. With the check, Spatial Perception predicts the distances of
all 19 rotated plans in one batch, and a bin counts as feasible only when p > tau *and* its
smallest predicted distance is >= ``correction_min_clearance_m``; the bin is then the smallest
|angle| among those (``decode_correction`` on the masked p), and its distances are the final
plan's. No such bin: a stop turn, whose side is that of the bin with the most predicted clearance
(``clearest_side``; bin 0 falls back to ``stop_turn_side``), so the turn goes where the
corrections were heading. ``ea_nav_core.control`` passes it for the node and the evaluation;
it is off there too by default (README, "Obstacle safety": it made the small body shun narrow
gaps).

Stop turn (risky, correction on, no bin with p > tau): the final plan keeps every waypoint at
the origin and v = 0 exactly, and turns in place at ``stop_turn_rate_rad_s`` (default
``DEFAULT_STOP_TURN_FRACTION`` = 0.5 of ``max_angular_speed``, or
``DEFAULT_STOP_TURN_RATE_RAD_S`` when no angular limit is given; 0 stands still as before).
Every action of the plan reads (0, w) and ``cmd`` is (0.0, w), w clamped to the limit. The side
is the sign of the p-weighted mean bin angle sum(p_i a_i) / sum(p_i) (the side where the
correction head sees the more promising bins); when that mean is within half a bin
(``STOP_TURN_AMBIGUOUS_DEG``) of 0, the goal's side (sign of goal y, left when 0). Once chosen,
the side is kept while the following ticks stay stopped (no left-right dithering in front of an
obstacle); a tick that is not stopped, ``reset`` or a history reset forgets it. While a stop
turn runs, the plan counts as risky up to ``risk_threshold + stop_clear_margin_m`` (default
``DEFAULT_STOP_CLEAR_MARGIN_M``): the robot keeps turning until the raw plan is clear by that
margin (or a bin becomes feasible), so it does not drive off along a plan that only just
passes the threshold.

``correction_threshold=None`` (the default) means the checkpoint's calibrated tau (metadata
key ``correction_threshold``, written by ``ea-nav calibrate``), else 0.5; a float overrides it.

History before it is full (first ticks, or after ``reset`` / a gap): a missing slot repeats
the next newer frame that is present (at the very start, the current frame fills every slot);
``Plan.history_full`` is False for such ticks so the caller can decide to hold still. A stamp
earlier than the previous one (bag loop, simulator reset) clears the history by itself.
The embodiment is an input of every tick: it can change between ticks without a reload.

Inference paths (``inference=``, ``ea_nav_core.inference``): ``'reference'`` is the above in
fp32; ``'fast'`` runs bf16 weights, a channels-last depth encoder and encodes RGB frames off
the tick (``submit_frame``), so a tick runs the depth encoder and the transformer heads only.
"""

from __future__ import annotations

import bisect
import math
import threading
import time
from dataclasses import dataclass

import numpy as np
import torch

from .control import DEFAULT_RISK_THRESHOLD_M
from .correction import BINS_DEG, decode_correction, rotate_trajectory, verified_correction
from .embodiment import Embodiment
from .inference import (
    DEFAULT_PREFETCH_INTERVAL_S,
    INFERENCE_MODES,
    FramePrefetcher,
    fast_precision,
    prepare_model,
)
from .model import EANav
from .model.checkpoint import CheckpointError, load_checkpoint, read_metadata
from .model.kinematics import waypoints_to_actions
from .model.preprocess import preprocess_depth, preprocess_rgb

__all__ = ['Policy', 'Plan', 'CheckpointError', 'stop_turn_side', 'resolve_correction_threshold']

PRECISIONS = ('fp32', 'bf16', 'int8')  # int8: dynamic int8 linear layers, CPU only
CORRECTION_MODES = ('full', 'stop_only')  # step(correction_mode=...): see the module docstring
DEFAULT_CORRECTION_THRESHOLD = 0.5  # tau when neither the caller nor the checkpoint sets one
CORRECTION_THRESHOLD_KEY = 'correction_threshold'  # checkpoint metadata key of calibrated tau
DEFAULT_STOP_TURN_FRACTION = 0.5  # stop turn rate as a fraction of max_angular_speed
DEFAULT_STOP_TURN_RATE_RAD_S = 0.5  # stop turn rate when no angular limit is given, rad/s
DEFAULT_STOP_CLEAR_MARGIN_M = 0.2  # extra clearance to leave a stop turn, m
STOP_TURN_AMBIGUOUS_DEG = 2.5  # |p-weighted mean bin angle| below this: turn to the goal side


@dataclass(frozen=True)
class Plan:
    """One tick's output. Base frame (x forward, y left), robot at the origin; H = horizon."""

    waypoints: np.ndarray  # (H, 2) m, final plan w1..wH
    actions: np.ndarray  # (H, 2) (v m/s, w rad/s) of the final plan
    distances: np.ndarray  # (H,) m, Spatial Perception on the final plan
    raw_waypoints: np.ndarray  # (H, 2) m, Action Prediction's plan
    raw_actions: np.ndarray  # (H, 2)
    raw_distances: np.ndarray  # (H,) m
    risky: bool  # min(raw_distances) < risk_threshold (+ stop_clear_margin_m in a stop turn)
    correction_deg: float | None  # applied rotation (CCW +), None when not corrected
    feasibility: np.ndarray | None  # (19,) p_corr over BINS_DEG, None when not evaluated
    stopped: bool  # risky, correction on, no feasible bin -> no forward motion (turn in place)
    cmd: tuple[float, float]  # (v m/s, w rad/s) to send now, clamped to the limits
    history_full: bool  # all k history slots held a real frame at the right spacing
    tick_s: float  # wall time of this step, s
    stamp_s: float  # sensor stamp of the frame this plan was made from, s
    rgb_lag_s: float = 0.0  # fast path: stamp_s minus the stamp of the RGB frame in slot 0, s


@dataclass
class _Frame:
    stamp_s: float
    feats: torch.Tensor | None  # (n_f, C_enc) cached encoding
    image: torch.Tensor | None  # (3, S, S) preprocessed, kept only without the cache
    prefetched: bool = False  # encoded off the tick by the fast path's thread


def resolve_correction_threshold(checkpoint=None, explicit: float | None = None) -> float:
    """The tau in force, the one rule everything uses (policy, node, evaluation): ``explicit``
    when given, else the calibrated value in the checkpoint's metadata (key
    ``CORRECTION_THRESHOLD_KEY``, written by ``ea-nav calibrate``), else
    ``DEFAULT_CORRECTION_THRESHOLD``. Raises ``CheckpointError`` when the metadata holds
    something that is not a number in [0, 1], ``ValueError`` for a non-finite ``explicit``."""
    if explicit is not None:
        return _check_tau(explicit, 'correction_threshold')
    value = read_metadata(checkpoint).get(CORRECTION_THRESHOLD_KEY) if checkpoint else None
    if value is None:
        return DEFAULT_CORRECTION_THRESHOLD
    try:
        tau = float(value)
    except ValueError:
        tau = math.nan
    if not 0.0 <= tau <= 1.0:
        raise CheckpointError(
            f'checkpoint {str(checkpoint)!r}: metadata {CORRECTION_THRESHOLD_KEY!r} must be a '
            f'number in [0, 1], got {value!r}; recalibrate with `ea-nav calibrate`'
        )
    return tau


def _check_tau(value, name: str) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f'{name} must be finite, got {value!r}')
    return value


def stop_turn_side(feasibility: np.ndarray, goal_y_m: float) -> int:
    """+1 (CCW, left) or -1 (CW, right): the sign of the p-weighted mean bin angle, or the
    goal's side (left when the goal is straight ahead) when that mean is within
    ``STOP_TURN_AMBIGUOUS_DEG`` of 0 or every p is 0."""
    p = np.asarray(feasibility, dtype=np.float64).reshape(-1)
    total = float(p.sum())
    if total > 0 and math.isfinite(total):
        mean_deg = float(np.dot(p, BINS_DEG)) / total
        if abs(mean_deg) >= STOP_TURN_AMBIGUOUS_DEG:
            return 1 if mean_deg > 0 else -1
    return -1 if goal_y_m < 0 else 1


def clearest_side(bin_distances: np.ndarray, feasibility: np.ndarray, goal_y_m: float) -> int:
    """Stop-turn side (+1 left, -1 right) under verified correction: the side of the bin whose
    rotated plan Spatial Perception predicts the most clearance for (``bin_distances`` (19, H)
    m); when that is bin 0, the side ``stop_turn_side`` gives."""
    best = float(BINS_DEG[int(np.argmax(np.asarray(bin_distances).min(axis=1)))])
    if best == 0.0:
        return stop_turn_side(feasibility, goal_y_m)
    return 1 if best > 0 else -1


def _check_limit(value, name: str) -> float | None:
    if value is None:
        return None
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise ValueError(f'{name} must be a finite speed > 0 or None, got {value!r}')
    return value


@dataclass(frozen=True)
class _StepArgs:
    goal: np.ndarray  # (2,) float64 m, base frame
    stamp_s: float
    tau: float
    v_max: float | None
    w_max: float | None
    turn_rate: float  # rad/s of a stop turn, within w_max
    margin: float  # m, the stop turn's extra clearance
    min_clearance: float | None  # m, Spatial Perception's check of each bin; None: none


def _check_step_args(
    embodiment,
    goal_xy,
    stamp_s,
    risk_threshold,
    correction_threshold,
    default_tau: float,
    max_linear_speed,
    max_angular_speed,
    stop_turn_rate_rad_s,
    stop_clear_margin_m,
    correction_mode,
    correction_min_clearance_m=None,
) -> _StepArgs:
    """``Policy.step``'s arguments checked (a ``ValueError``/``TypeError`` naming the argument)
    and resolved: tau, the limits, the stop-turn rate and margin."""
    if not isinstance(embodiment, Embodiment):
        raise TypeError(
            f'embodiment must be an ea_nav_core.embodiment.Embodiment, got '
            f'{type(embodiment).__name__}'
        )
    goal = np.asarray(goal_xy, dtype=np.float64).reshape(-1)
    if goal.shape != (2,) or not np.all(np.isfinite(goal)):
        raise ValueError(f'goal_xy must be 2 finite numbers (m, base frame), got {goal_xy!r}')
    stamp_s = float(stamp_s)
    if not math.isfinite(stamp_s):
        raise ValueError(f'stamp_s must be finite seconds, got {stamp_s!r}')
    _check_tau(risk_threshold, 'risk_threshold')
    if correction_mode not in CORRECTION_MODES:
        raise ValueError(
            f'correction_mode must be one of {CORRECTION_MODES}, got {correction_mode!r}'
        )
    tau = (
        default_tau
        if correction_threshold is None
        else _check_tau(correction_threshold, 'correction_threshold')
    )
    v_max = _check_limit(max_linear_speed, 'max_linear_speed')
    w_max = _check_limit(max_angular_speed, 'max_angular_speed')
    if stop_turn_rate_rad_s is None:
        turn_rate = (
            DEFAULT_STOP_TURN_RATE_RAD_S if w_max is None else DEFAULT_STOP_TURN_FRACTION * w_max
        )
    else:
        turn_rate = float(stop_turn_rate_rad_s)
        if not math.isfinite(turn_rate) or turn_rate < 0:
            raise ValueError(
                f'stop_turn_rate_rad_s must be a finite rate >= 0 rad/s or None, got '
                f'{stop_turn_rate_rad_s!r}'
            )
    if w_max is not None:
        turn_rate = min(turn_rate, w_max)
    margin = float(stop_clear_margin_m)
    if not math.isfinite(margin) or margin < 0:
        raise ValueError(
            f'stop_clear_margin_m must be a finite distance >= 0 m, got {stop_clear_margin_m!r}'
        )
    min_clearance = correction_min_clearance_m
    if min_clearance is not None:
        min_clearance = float(min_clearance)
        if not math.isfinite(min_clearance):
            raise ValueError(
                'correction_min_clearance_m must be a finite distance (m) or None, got '
                f'{correction_min_clearance_m!r}'
            )
    return _StepArgs(goal, stamp_s, tau, v_max, w_max, turn_rate, margin, min_clearance)


class Policy:
    """Stateful runtime around an ``EANav`` (eval mode, no gradients)."""

    def __init__(
        self,
        model: EANav,
        device: str | torch.device = 'cpu',
        *,
        cache_frames: bool = True,
        precision: str | None = None,
        correction_threshold: float | None = None,
        inference: str = 'reference',
        prefetch_interval_s: float = DEFAULT_PREFETCH_INTERVAL_S,
        max_rgb_lag_s: float | None = None,
    ) -> None:
        """``cache_frames=False`` re-encodes all k frames every tick (reference / benchmark).

        ``precision='bf16'`` casts the model's weights to bfloat16 in place (normalisation and
        kinematics stay float32), ``'int8'`` quantises its linear layers but the RGB
        encoder's (CPU only; ``inference.prepare_model``); None: 'fp32', or for
        ``inference='fast'`` the device's choice (``inference.fast_precision``: bf16 where
        native, int8 on other CPUs for the paper's ConvNeXt-T depth encoder, else fp32).
        ``inference``: 'reference' or 'fast' (module docstring, ``ea_nav_core.inference``; the
        fast path also casts the model in place). ``prefetch_interval_s`` and
        ``max_rgb_lag_s`` (None: half of ``frame_interval_s``) tune the fast path's off-tick
        RGB encoding. ``correction_threshold``: the tau that ``step(correction_threshold=None)``
        uses (``load`` passes the checkpoint's calibrated value); None:
        ``DEFAULT_CORRECTION_THRESHOLD``.
        """
        if not isinstance(model, EANav):
            raise TypeError(f'Policy needs an EANav model, got {type(model).__name__}')
        if inference not in INFERENCE_MODES:
            raise ValueError(f'inference must be one of {INFERENCE_MODES}, got {inference!r}')
        if precision is None:
            precision = fast_precision(device, model.cfg) if inference == 'fast' else 'fp32'
        if precision not in PRECISIONS:
            raise ValueError(f'precision must be one of {PRECISIONS}, got {precision!r}')
        fast = inference == 'fast'
        if fast and not cache_frames:
            raise ValueError("inference='fast' needs cache_frames=True")
        self.device = torch.device(device)
        self.model = prepare_model(model.to(self.device).eval(), precision, channels_last=fast)
        self.cfg = model.cfg
        self.precision = precision
        self.inference = inference
        self.cache_frames = cache_frames
        lag = 0.5 * self.cfg.frame_interval_s if max_rgb_lag_s is None else max_rgb_lag_s
        self.max_rgb_lag_s = _check_tau(lag, 'max_rgb_lag_s')
        interval = _check_tau(prefetch_interval_s, 'prefetch_interval_s')
        self._lock = threading.Lock()  # guards _frames, _generation, _last_stamp
        self._generation = 0  # bumped by reset: the thread's results from before are dropped
        self._last_stamp: float | None = None  # stamp of the last tick
        self._prefetcher = (
            FramePrefetcher(self._prefetch_encode, self._newest_stamp, interval) if fast else None
        )
        self.correction_threshold = (
            DEFAULT_CORRECTION_THRESHOLD
            if correction_threshold is None
            else _check_tau(correction_threshold, 'correction_threshold')
        )
        self._frames: list[_Frame] = []
        self._stop_side = 0  # side of the running stop turn (+1 left, -1 right), 0: none

    @classmethod
    def load(cls, path, device: str | torch.device = 'cpu', **kwargs) -> Policy:
        """Policy from a ``.safetensors`` checkpoint; raises ``CheckpointError``. The default
        tau is the checkpoint's ``correction_threshold`` metadata when it holds one."""
        model = load_checkpoint(path, device=device)
        kwargs['correction_threshold'] = resolve_correction_threshold(
            path, kwargs.get('correction_threshold')
        )
        return cls(model, device=device, **kwargs)

    def reset(self) -> None:
        """Forget the frame history and the stop turn's side (new episode, time jump)."""
        with self._lock:
            self._reset_locked()

    def _reset_locked(self) -> None:
        self._frames.clear()
        self._stop_side = 0
        self._generation += 1
        self._last_stamp = None

    def close(self) -> None:
        """Stop the fast path's encoding thread (a later ``submit_frame`` does nothing)."""
        if self._prefetcher is not None:
            self._prefetcher.close()

    # --- off-tick RGB encoding (inference='fast') -----------------------------------------------
    def submit_frame(self, rgb, stamp_s: float) -> bool:
        """Hand a camera frame (h, w, 3) uint8 with its sensor stamp [s] to the fast path's
        encoding thread; returns at once. False (nothing done) on the reference path."""
        if self._prefetcher is None:
            return False
        stamp_s = float(stamp_s)
        if not math.isfinite(stamp_s):
            raise ValueError(f'stamp_s must be finite seconds, got {stamp_s!r}')
        self._prefetcher.submit(rgb, stamp_s, self._generation)
        return True

    def wait_prefetched(self, timeout_s: float = 10.0) -> bool:
        """Block until the encoding thread has nothing left to do (benchmarks, tests)."""
        return True if self._prefetcher is None else self._prefetcher.idle(timeout_s)

    @property
    def prefetcher(self) -> FramePrefetcher | None:
        """The fast path's encoding thread (its counters), None on the reference path."""
        return self._prefetcher

    def _newest_stamp(self) -> float | None:
        with self._lock:
            return self._frames[-1].stamp_s if self._frames else None

    def _prefetch_encode(self, rgb, stamp_s: float, generation: int) -> None:
        """The encoding thread's work: one frame into the cache, unless a reset came between
        or the frame is already there."""
        rgb01 = torch.from_numpy(preprocess_rgb(rgb, self.cfg.image_size)).to(self.device)
        with torch.inference_mode():
            feats = self.model.encode_frames(rgb01[None, None])[0, 0]
        with self._lock:
            if generation != self._generation:
                return
            if any(f.stamp_s == stamp_s for f in self._frames):
                return
            self._insert_locked(_Frame(stamp_s, feats, None, prefetched=True))

    def _insert_locked(self, frame: _Frame) -> None:
        """Fast path: keep ``_frames`` sorted by stamp; drop what no tick can use any more."""
        bisect.insort(self._frames, frame, key=lambda f: f.stamp_s)
        dt = self.cfg.frame_interval_s
        oldest = self._frames[-1].stamp_s - self.cfg.history * dt - self.max_rgb_lag_s
        self._frames = [f for f in self._frames if f.stamp_s >= oldest]

    # --- history -------------------------------------------------------------------------------
    def _add_frame(self, rgb01: torch.Tensor, stamp_s: float) -> _Frame:
        """The frame in slot 0 of this tick (encoded and cached here when needed)."""
        if self._prefetcher is not None:
            return self._fast_frame(rgb01, stamp_s)
        if self._frames and stamp_s < self._frames[-1].stamp_s:
            self.reset()  # time went backwards: the cached frames belong to another timeline
        if self._frames and stamp_s == self._frames[-1].stamp_s:
            self._frames.pop()  # the same frame again: replace it
        if self.cache_frames:
            feats = self.model.encode_frames(rgb01[None, None])[0, 0]
            self._frames.append(_Frame(stamp_s, feats, None))
        else:
            self._frames.append(_Frame(stamp_s, None, rgb01))
        dt = self.cfg.frame_interval_s
        oldest = stamp_s - (self.cfg.history - 1) * dt - 0.5 * dt - 1e-9
        self._frames = [f for f in self._frames if f.stamp_s >= oldest]
        return self._frames[-1]

    def _fast_frame(self, rgb01: torch.Tensor, stamp_s: float) -> _Frame:
        """Fast path: this stamp's cached encoding (waiting while the thread makes it), else
        the newest frame the thread encoded less than ``max_rgb_lag_s`` before, else encode."""
        self._prefetcher.wait_for(stamp_s)
        with self._lock:
            if self._last_stamp is not None and stamp_s < self._last_stamp:
                self._reset_locked()  # time went backwards
            self._last_stamp = stamp_s
            for f in reversed(self._frames):
                if f.stamp_s == stamp_s:
                    return f
            recent = [
                f
                for f in self._frames
                if f.prefetched and 0.0 < stamp_s - f.stamp_s < self.max_rgb_lag_s
            ]
            if recent:
                return recent[-1]
        feats = self.model.encode_frames(rgb01[None, None])[0, 0]
        frame = _Frame(stamp_s, feats, None)
        with self._lock:
            self._insert_locked(frame)
        return frame

    def _select_history(self, now: _Frame) -> tuple[list[_Frame], bool]:
        """k frames, oldest first, and whether every slot held a frame at the right time."""
        dt = self.cfg.frame_interval_s
        stamp_s = now.stamp_s
        chosen = [now]  # slot 0 = now
        full = True
        with self._lock:
            frames = [f for f in self._frames if f.stamp_s <= stamp_s]
        for i in range(1, self.cfg.history):
            target = stamp_s - i * dt
            best = min(frames, key=lambda f: abs(f.stamp_s - target))
            if abs(best.stamp_s - target) < 0.5 * dt - 1e-6:
                chosen.append(best)
            else:
                chosen.append(chosen[-1])
                full = False
        return chosen[::-1], full

    def _history_features(self, frames: list[_Frame]) -> torch.Tensor:
        if self.cache_frames:
            return torch.stack([f.feats for f in frames])[None]  # (1, k, n_f, C)
        return self.model.encode_frames(torch.stack([f.image for f in frames])[None])

    def _tensors(self, rgb, depth_m, goal: np.ndarray, embodiment: Embodiment):
        """(rgb01 (3, S, S), depth (1, S, S), goal (1, 2), m (1, 4)) on the policy's device."""
        size = self.cfg.image_size
        rgb01 = torch.from_numpy(preprocess_rgb(rgb, size)).to(self.device)
        depth = torch.from_numpy(preprocess_depth(depth_m, size)).to(self.device)
        goal_t = torch.from_numpy(goal.astype(np.float32)).to(self.device)[None]
        m = torch.from_numpy(embodiment.as_vector()).to(self.device)[None]
        return rgb01, depth, goal_t, m

    def _correct(self, out, raw, m, goal_y_m: float, args: _StepArgs, mode: str):
        """Risk-Aware Correction on a risky plan: (waypoints, actions, distances, applied angle
        or None, p_corr, stopped). No feasible bin (or ``mode`` 'stop_only'): a stop turn to the
        side kept since it began; a non-zero bin rotates the whole plan; distances are
        predicted again for the final plan when it changed. With ``args.min_clearance`` a bin
        is feasible only when Spatial Perception also predicts at least that clearance along
        its rotated plan (module docstring, "Verified correction"). ``raw``: the plan's
        (waypoints, actions, distances) as float64 arrays."""
        raw_wp, raw_act, dist = raw
        wp, act = raw_wp, raw_act
        logits = self.model.predict_feasibility_logits(
            out['context'], out['z_dist'], out['waypoints']
        )
        feas = torch.sigmoid(logits)[0].double().cpu().numpy()
        bin_dist = None
        if mode == 'full' and args.min_clearance is not None:
            bin_dist = self._bin_distances(out['context'], raw_wp, m)
            angle = verified_correction(feas, bin_dist.min(axis=1), args.tau, args.min_clearance)
        else:
            angle = decode_correction(feas, args.tau) if mode == 'full' else None
        stopped = angle is None
        if stopped:
            if self._stop_side == 0:
                self._stop_side = (
                    stop_turn_side(feas, goal_y_m)
                    if bin_dist is None
                    else clearest_side(bin_dist, feas, goal_y_m)
                )
            wp = np.zeros_like(raw_wp)
            act = np.zeros_like(raw_act)
            act[:, 1] = self._stop_side * args.turn_rate
        elif angle != 0.0:
            wp = rotate_trajectory(raw_wp, angle, origin=(0.0, 0.0))
            act = waypoints_to_actions(torch.from_numpy(wp), self.cfg.horizon_dt_s).numpy()
        if bin_dist is not None and not stopped:
            dist = bin_dist[int(np.flatnonzero(BINS_DEG == angle)[0])]
        elif stopped or angle != 0.0:
            wp_t = torch.from_numpy(wp.astype(np.float32)).to(self.device)[None]
            dist = self.model.predict_distances(out['context'], wp_t, m)[0][0]
            dist = dist.double().cpu().numpy()
        return wp, act, dist, angle, feas, stopped

    def _bin_distances(self, context, raw_wp: np.ndarray, m) -> np.ndarray:
        """(19, H) Spatial Perception's distances along the raw plan rotated by each bin, in
        one batch."""
        rotated = np.stack([rotate_trajectory(raw_wp, a, origin=(0.0, 0.0)) for a in BINS_DEG])
        traj = torch.from_numpy(rotated.astype(np.float32)).to(self.device)
        n = len(BINS_DEG)
        ctx = context.expand(n, *context.shape[1:])
        dist = self.model.predict_distances(ctx, traj, m.expand(n, *m.shape[1:]))[0]
        return dist.double().cpu().numpy()

    # --- one tick --------------------------------------------------------------------------
    def step(
        self,
        rgb,
        depth_m,
        goal_xy,
        embodiment: Embodiment,
        stamp_s: float,
        *,
        use_correction: bool = True,
        risk_threshold: float = DEFAULT_RISK_THRESHOLD_M,
        correction_threshold: float | None = None,
        max_linear_speed: float | None = None,
        max_angular_speed: float | None = None,
        stop_turn_rate_rad_s: float | None = None,
        stop_clear_margin_m: float = DEFAULT_STOP_CLEAR_MARGIN_M,
        correction_mode: str = 'full',
        correction_min_clearance_m: float | None = None,
    ) -> Plan:
        """Plan from the current RGB (h, w, 3) uint8, depth (h, w) m (NaN invalid), goal (2,) m
        in the base frame, the robot's embodiment and the frames' sensor stamp (s).

        ``correction_threshold`` None: the policy's (checkpoint's) tau. ``stop_turn_rate_rad_s``
        (>= 0) None: ``DEFAULT_STOP_TURN_FRACTION`` x ``max_angular_speed``, or
        ``DEFAULT_STOP_TURN_RATE_RAD_S`` without a limit; ``stop_clear_margin_m`` (>= 0): the
        extra clearance that ends a stop turn (module docstring, "Stop turn").
        ``correction_mode`` (used only when ``use_correction``): ``'full'`` rotates a risky plan
        by the decoded bin; ``'stop_only'`` never rotates it, every risky plan is a stop turn.
        ``correction_min_clearance_m`` (m, 'full' only): a bin also needs Spatial Perception's
        predicted clearance along its rotated plan (module docstring, "Verified correction");
        None: p > tau alone."""
        t0 = time.perf_counter()
        args = _check_step_args(
            embodiment,
            goal_xy,
            stamp_s,
            risk_threshold,
            correction_threshold,
            self.correction_threshold,
            max_linear_speed,
            max_angular_speed,
            stop_turn_rate_rad_s,
            stop_clear_margin_m,
            correction_mode,
            correction_min_clearance_m,
        )
        goal, stamp_s = args.goal, args.stamp_s
        rgb01, depth, goal_t, m = self._tensors(rgb, depth_m, goal, embodiment)
        with torch.inference_mode():
            now = self._add_frame(rgb01, stamp_s)
            frames, full = self._select_history(now)
            out = self.model.forward_from_cache(
                self._history_features(frames), self.model.encode_depth(depth[None]), goal_t, m
            )
            raw_wp = out['waypoints'][0].double().cpu().numpy()
            raw_act = out['actions'][0].double().cpu().numpy()
            raw_dist = out['distances'][0].double().cpu().numpy()
            gate_m = risk_threshold + (args.margin if self._stop_side and use_correction else 0)
            risky = bool(raw_dist.min() < gate_m)
            wp, act, dist = raw_wp, raw_act, raw_dist
            angle, feas, stopped = None, None, False
            if risky and use_correction:
                wp, act, dist, angle, feas, stopped = self._correct(
                    out, (raw_wp, raw_act, raw_dist), m, float(goal[1]), args, correction_mode
                )
        if not stopped:
            self._stop_side = 0
        v, w = (0.0, float(act[0, 1])) if stopped else (float(act[0, 0]), float(act[0, 1]))
        if args.v_max is not None:
            v = min(max(v, -args.v_max), args.v_max)
        if args.w_max is not None:
            w = min(max(w, -args.w_max), args.w_max)
        return Plan(
            waypoints=wp,
            actions=act,
            distances=dist,
            raw_waypoints=raw_wp,
            raw_actions=raw_act,
            raw_distances=raw_dist,
            risky=risky,
            correction_deg=angle,
            feasibility=feas,
            stopped=stopped,
            cmd=(v, w),
            history_full=full,
            tick_s=time.perf_counter() - t0,
            stamp_s=stamp_s,
            rgb_lag_s=stamp_s - now.stamp_s,
        )
