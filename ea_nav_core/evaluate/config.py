"""What ``ea-nav eval`` runs, on which checkpoints and held-out seeds (one flag per field).

Held-out seeds: training episodes draw their world seeds from ``rng([seed, index])`` of
``sim.episodes.episode_spec`` with the training ``--seed`` (0 and 1 for the shipped model); the
evaluation's closed-loop worlds are ``make_world(kind, seed)`` with seeds counted up from
``world_seed0`` (navigation: + 10000 per kind; embodiment: + 100000 + 10000 per kind + 30000
per robot slot, ``experiments_closed_loop.EMBODIMENT_ROBOT_SLOTS``, so a robot's worlds do not
depend on the other robots of the run; pretraining ablation: + 200000 + 10000 per kind) and
its offline test episodes use generator seed ``test_seed``. ``run_evaluation`` skips every
closed-loop world seed that appears among the training episodes it is pointed at
(``train_data``) and drops such offline test episodes; the reports say how many were skipped.

Closed-loop methods (``nav_methods``, ``embodiment_methods``):

- ``ours_corr``: ours, Risk-Aware Correction on, no look-around before driving (the deployed
  behaviour until 2026-12-24 and the base of the ablations below);
- ``ours_stoponly``: ours, risky plans always stop and turn in place, never rotated by the
  correction head (``Policy.step(correction_mode='stop_only')``);
- ``ours_nocorr``: ours, ``use_correction`` off (risky plans are driven as predicted);
- ``ours_nocapture``: ours with correction, goal capture off (``goal_capture_radius_m`` 0: the
  plan is driven up to the goal; ``ea_nav_core.control``);
- ``ours_noguard``: ours with correction, the depth guard off (``ea_nav_core.safety``): the
  policy's own decisions alone, as deployed before 2026-12-21;
- ``ours_verified``: ours with correction and the guard, plus the two options that are off by
  default: verified correction (0.1 m) and the risk speed cap (0.2; ``ea_nav_core.control``);
- ``ours_scan``: ``ours_corr`` that looks around before driving to each goal
  (``ea_nav_core.heading_scan``): the node's default since 2026-12-24 (``start_scan``);
- ``ours_scan_stoponly`` / ``ours_scan_nocorr``: ``ours_scan`` with ``ours_stoponly``'s /
  ``ours_nocorr``'s handling of risky plans: the correction head's ablation in the behaviour
  the node runs (added 2026-12-24, with ``nav_kinds``, to measure it on many worlds);
- ``ours_scan_goal``: ``ours_scan`` whose scan, among the headings scoring within
  ``scan_goal_margin`` (default ``heading_scan.TRIED_SCAN_GOAL_MARGIN``) of the best, faces the
  one closest to the goal
  (``ScanSettings.goal_margin``; off by default);
- ``ours_scan_rescan``: ``ours_scan`` that looks around again when the body is stuck
  (``heading_scan.StallSettings``' defaults: net displacement under 15 % of the speed limit's
  in 8 s, at most twice a goal, the stalled heading +-30 deg avoided);
  ``ours_scan_rescan_any``: the same with no heading avoided (tried 2026-12-24, late night);
- ``ours_notoken``: the token-free model with correction (only with ``no_token_checkpoint``);
- ``reactive``: the depth-only reactive baseline;
- ``expert``: the privileged expert (true map and pose), the upper bound.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M
from ea_nav_core.heading_scan import DEFAULT_SCAN_ACCEPT_SCORE

__all__ = ['EvalConfig', 'EXPERIMENTS', 'METHODS', 'NAV_KINDS', 'LABEL_SOURCES']

EXPERIMENTS = ('perception', 'correction', 'navigation', 'embodiment', 'pretrain')
METHODS = (
    'ours_corr',
    'ours_stoponly',
    'ours_nocorr',
    'ours_nocapture',
    'ours_noguard',
    'ours_verified',
    'ours_scan',
    'ours_scan_goal',
    'ours_scan_stoponly',
    'ours_scan_nocorr',
    'ours_scan_rescan',
    'ours_scan_rescan_any',
    'ours_notoken',
    'reactive',
    'expert',
)
# Table 4's world kinds; a world's seed is world_seed0 + 10000 x its index here, so a run on a
# subset (``nav_kinds``) uses the same worlds as the full table
NAV_KINDS = ('easy', 'hard', 'indoor')
LABEL_SOURCES = ('exact', 'depth')  # Tables 2-3 test labels: simulator boxes, or depth fusion


@dataclass
class EvalConfig:
    out: str = 'reports'
    experiments: list[str] = field(default_factory=lambda: list(EXPERIMENTS))
    checkpoint: str = ''  # ours (stage 2 with augmentation); '' = the shipped checkpoint
    no_aug_checkpoint: str = ''  # stage 2 without augmentation (Table 2, right half)
    no_token_checkpoint: str = ''  # the model trained with use_embodiment_token off (Table 4)
    pretrain_runs: list[str] = field(default_factory=list)  # run dirs: with token, without
    train_data: list[str] = field(default_factory=list)  # episode dirs the models saw
    test_data: str = ''  # held-out episodes for Tables 2-3; '' = generate into out/_heldout
    test_episodes: int = 24  # generated held-out episodes (robot platforms, easy/hard/indoor)
    test_seed: int = 9001  # generator seed of the held-out episodes
    test_frame_stride: int = 6  # every n-th frame of a test episode is a test source frame
    test_labels: str = 'exact'  # Tables 2-3 labels: 'exact' sim geometry, 'depth' fusion
    world_seed0: int = 500_000  # first closed-loop world seed
    episodes: int = 40  # closed-loop worlds per (robot, world kind); every method on each
    embodiment_episodes: int = 40  # worlds per (robot, kind); every size and method on each
    ablation_episodes: int = 10  # per world kind for the pretraining ablation's SR
    robot: list[str] = field(default_factory=lambda: ['turtlebot4', 'go2'])  # Table 4 bodies
    nav_methods: list[str] = field(default_factory=lambda: list(METHODS))  # Table 4 rows
    nav_kinds: list[str] = field(default_factory=lambda: list(NAV_KINDS))  # Table 4 world kinds
    embodiment_robots: list[str] = field(default_factory=lambda: ['turtlebot4', 'go2'])
    # Table 5 rows: what the node runs (look-around on), the same without it, the ceiling
    embodiment_methods: list[str] = field(
        default_factory=lambda: ['ours_scan', 'ours_corr', 'expert']
    )
    size_base: str = 'turtlebot4'  # height / P_max / limits of the S..L sizes
    image_size: int = 64
    max_steps: int = 0  # closed-loop step limit; 0: 2x straight-line time at top speed + 10 s
    correction_threshold: float | None = None  # tau; None: each checkpoint's calibrated, else 0.5
    risk_threshold: float = DEFAULT_RISK_THRESHOLD_M  # delta_s
    # the look-around's accept score for ours_scan / ours_scan_goal (the node's is the default)
    scan_accept_score: float = DEFAULT_SCAN_ACCEPT_SCORE
    # ours_scan_goal's margin: headings scoring within it of the best compete, the one nearest
    # the goal wins (fractions of the speed limit); None: heading_scan.TRIED_SCAN_GOAL_MARGIN
    scan_goal_margin: float | None = None
    # the depth guard's clearance in m for every learned method (the node's depth_guard_margin);
    # None: its default, ``safety.DEFAULT_GUARD_MARGIN_M``
    guard_margin: float | None = None
    # which action of the plan gives the forward speed sent, for every learned method (the
    # node's speed_lookahead_steps; ``control.command_lookahead``); None: the default
    speed_lookahead_steps: int | None = None
    threads: int = 2  # torch threads of the offline experiments (this process)
    workers: int = 2  # closed-loop worker processes (1: in this process), one torch thread each
    progress: bool = True  # a tqdm bar per experiment
    seed: int = 0

    def __post_init__(self) -> None:
        from ea_nav_core.embodiment import ROBOT_PROFILES

        if isinstance(self.robot, str):  # EvalConfig(robot='go2') from Python
            self.robot = [self.robot]
        bad = [e for e in self.experiments if e not in EXPERIMENTS]
        if bad:
            raise ValueError(f'eval.experiments: unknown {bad}; choose from {EXPERIMENTS}')
        for name in ('nav_methods', 'embodiment_methods'):
            bad = [m for m in getattr(self, name) if m not in METHODS]
            if bad:
                raise ValueError(f'eval.{name}: unknown {bad}; choose from {METHODS}')
        bad = [k for k in self.nav_kinds if k not in NAV_KINDS]
        if bad or not self.nav_kinds:
            raise ValueError(
                f'eval.nav_kinds: unknown {bad or "(none named)"}; choose from {NAV_KINDS}'
            )
        for name in ('robot', 'embodiment_robots'):
            bad = [r for r in getattr(self, name) if r not in ROBOT_PROFILES]
            if bad:
                raise ValueError(f'eval.{name}: unknown {bad}; choose from {list(ROBOT_PROFILES)}')
        if not self.robot and 'navigation' in self.experiments:
            raise ValueError('eval.robot: name at least one robot for the navigation table')
        if not math.isfinite(self.scan_accept_score):
            raise ValueError(
                f'eval.scan_accept_score must be finite, got {self.scan_accept_score}'
            )
        if self.scan_goal_margin is not None and not (
            math.isfinite(self.scan_goal_margin) and self.scan_goal_margin >= 0
        ):
            raise ValueError(
                f'eval.scan_goal_margin must be finite and >= 0, got {self.scan_goal_margin}'
            )
        if self.guard_margin is not None and not (
            math.isfinite(self.guard_margin) and self.guard_margin >= 0
        ):
            raise ValueError(f'eval.guard_margin must be finite and >= 0, got {self.guard_margin}')
        steps = self.speed_lookahead_steps
        if steps is not None and not (isinstance(steps, int) and steps >= 0):
            raise ValueError(f'eval.speed_lookahead_steps must be an integer >= 0, got {steps!r}')
        if self.test_labels not in LABEL_SOURCES:
            raise ValueError(
                f'eval.test_labels must be one of {LABEL_SOURCES}, got {self.test_labels!r}'
            )
        for name in (
            'episodes',
            'embodiment_episodes',
            'ablation_episodes',
            'test_episodes',
            'test_frame_stride',
            'threads',
            'workers',
        ):
            if getattr(self, name) < 1:
                raise ValueError(f'eval.{name} must be >= 1, got {getattr(self, name)}')
