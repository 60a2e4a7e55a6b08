"""What ``ea-nav eval`` runs, on which checkpoints and held-out seeds (one flag per field).

Held-out seeds: training episodes draw their world seeds from ``rng([seed, index])`` of
``sim.episodes.episode_spec`` with the training ``--seed`` (0 and 1 for the shipped model); the
evaluation's closed-loop worlds are ``make_world(kind, world_seed0 + i)`` and its offline test
episodes use generator seed ``test_seed``. ``run_evaluation`` checks that no evaluation world
seed appears among the training episodes it is pointed at (``train_data``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ['EvalConfig', 'EXPERIMENTS']

EXPERIMENTS = ('perception', 'correction', 'navigation', 'embodiment', 'pretrain')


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
    world_seed0: int = 500_000  # first closed-loop world seed
    episodes: int = 15  # closed-loop episodes per (world kind, method)
    embodiment_episodes: int = 8  # per (world kind, robot, size) in experiment 4
    ablation_episodes: int = 10  # per world kind for the pretraining ablation's SR
    robot: str = 'turtlebot4'  # body of the closed-loop navigation table
    embodiment_robots: list[str] = field(default_factory=lambda: ['turtlebot4', 'go2'])
    size_base: str = 'turtlebot4'  # height / P_max / limits of the S..L sizes
    image_size: int = 64
    max_steps: int = 0  # closed-loop step limit; 0: 2x straight-line time at top speed + 10 s
    correction_threshold: float | None = None  # tau; None: each checkpoint's calibrated, else 0.5
    risk_threshold: float = 0.5  # delta_s
    threads: int = 2
    seed: int = 0

    def __post_init__(self) -> None:
        bad = [e for e in self.experiments if e not in EXPERIMENTS]
        if bad:
            raise ValueError(f'eval.experiments: unknown {bad}; choose from {EXPERIMENTS}')
        for name in (
            'episodes',
            'embodiment_episodes',
            'ablation_episodes',
            'test_episodes',
            'test_frame_stride',
            'threads',
        ):
            if getattr(self, name) < 1:
                raise ValueError(f'eval.{name} must be >= 1, got {getattr(self, name)}')
