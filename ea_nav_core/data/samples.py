"""Training samples from an :class:`EpisodeRecord`: history, horizon and hindsight goals.

Timing (stored in the dataset and checked against the model config):
- the k RGB frames of the history are ``frame_stride = frame_interval_s / dt_s`` steps apart,
  the newest at t; before the episode has k frames the oldest available frame is repeated
  (the policy runtime does the same while its frame cache fills);
- the H horizon waypoints are the base poses at ``t + (i + 1) * horizon_stride`` for
  i = 0..H-1, ``horizon_stride = horizon_dt_s / dt_s``, expressed in the base frame at t
  (x forward, y left, metres); past the end of the recording the last pose is held, which
  teaches the model to stop at its goal;
- the H actions (v m/s, w rad/s) are the unicycle velocities that take each waypoint to the
  next in ``horizon_dt_s`` (see :func:`poses_to_actions`), so the action targets and the
  trajectory targets describe the same motion.

DAgger records (``rec.label_poses``, see ``records.py``) take the H waypoints from the expert's
plan stored for step t instead of the recorded future, and always the episode's goal.

Goal (the paper's g, base frame at t): with probability ``hindsight_prob`` a *hindsight* goal,
the base position at a uniformly drawn future step between the end of the horizon and the end
of the recording (relabelling: the recorded motion is a demonstration of reaching any later
point of itself); otherwise the recording's own goal. Bags have no goal and always relabel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.frames import odom_to_base, wrap_angle

__all__ = [
    'SampleTiming',
    'build_sample',
    'odom_to_base',
    'poses_to_actions',
    'future_pose_indices',
    'history_indices',
    'plan_waypoints',
    'model_timing',
]


@dataclass(frozen=True)
class SampleTiming:
    history: int  # k RGB frames
    horizon: int  # H waypoints / actions
    frame_stride: int  # recording steps between history frames
    horizon_stride: int  # recording steps between horizon waypoints
    dt_s: float  # recording step

    @classmethod
    def from_intervals(
        cls, history: int, horizon: int, frame_interval_s: float, horizon_dt_s: float, dt_s: float
    ) -> SampleTiming:
        def stride(interval: float, name: str) -> int:
            n = int(round(interval / dt_s))
            if n < 1 or abs(n * dt_s - interval) > 1e-6 + 1e-3 * interval:
                raise ValueError(
                    f'model config {name} = {interval} s is not a whole multiple '
                    f'of the recording step dt = {dt_s} s; regenerate the data '
                    f'at a dt that divides it or change {name}'
                )
            return n

        return cls(
            history,
            horizon,
            stride(frame_interval_s, 'frame_interval_s'),
            stride(horizon_dt_s, 'horizon_dt_s'),
            dt_s,
        )

    @property
    def horizon_dt_s(self) -> float:
        return self.horizon_stride * self.dt_s

    @property
    def frame_interval_s(self) -> float:
        return self.frame_stride * self.dt_s


def history_indices(t: int, timing: SampleTiming) -> np.ndarray:
    """(k,) frame indices oldest first, the newest being t; clamped at 0."""
    offs = np.arange(timing.history - 1, -1, -1) * timing.frame_stride
    return np.maximum(t - offs, 0)


def future_pose_indices(t: int, length: int, timing: SampleTiming) -> np.ndarray:
    """(H,) indices of the horizon waypoints, held at the last step of the recording."""
    idx = t + np.arange(1, timing.horizon + 1) * timing.horizon_stride
    return np.minimum(idx, length - 1)


def poses_to_actions(poses: np.ndarray, dt_s: float) -> np.ndarray:
    """(N+1, 3) poses -> (N, 2) unicycle (v, w) driving each pose to the next in ``dt_s``.

    w = dyaw / dt. v is the arc length over dt: a constant-curvature arc turning by dyaw has
    chord c = 2 r sin(dyaw / 2), so the arc is c * (dyaw / 2) / sin(dyaw / 2); it is signed by
    the chord's direction relative to the mid heading (reversing gives v < 0).
    """
    poses = np.asarray(poses, dtype=np.float64)
    d = np.diff(poses[:, :2], axis=0)
    dyaw = wrap_angle(np.diff(poses[:, 2]))
    chord = np.hypot(d[:, 0], d[:, 1])
    mid = poses[:-1, 2] + 0.5 * dyaw
    forward = d[:, 0] * np.cos(mid) + d[:, 1] * np.sin(mid)
    half = 0.5 * dyaw
    ratio = np.where(np.abs(half) > 1e-6, half / np.sin(np.where(half == 0, 1.0, half)), 1.0)
    v = np.sign(forward) * chord * ratio / dt_s
    return np.stack([v, dyaw / dt_s], axis=-1).astype(np.float32)


def plan_waypoints(rec: EpisodeRecord, t: int, timing: SampleTiming) -> np.ndarray:
    """(H, 2) the plan of step t in its base frame: the DAgger label when the record has one,
    else the recorded future poses (held at the end of the recording)."""
    pose_t = rec.pose[t].astype(np.float64)
    if rec.label_poses is not None:
        future = rec.label_poses[t]
    else:
        future = rec.pose[future_pose_indices(t, rec.length, timing)]
    return odom_to_base(future[:, :2].astype(np.float64), pose_t)


def build_sample(
    rec: EpisodeRecord,
    t: int,
    timing: SampleTiming,
    rng: np.random.Generator,
    hindsight_prob: float,
) -> dict[str, np.ndarray]:
    """Numpy sample at step ``t`` (shapes as the model's batch, without the batch axis)."""
    n = rec.length
    if not 0 <= t < n:
        raise IndexError(f'step {t} outside episode {rec.source!r} of {n} steps')
    hist = history_indices(t, timing)
    fut = future_pose_indices(t, n, timing)
    pose_t = rec.pose[t].astype(np.float64)
    future = rec.pose[fut] if rec.label_poses is None else rec.label_poses[t]
    chain = np.concatenate([pose_t[None], future.astype(np.float64)], axis=0)
    waypoints = odom_to_base(chain[1:, :2], pose_t)
    actions = poses_to_actions(chain, timing.horizon_dt_s)

    first_goal_step = min(n - 1, t + timing.horizon * timing.horizon_stride)
    # a DAgger label is the expert's way to the episode's goal, never to a hindsight point
    use_hindsight = rec.label_poses is None and (
        rec.goal_odom is None or rng.random() < hindsight_prob
    )
    if use_hindsight:
        j = int(rng.integers(first_goal_step, n)) if first_goal_step < n - 1 else n - 1
        goal_odom = rec.pose[j, :2]
    else:
        goal_odom = rec.goal_odom
    goal = odom_to_base(np.asarray(goal_odom, dtype=np.float64), pose_t)

    rgb = rec.rgb[hist].astype(np.float32).transpose(0, 3, 1, 2) / 255.0  # (k, 3, S, S)
    depth = rec.depth[t].astype(np.float32)[None]  # (1, S, S) metres, NaN invalid
    return {
        'rgb': rgb,
        'depth': depth,
        'goal': goal.astype(np.float32),
        'embodiment': np.asarray(rec.embodiment, dtype=np.float32),
        'actions': actions,
        'traj': waypoints.astype(np.float32),
        'hindsight': np.float32(use_hindsight),
    }


def model_timing(model_cfg, dt_s: float) -> SampleTiming:
    """The ``SampleTiming`` of a model configuration (k, H, frame interval, horizon step) for
    records stepped every ``dt_s`` seconds."""
    return SampleTiming.from_intervals(
        model_cfg.history,
        model_cfg.horizon,
        model_cfg.frame_interval_s,
        model_cfg.horizon_dt_s,
        dt_s,
    )
