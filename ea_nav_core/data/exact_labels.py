"""Stage 2 labels from the simulator's exact geometry instead of the depth-fused local map.

In simulation the boxes are known, so Spatial Perception's distance labels and the correction
head's feasible bins need not inherit the depth labeller's errors (ground fitted by RANSAC,
fused noisy depth, occupancy cells): the obstacles of a frame are the outlines of the boxes this
body can hit (``sim.worlds.height_class``: neither stepped over nor passed under), sampled every
``OUTLINE_SPACING_M``, in the base frame of the frame. They go through the same step 3 of the
Risk Trajectory Augmentation (``augment.label_trajectory``: clearance of the footprint along
the plan, scaled and rotated risk trajectories, multi-hot feasible bins) as the depth path does,
so both label sources share one definition of "distance" and "feasible". Bags have no boxes and
keep the depth path (``risk_build``).

The simulator runs without odometry drift for training data, so the odom frame of the records
is the world frame of the boxes.
"""

from __future__ import annotations

import numpy as np

from ea_nav_core.data.records import EpisodeRecord
from ea_nav_core.data.risk_labels import RiskLabels
from ea_nav_core.data.samples import SampleTiming, plan_waypoints
from ea_nav_core.frames import odom_to_base
from ea_nav_core.sim.worlds import passes_under, steps_over

__all__ = ['relevant_box_rows', 'box_outline_points', 'exact_frame_labels', 'build_exact_labels']

OUTLINE_SPACING_M = 0.02  # below the 5 cm the expert plans at
CROP_RADIUS_M = 7.0  # outline points farther than this from the robot are dropped
_MIN_PLAN_M = 0.05


def relevant_box_rows(obstacles: np.ndarray, embodiment) -> np.ndarray:
    """Rows [cx, cy, cz, hx, hy, hz, yaw, pattern] of the boxes the body can hit.

    The rule of ``sim.worlds.height_class`` on ``World.obstacle_array`` rows.
    """
    o = np.asarray(obstacles, np.float64).reshape(-1, 8)
    bottom, top = o[:, 2] - o[:, 5], o[:, 2] + o[:, 5]
    return o[~steps_over(top, embodiment) & ~passes_under(bottom, embodiment)]


def box_outline_points(rows: np.ndarray, spacing_m: float = OUTLINE_SPACING_M) -> np.ndarray:
    """(N, 2) world-frame points every ``spacing_m`` along each box's floor outline."""
    pts = []
    for cx, cy, _, hx, hy, _, yaw, _ in np.asarray(rows, np.float64).reshape(-1, 8):
        nx = max(1, int(np.ceil(2 * hx / spacing_m)))
        ny = max(1, int(np.ceil(2 * hy / spacing_m)))
        u = np.linspace(-hx, hx, nx + 1)
        v = np.linspace(-hy, hy, ny + 1)
        local = np.concatenate(
            [
                np.stack([u, np.full_like(u, -hy)], 1),
                np.stack([u, np.full_like(u, hy)], 1),
                np.stack([np.full_like(v, -hx), v], 1),
                np.stack([np.full_like(v, hx), v], 1),
            ]
        )
        c, s = np.cos(yaw), np.sin(yaw)
        pts.append(local @ np.array([[c, s], [-s, c]]) + (cx, cy))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def exact_frame_labels(
    rec: EpisodeRecord,
    t: int,
    timing: SampleTiming,
    seed,
    max_risk: int,
    outline_xy: np.ndarray | None = None,
    embodiment=None,
    feasible_clearance_m: float = 0.0,
):
    """``augment.AugmentResult`` of frame t from the record's boxes (None: standing plan).

    ``outline_xy``: the record's outline points (``box_outline_points``) when the caller has
    them already; ``embodiment``: label for this body instead of the record's own;
    ``feasible_clearance_m``: ``RiskAugmentConfig.feasible_clearance_m``.
    """
    from ea_nav_core.augment import label_trajectory
    from ea_nav_core.data.risk_build import label_config
    from ea_nav_core.embodiment import Embodiment

    if rec.obstacles is None:
        raise ValueError(f'episode {rec.source!r} has no obstacles: exact labels need sim data')
    body = embodiment if embodiment is not None else Embodiment.from_vector(rec.embodiment)
    waypoints = plan_waypoints(rec, t, timing)
    if float(np.hypot(*waypoints[-1])) < _MIN_PLAN_M:
        return None
    if outline_xy is None:
        outline_xy = box_outline_points(relevant_box_rows(rec.obstacles, body))
    pose = rec.pose[t].astype(np.float64)
    near = np.hypot(*(outline_xy - pose[:2]).T) < CROP_RADIUS_M
    local = odom_to_base(outline_xy[near], pose)
    cfg = label_config(max_risk, feasible_clearance_m)
    return label_trajectory(local, waypoints, body, np.random.default_rng(seed), cfg)


def build_exact_labels(
    records: list[EpisodeRecord],
    timing: SampleTiming,
    stride: int,
    max_risk: int,
    seed: int,
    progress: bool = True,
    feasible_clearance_m: float = 0.0,
    index_offset: int = 0,
    desc: str = 'exact risk labels',
) -> RiskLabels:
    """The ``RiskLabels`` cache of ``risk_build.build_risk_labels``, from exact geometry
    (``index_offset`` as there: the seed of frame t of record j is
    ``[seed, index_offset + j, t]``)."""
    from ea_nav_core.data.risk_build import collect_labels
    from ea_nav_core.embodiment import Embodiment

    outlines: dict[int, np.ndarray] = {}

    def label(i: int, t: int):
        rec = records[i]
        if i not in outlines:
            outlines.clear()  # one record at a time: frames come ordered by record
            body = Embodiment.from_vector(rec.embodiment)
            outlines[i] = box_outline_points(relevant_box_rows(rec.obstacles, body))
        return exact_frame_labels(
            rec,
            t,
            timing,
            [seed, index_offset + i, t],
            max_risk,
            outlines[i],
            None,
            feasible_clearance_m,
        )

    info = {'max_risk': max_risk, 'seed': seed, 'source': 'exact'}
    if feasible_clearance_m:
        info['feasible_clearance_m'] = feasible_clearance_m
    return collect_labels(records, timing, stride, label, desc, info, progress)
