"""Risk Trajectory Augmentation (paper Sec. 3.3): risk trajectories with distance and bin labels.

The paper's three steps, offline, per source frame:

1. **Local point cloud map.** The depth of the source frame and the next frames (the paper: the
   next H) is fused with their odometry poses into one cloud in the source frame's base frame
   (:func:`ea_nav_core.pointcloud.fuse_with_flags`).
2. **Embodiment-conditioned occupancy.** The ground plane is fitted by RANSAC to the valid
   points of the central field of view; points at heights in ``(P_max, H]`` above it are the
   obstacles of this body. They are kept one per ``obstacle_resolution_m`` cell and checked
   against the body's rectangle exactly (the rectangle is the inflation: no disc
   approximation), with a clearance field to skip far poses (:class:`FootprintChecker`).
3. **Risk trajectories.** ``s_d = d_min / max(||w_H - w_0||, eps)``, the recorded trajectory
   is spline-smoothed, scaled about w0 by alphas sampled around ``s_d``, rotated by the 19
   correction bins (-45..45 degrees), and every candidate is collision-checked on its
   continuous path. Colliding candidates become risk samples; rotating a risk sample by each
   bin and checking again gives its multi-hot feasible-bin label.

Decisions where the paper is vague (all in :class:`RiskAugmentConfig`):

- ``d_min`` is the footprint clearance of the robot at w0 (the origin, heading +x): with
  ``alpha = s_d`` the trajectory's end is as far from w0 as the body is from the nearest
  obstacle, i.e. the reference scale at which it starts to touch when aimed at it.
- ``alpha ~ exp(N(log s_d, alpha_log_std))`` clipped to ``[alpha_min, alpha_max]``
  (``s_d <= 0``: alpha_min; no obstacle: alpha_max); ``num_scales`` alphas per frame.
- Distance label of waypoint i: the minimum footprint clearance over the continuous path from
  w_{i-1} to w_i (heading the path tangent, turning in place at waypoints), so the sample's
  minimum label is <= 0 exactly when it collides; clipped above at ``max_distance_m``.
- Risk samples: among the colliding candidates whose waypoints stay in the camera's field of
  view (paper Sec. 3.2: context stays consistent), ``max_risk_samples`` drawn uniformly
  without replacement.
- Verdicts are certified against the full obstacle cloud: the map keeps a subset of the
  obstacle points, so a risk sample (clearance <= 0 on the subset) collides with the full
  cloud too, and a bin is feasible only when its clearance on the subset exceeds one
  subset-cell diagonal, so it is clear of every obstacle point. Rotations in between (within a
  cell diagonal of touching) are labelled infeasible.
- With ``require_in_view`` a bin is feasible only when the rotated trajectory also stays in
  the reference camera's horizontal field of view: beyond it the map is unobserved, and free
  space there is unknown rather than free.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, fields

import numpy as np
from scipy.interpolate import splev, splprep

from ea_nav_core.collision import FootprintChecker
from ea_nav_core.correction import BINS_DEG
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.geometry import (
    DEFAULT_MAX_YAW_STEP_RAD,
    default_max_step_m,
    densify_path,
    labels_from_pose_clearance,
    obstacle_points,
    pose_clearance,
)
from ea_nav_core.ground import as_generator, fit_ground_ransac
from ea_nav_core.occupancy import dedupe_points
from ea_nav_core.pointcloud import CameraMount, fuse_with_flags

__all__ = [
    'AugmentResult',
    'RiskAugmentConfig',
    'RiskSample',
    'TrajectoryLabels',
    'augment_sample',
    'build_local_map',
    'label_trajectory',
    'risk_trajectory_augmentation',
    'smooth_trajectory',
]

_BIN_STEP_DEG = 5.0
_TOUCH_TOL_M = 1e-6  # verdicts keep this far from 0 so float noise cannot flip them


@dataclass(frozen=True)
class RiskAugmentConfig:
    """Choices of the augmentation; the reasons are in the comments."""

    # -- step 3: candidates
    num_scales: int = 3  # alphas per source frame; x 19 rotations = the candidate pool
    alpha_log_std: float = 0.5  # spread of log(alpha) around log(s_d): x/÷ 1.65 at 1 sigma
    alpha_min: float = 0.2  # shorter than 0.2 x the plan says nothing about its direction
    alpha_max: float = 1.5  # longer than 1.5 x leaves the region the future frames observed
    eps_m: float = 0.1  # the paper's epsilon: plans shorter than this are not blown up
    max_risk_samples: int = 4  # cap of risk samples per source frame (dataset balance)
    spline_smoothing_m: float = 0.03  # rms residual the smoothing spline may leave, metres
    require_in_view: bool = True  # risk waypoints inside the reference camera's field of view
    # -- step 2: obstacle map
    obstacle_resolution_m: float = 0.02  # one obstacle point kept per cell this size
    field_resolution_m: float = 0.05  # clearance field cell (pruning only, never a verdict)
    ransac_iterations: int = 48  # 30 % outliers: P(no clean triplet) = 0.66^48 < 1e-8
    ransac_threshold_m: float = 0.03  # inlier band of the floor: depth noise at 2-3 m
    ransac_max_tilt_deg: float = 30.0  # planes steeper than this are walls, not the floor
    ransac_max_offset_m: float | None = 0.5  # floor within this of the mount's ground
    ransac_max_points: int = 512  # points scoring each plane
    central_fraction: float = 0.6  # central field of view used for the ground fit
    # -- step 1: point cloud
    depth_stride: int = 1
    max_depth_m: float = 6.0  # beyond this consumer RGB-D depth is too noisy to label from
    # -- labels
    max_step_m: float | None = None  # path sampling step; None: default_max_step_m(body)
    max_yaw_step_deg: float = math.degrees(DEFAULT_MAX_YAW_STEP_RAD)
    max_distance_m: float = 5.0  # distance labels are clipped here (no obstacle: this value)
    # a bin is feasible only when its rotated path keeps this much clearance beyond the obstacle
    # cells' own margin (0: the paper's "collision-free"); a margin keeps the correction head
    # from calling a plan that only grazes an obstacle feasible (model card, "r5")
    feasible_clearance_m: float = 0.0

    def __post_init__(self) -> None:
        for f in fields(self):
            value = getattr(self, f.name)
            if value is None or isinstance(value, bool):
                continue
            if not math.isfinite(float(value)):
                raise ValueError(f'RiskAugmentConfig.{f.name} must be finite, got {value!r}')
        positive = (
            'num_scales',
            'alpha_log_std',
            'alpha_min',
            'eps_m',
            'spline_smoothing_m',
            'obstacle_resolution_m',
            'field_resolution_m',
            'ransac_iterations',
            'ransac_threshold_m',
            'ransac_max_points',
            'central_fraction',
            'depth_stride',
            'max_depth_m',
            'max_yaw_step_deg',
            'max_distance_m',
        )
        for name in positive:
            if getattr(self, name) <= 0:
                raise ValueError(
                    f'RiskAugmentConfig.{name} must be > 0, got {getattr(self, name)!r}'
                )
        if self.feasible_clearance_m < 0:
            raise ValueError(
                'RiskAugmentConfig.feasible_clearance_m must be >= 0, got '
                f'{self.feasible_clearance_m!r}'
            )
        if self.max_risk_samples < 0:
            raise ValueError(
                f'RiskAugmentConfig.max_risk_samples must be >= 0, got {self.max_risk_samples!r}'
            )
        if self.alpha_max < self.alpha_min:
            raise ValueError(
                f'RiskAugmentConfig.alpha_max ({self.alpha_max}) must be >= '
                f'alpha_min ({self.alpha_min})'
            )
        if self.central_fraction > 1.0:
            raise ValueError(
                f'RiskAugmentConfig.central_fraction must be <= 1, got {self.central_fraction!r}'
            )
        if self.max_step_m is not None and self.max_step_m <= 0:
            raise ValueError(
                f'RiskAugmentConfig.max_step_m must be > 0 or None, got {self.max_step_m!r}'
            )


@dataclass(frozen=True)
class TrajectoryLabels:
    """A trajectory with its Spatial Perception and Risk-Aware Correction targets."""

    waypoints: np.ndarray  # (H, 2) w1..wH, base frame of the source frame, metres
    distances: np.ndarray  # (H,) per-waypoint clearance of the path piece, metres, < 0 inside
    feasible: np.ndarray  # (19,) bool over BINS_DEG: this trajectory rotated by the bin is clear
    collides: bool  # its continuous path touches an obstacle


@dataclass(frozen=True)
class RiskSample(TrajectoryLabels):
    """An augmented, colliding trajectory: the smoothed plan scaled by alpha, then rotated."""

    alpha: float = 1.0
    rotation_deg: float = 0.0


@dataclass
class AugmentResult:
    """Everything one source frame gives: the recorded plan's labels and the risk samples."""

    original: TrajectoryLabels
    risk_samples: list[RiskSample]
    d_min_m: float  # footprint clearance at w0 (inf: no obstacle)
    s_d: float  # safety coefficient
    alphas: np.ndarray  # (num_scales,) the scales drawn
    obstacles_xy: np.ndarray  # (M, 2) the obstacle subset the verdicts were taken on
    ground_plane: tuple[np.ndarray, float] | None = None  # (normal, d), base frame
    n_candidates: int = 0  # size of the scale x rotation pool
    n_colliding: int = 0  # colliding candidates in the pool (in view, before the cap)
    timings_s: dict[str, float] = field(default_factory=dict)

    def samples(self) -> list[TrajectoryLabels]:
        """The original followed by the risk samples."""
        return [self.original, *self.risk_samples]


def smooth_trajectory(waypoints, smoothing_m: float = 0.03) -> np.ndarray:
    """(H, 2) smoothing-spline version of the plan w1..wH, with w0 = (0, 0) held fixed.

    A parametric cubic smoothing spline (FITPACK ``splprep``, chord-length parameter) through
    w0..wH whose rms residual is about ``smoothing_m``; w0 is weighted heavily and the result
    shifted so that w0 stays exactly at the origin. Each smoothed wi is read at wi's own
    parameter, so the spacing of the plan is kept. Plans too short or with repeated points to
    fit are returned unchanged.
    """
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 2 or len(w) == 0 or not np.all(np.isfinite(w)):
        raise ValueError(f'waypoints must be finite (H, 2) metres, got {w.shape}')
    pts = np.vstack([np.zeros((1, 2)), w])
    chord = np.hypot(*np.diff(pts, axis=0).T)
    if len(w) < 3 or np.any(chord < 1e-6):
        return w.copy()
    u = np.concatenate([[0.0], np.cumsum(chord)])
    u /= u[-1]
    weights = np.ones(len(pts))
    weights[0] = 100.0
    try:
        tck, _ = splprep(pts.T, w=weights, u=u, k=3, s=len(pts) * smoothing_m**2, quiet=2)
    except ValueError:
        return w.copy()
    out = np.stack(splev(u, tck), axis=1)
    return out[1:] - out[:1]


def _alphas(s_d: float, rng: np.random.Generator, cfg: RiskAugmentConfig) -> np.ndarray:
    if not s_d > 0.0:
        centre = cfg.alpha_min
    elif math.isinf(s_d):
        centre = cfg.alpha_max
    else:
        centre = s_d
    a = np.exp(rng.normal(math.log(centre), cfg.alpha_log_std, size=cfg.num_scales))
    return np.clip(a, cfg.alpha_min, cfg.alpha_max)


@dataclass(frozen=True)
class _View:
    """Horizontal field of view of the reference camera in the base frame."""

    x_m: float
    y_m: float
    yaw_rad: float
    half_angle_rad: float

    def contains(self, paths: np.ndarray) -> np.ndarray:
        """(...,) True where every waypoint of (..., H, 2) paths is inside the view."""
        bearing = np.arctan2(paths[..., 1] - self.y_m, paths[..., 0] - self.x_m) - self.yaw_rad
        bearing = (bearing + np.pi) % (2 * np.pi) - np.pi
        return np.all(np.abs(bearing) <= self.half_angle_rad, axis=-1)


class _Labeller:
    """Verdicts and labels of trajectories against one frame's obstacle subset."""

    def __init__(self, kept_xy: np.ndarray, embodiment: Embodiment, bounds, cfg) -> None:
        """``kept_xy``: the obstacle subset (one per obstacle_resolution_m cell)."""
        self.embodiment = embodiment
        # clearance a feasible path keeps: the obstacle cells' margin + the configured one
        self.margin_m = cfg.obstacle_resolution_m * math.sqrt(2.0) + cfg.feasible_clearance_m
        self.obstacles = kept_xy
        self.checker = FootprintChecker(
            self.obstacles,
            embodiment,
            bounds_xy=bounds,
            resolution_m=cfg.field_resolution_m,
            cap_m=self.margin_m + 2 * _TOUCH_TOL_M,
        )
        self.densify = {
            'start_pose': (0.0, 0.0, 0.0),
            'max_step_m': cfg.max_step_m or default_max_step_m(embodiment),
            'max_yaw_step_rad': math.radians(cfg.max_yaw_step_deg),
        }
        self.max_distance_m = cfg.max_distance_m

    def screen(self, paths: np.ndarray) -> np.ndarray:
        """(...,) capped minimum clearance of (..., H, 2) paths (see FootprintChecker)."""
        lead = paths.shape[:-2]
        dense, _ = densify_path(paths.reshape(-1, *paths.shape[-2:]), **self.densify)
        return self.checker.min_clearance_capped(dense).reshape(lead)

    def collides(self, value: np.ndarray) -> np.ndarray:
        return value <= -_TOUCH_TOL_M

    def feasible(self, value: np.ndarray) -> np.ndarray:
        return value > self.margin_m + _TOUCH_TOL_M

    def distances(self, paths: np.ndarray) -> np.ndarray:
        """(B, H) exact per-waypoint labels of (B, H, 2) paths, clipped at max_distance_m."""
        dense, tags = densify_path(paths, **self.densify)
        clear = self.checker.clearance_piecewise_min(dense, tags, paths.shape[1])
        labels = labels_from_pose_clearance(clear, tags, paths.shape[1])
        return np.minimum(labels, self.max_distance_m)


def _rotations(paths: np.ndarray, angles_deg) -> np.ndarray:
    """(S, A, H, 2): each of (S, H, 2) paths rotated about w0 = origin by each angle.

    The same arithmetic as ``rotate_trajectory(path, a, origin=(0, 0))`` for all angles at
    once (a test holds the two equal).
    """
    a = np.deg2rad(np.asarray(angles_deg, dtype=np.float64))
    c, s = np.cos(a)[None, :, None], np.sin(a)[None, :, None]  # (1, A, 1)
    x, y = paths[:, None, :, 0], paths[:, None, :, 1]  # (S, 1, H)
    return np.stack([x * c - y * s, x * s + y * c], axis=-1)


def _check_waypoints(waypoints) -> np.ndarray:
    w = np.asarray(waypoints, dtype=np.float64)
    if w.ndim != 2 or w.shape[1] != 2 or len(w) == 0 or not np.all(np.isfinite(w)):
        raise ValueError(
            f'waypoints must be finite (H, 2) metres (w1..wH, base frame), got {w.shape}'
        )
    return w


def _run(obstacles_xy, waypoints, embodiment, rng, cfg, view, timings):
    """Step 3 on a given obstacle set; returns (original labels, risk samples, info)."""
    t0 = time.perf_counter()
    w = _check_waypoints(waypoints)
    H = len(w)
    smoothed = smooth_trajectory(w, cfg.spline_smoothing_m)
    kept = dedupe_points(obstacles_xy, cfg.obstacle_resolution_m)
    d_min, s_d = _safety_coefficient(kept, w, embodiment, cfg)
    alphas = _alphas(s_d, rng, cfg)
    lab = _Labeller(kept, embodiment, _reach_bounds(smoothed, w, alphas), cfg)
    t1 = time.perf_counter()
    # Pool: alphas x 19 bins, and the original's own 19 rotations, in one batch.
    bins = BINS_DEG.tolist()
    scaled = alphas[:, None, None] * smoothed[None]  # (S, H, 2) about w0 = origin
    pool = _rotations(scaled, bins)  # (S, 19, H, 2)
    original_rot = _rotations(w[None], bins)[0]  # (19, H, 2)
    values = _screen_in_view(lab, np.concatenate([pool.reshape(-1, H, 2), original_rot]), view)
    pool_value = values[: pool.shape[0] * len(bins)].reshape(pool.shape[:2])
    original_value = values[pool.shape[0] * len(bins) :]
    pool_in_view = view.contains(pool) if view is not None else True
    colliding = lab.collides(pool_value)
    flat = np.flatnonzero(colliding & pool_in_view)
    chosen = rng.permutation(flat)[: cfg.max_risk_samples] if len(flat) else flat
    chosen = np.sort(chosen)
    t2 = time.perf_counter()
    s_idx, r_idx = np.divmod(chosen, len(bins))
    table = {}  # (scale index, rotation in degrees) -> feasible
    if len(chosen):
        pool_ok = lab.feasible(pool_value) & pool_in_view
        table = _feasible_rotations(lab, view, scaled, pool_ok, s_idx, r_idx, bins)
    labelled = np.concatenate([w[None], pool[s_idx, r_idx]]) if len(chosen) else w[None]
    dist = lab.distances(labelled)
    t3 = time.perf_counter()
    original_ok = lab.feasible(original_value)
    if view is not None:
        original_ok &= view.contains(original_rot)
    original = TrajectoryLabels(w.copy(), dist[0], original_ok, bool(dist[0].min() <= 0.0))
    risks = _risk_samples(pool, dist[1:], table, s_idx, r_idx, alphas, bins)
    if timings is not None:
        for name, dt in (
            ('candidates', t1 - t0),
            ('collision_check', t2 - t1),
            ('labels', t3 - t2),
        ):
            timings[name] = timings.get(name, 0.0) + dt
    info = {
        'd_min_m': d_min,
        's_d': s_d,
        'alphas': alphas,
        'obstacles_xy': lab.obstacles,
        'n_candidates': int(pool_value.size),
        'n_colliding': int(colliding.sum()),
    }
    return original, risks, info


def _safety_coefficient(kept, w, embodiment, cfg) -> tuple[float, float]:
    """``(d_min, s_d)``: the footprint clearance at w0 (the origin, heading +x) against the
    map, and ``s_d = d_min / max(||w_H - w_0||, eps)``."""
    d_min = float(
        pose_clearance(kept, np.zeros((1, 3)), embodiment.length / 2, embodiment.width / 2)[0]
    )
    return d_min, d_min / max(float(np.hypot(*w[-1])), cfg.eps_m)


def _reach_bounds(smoothed, w, alphas):
    """Bounds of every waypoint any candidate or rotation can reach (the clearance field's)."""
    reach = np.concatenate(
        [
            _rotations(
                alphas[:, None, None] * smoothed[None], np.arange(-90.0, 91.0, 5.0)
            ).reshape(-1, 2),
            _rotations(w[None], BINS_DEG.tolist()).reshape(-1, 2),
            np.zeros((1, 2)),
        ]
    )
    return (reach[:, 0].min(), reach[:, 0].max(), reach[:, 1].min(), reach[:, 1].max())


def _screen_in_view(lab, paths, view) -> np.ndarray:
    """Capped clearance of each path; out of view: neither a risk sample nor a feasible bin,
    so not screened (NaN)."""
    if view is None:
        return lab.screen(paths)
    values = np.full(len(paths), np.nan)
    seen = view.contains(paths)
    if seen.any():
        values[seen] = lab.screen(paths[seen])
    return values


def _feasible_rotations(lab, view, scaled, pool_ok, s_idx, r_idx, bins) -> dict:
    """Feasible bins of each chosen risk trajectory: ``{(scale index, degrees): feasible}``.

    A risk trajectory rotated by every bin is the scaled plan at rotation theta + b (theta + b
    in -90..90; -45..45 already screened in the pool, ``pool_ok``).
    """
    extra = sorted({round(bins[r] + b) for r in r_idx for b in bins} - set(map(round, bins)))
    need_scales = sorted(set(s_idx.tolist()))
    table = {}
    for s in need_scales:
        for k, a in enumerate(bins):
            table[(s, round(a))] = bool(pool_ok[s, k])
    if extra:
        extra_paths = _rotations(scaled[need_scales], extra)  # (S', E, H, 2)
        # Out of view is infeasible whatever the map says: screen only the rest.
        extra_ok = view.contains(extra_paths) if view is not None else None
        if extra_ok is None:
            extra_ok = lab.feasible(lab.screen(extra_paths))
        elif extra_ok.any():
            extra_ok[extra_ok] = lab.feasible(lab.screen(extra_paths[extra_ok]))
        for j, s in enumerate(need_scales):
            for k, a in enumerate(extra):
                table[(s, a)] = bool(extra_ok[j, k])
    return table


def _risk_samples(pool, dist, table, s_idx, r_idx, alphas, bins) -> list[RiskSample]:
    """The chosen pool entries as :class:`RiskSample` with their distance and bin labels."""
    risks = []
    for n, (s, r) in enumerate(zip(s_idx.tolist(), r_idx.tolist(), strict=True)):
        theta = round(bins[r])
        ok = np.array([table[(s, theta + round(b))] for b in bins])
        risks.append(
            RiskSample(
                pool[s, r].copy(),
                dist[n],
                ok,
                True,
                alpha=float(alphas[s]),
                rotation_deg=float(theta),
            )
        )
    return risks


def _fit_ground(points, rng, cfg: RiskAugmentConfig):
    """The RANSAC ground plane of ``points`` with the limits of ``cfg`` (``fit_ground_ransac``)."""
    return fit_ground_ransac(
        points,
        rng,
        n_iterations=cfg.ransac_iterations,
        threshold_m=cfg.ransac_threshold_m,
        max_tilt_rad=math.radians(cfg.ransac_max_tilt_deg),
        max_offset_m=cfg.ransac_max_offset_m,
        max_points=cfg.ransac_max_points,
    )


def _obstacles_from(cloud_or_xy, embodiment, rng, cfg):
    """(M, 2) obstacles and the plane from (M, 2) obstacles or an (N, 3) base-frame cloud."""
    a = np.asarray(cloud_or_xy, dtype=np.float64)
    if a.size == 0:
        return np.zeros((0, 2)), None
    if a.ndim == 2 and a.shape[1] == 2:
        return a, None
    if a.ndim == 2 and a.shape[1] == 3:
        plane = _fit_ground(a, rng, cfg)
        return obstacle_points(a, embodiment, plane), plane
    raise ValueError(
        f'augment_sample takes (M, 2) obstacle xy or an (N, 3) base-frame cloud, got {a.shape}'
    )


def augment_sample(
    obstacles_or_cloud,
    waypoints,
    embodiment: Embodiment,
    rng=None,
    cfg: RiskAugmentConfig | None = None,
    *,
    view_half_angle_rad: float | None = None,
) -> list[RiskSample]:
    """Risk samples of one plan: step 3 of the augmentation (and step 2 given a cloud).

    ``obstacles_or_cloud``: (M, 2) obstacle xy, or an (N, 3) base-frame cloud whose ground is
    fitted by RANSAC. ``waypoints``: the recorded plan w1..wH (H, 2) with the robot at the
    origin heading +x. ``rng``: Generator or seed (None: 0). ``view_half_angle_rad``: when given
    (and ``cfg.require_in_view``), risk waypoints must lie within it of the +x axis.
    """
    return label_trajectory(
        obstacles_or_cloud,
        waypoints,
        embodiment,
        rng,
        cfg,
        view_half_angle_rad=view_half_angle_rad,
    ).risk_samples


def label_trajectory(
    obstacles_or_cloud,
    waypoints,
    embodiment: Embodiment,
    rng=None,
    cfg: RiskAugmentConfig | None = None,
    *,
    view_half_angle_rad: float | None = None,
) -> AugmentResult:
    """:func:`augment_sample` returning the whole :class:`AugmentResult` (original labels too)."""
    cfg = cfg or RiskAugmentConfig()
    gen = as_generator(rng)
    obstacles, plane = _obstacles_from(obstacles_or_cloud, embodiment, gen, cfg)
    view = None
    if cfg.require_in_view and view_half_angle_rad is not None:
        view = _View(0.0, 0.0, 0.0, float(view_half_angle_rad))
    original, risks, info = _run(obstacles, waypoints, embodiment, gen, cfg, view, None)
    return AugmentResult(original, risks, ground_plane=plane, **info)


def build_local_map(
    depths,
    K,
    mount: CameraMount,
    poses,
    embodiment: Embodiment,
    rng=None,
    cfg: RiskAugmentConfig | None = None,
    timings: dict | None = None,
):
    """Steps 1-2: ``(cloud (N, 3), obstacles_xy (M, 2), plane)`` in frame 0's base frame.

    ``depths`` (T, h, w) metres with intrinsics ``K`` and ``mount``; ``poses`` (T, 3) odom
    ``(x_m, y_m, yaw_rad)``; frame 0 is the source frame. When the central field holds too
    few points for a plane, all points are used; when no plane passes the limits, the mount's
    ground (base z = 0) is taken and ``plane`` is None.
    """
    cfg = cfg or RiskAugmentConfig()
    gen = as_generator(rng)
    t0 = time.perf_counter()
    cloud, central = fuse_with_flags(
        depths,
        K,
        mount,
        poses,
        0,
        stride=cfg.depth_stride,
        max_depth_m=cfg.max_depth_m,
        central_fraction=cfg.central_fraction,
    )
    t1 = time.perf_counter()
    fit_pts = cloud[central] if central.sum() >= 3 else cloud
    plane = None
    if len(fit_pts) >= 3:
        try:
            plane = _fit_ground(fit_pts, gen, cfg)
        except ValueError:
            plane = None
    obstacles = obstacle_points(cloud, embodiment, plane)
    t2 = time.perf_counter()
    if timings is not None:
        timings['point_cloud'] = timings.get('point_cloud', 0.0) + (t1 - t0)
        timings['ground_obstacles'] = timings.get('ground_obstacles', 0.0) + (t2 - t1)
    return cloud, obstacles, plane


def _view_of(K, width_px: int, mount: CameraMount) -> _View:
    K = np.asarray(K, dtype=np.float64)
    left = math.atan2(K[0, 2] + 0.5, K[0, 0])
    right = math.atan2(width_px - 0.5 - K[0, 2], K[0, 0])
    return _View(mount.x_m, mount.y_m, mount.yaw_rad, min(left, right))


def risk_trajectory_augmentation(
    depths,
    K,
    mount: CameraMount,
    poses,
    waypoints,
    embodiment: Embodiment,
    seed=0,
    cfg: RiskAugmentConfig | None = None,
    timings: dict | None = None,
) -> AugmentResult:
    """The whole augmentation for one source frame, from raw inputs.

    ``depths``: (T, h, w) metres, the source frame first and the next frames after it (the
    paper fuses the next H); ``K``: (3, 3) intrinsics; ``mount``: the camera on the body;
    ``poses``: (T, 3) odom ``(x_m, y_m, yaw_rad)`` of each frame; ``waypoints``: (H, 2) the
    recorded plan w1..wH in the source frame's base frame; ``seed``: int or Generator, the one
    source of randomness (RANSAC, alphas, sample choice), so a seed gives identical labels.
    ``timings``: optional dict that receives seconds per step (``point_cloud``,
    ``ground_obstacles``, ``candidates``, ``collision_check``, ``labels``).
    """
    cfg = cfg or RiskAugmentConfig()
    gen = as_generator(seed)
    times: dict[str, float] = {}
    depth = np.asarray(depths)
    _, obstacles, plane = build_local_map(depth, K, mount, poses, embodiment, gen, cfg, times)
    view = _view_of(K, depth.shape[-1], mount) if cfg.require_in_view else None
    original, risks, info = _run(obstacles, waypoints, embodiment, gen, cfg, view, times)
    if timings is not None:
        for k, v in times.items():
            timings[k] = timings.get(k, 0.0) + v
    return AugmentResult(original, risks, ground_plane=plane, timings_s=times, **info)
