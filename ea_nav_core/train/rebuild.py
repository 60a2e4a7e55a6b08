"""``ea-nav rebuild``: the one resumable command that rebuilds the shipped checkpoint.

Steps, each skipped when its output exists (so a killed run resumes where it stopped; the
training steps resume from their own ``state.safetensors``):

1. ``data``: expert episodes (``sim.episodes``) in all six world kinds (``gap`` and ``hard``
   twice as often), bodies from ``scaled_robot`` (robots scaled 1-2.2x, low cameras; three
   shares) and the three shipped robots, 30 % of the starts with a random heading.
2. ``stage1``: behaviour cloning of the action branch on them (``TrainConfig`` stage
   ``pretrain``), with the turn-weighted BC loss and an 8 x 8 depth token grid.
2b. ``scan_views`` (``scan_views`` > 0, off by default), before the rounds: still views of
   world starts at many headings, labelled with the expert's plan from rest
   (``train.scan_views``), the input the node's look-around scores; every BC round and stage 2
   train on them.
3. ``dagger_<r>``: for each DAgger round r = 1..R, the latest checkpoint drives
   ``dagger_episodes`` new episodes (``train.dagger``; the expert's command is executed with
   probability ``beta_r = dagger_beta0 / 2**(r-1)``) and every state is labelled by the expert;
   then BC continues from that checkpoint on the expert data plus every round so far. The
   rollouts drive through the action branch alone, or with ``dagger_guard`` through the node's
   depth guard and with ``dagger_correction`` the correction gate too (the states the deployed
   controller reaches: held in front of an obstacle rather than colliding with it).
4. ``stage2``: Spatial Perception and Risk-Aware Correction (``finetune``, encoders frozen), on
   the same data, labels from the simulator's exact geometry (``data.exact_labels``).
5. ``calibrate``: tau by the offline sweep on fresh validation episodes (``evaluate.calibrate``),
   feasible bins labelled from the exact geometry (until 2026-12-20 from the depth labeller).

Continuing a trained model (``init_checkpoint`` with ``first_round``): steps 2-3 start from that
checkpoint instead of stage 1 and run only rounds ``first_round`` .. ``dagger_rounds``, with the
seeds and betas of those round numbers, and their BC sees the expert data and those rounds
(the earlier rounds' data belong to the run that made the checkpoint; ``extra_data`` names
such directories to aggregate anyway, as DAgger intends). Stage 2 and tau follow as above (the
model card says which checkpoints were made this way).

Everything random is seeded from ``seed``; the log ``rebuild_log.json`` records the wall time
and the result of every step. The evaluation is a separate command (``ea-nav eval``), run on
held-out worlds (see the model card).
"""

from __future__ import annotations

import json
import shutil
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ea_nav_core.atomic_files import atomic_path, write_text_atomic
from ea_nav_core.data.sim_dataset import EPISODE_GLOB

__all__ = ['RebuildConfig', 'parse_pairs', 'rebuild']

ROBOT_MIX = ('scaled_robot', 'scaled_robot', 'scaled_robot', 'turtlebot4', 'go2',
             'turtlebot3_burger')  # fmt: skip
KIND_MIX = ('easy', 'hard', 'indoor', 'gap', 'overhang', 'curb', 'gap', 'hard')


@dataclass
class RebuildConfig:
    out_dir: str = 'runs/rebuild'  # every step's output; a rerun resumes from what is there
    seed: int = 0  # seeds everything random (episodes, rounds, training)
    workers: int = 2  # processes for data generation and DAgger rollouts
    # torch threads while training. 1, not 2: with anything else running on the two cores, two
    # OpenMP threads wait on each other (measured 0.6-1.5 steps/s against 2.8 with one thread)
    threads: int = 1
    expert_episodes: int = 1000  # step 1: expert demonstrations in all six world kinds
    random_heading_prob: float = 0.3  # expert data; DAgger uses 0.5
    preset: str = 'tiny'  # EANavConfig.preset: 'tiny' (64 px, CPU) or 'paper'
    depth_grid: int = 8  # 8 x 8 depth tokens: one token ~11 deg of the 90 deg view
    # depth is clipped at and divided by this. At the preset's 10 m the scenes that matter
    # (obstacles within 3 m) use 0-0.3 of the input range and the depth tokens hardly vary
    # (std over a batch 0.005, flat over 120 steps on depth alone; 0.017 rising to 0.023 at
    # 2.5 m): 4 m keeps a gap 3 m ahead visible and the signal 2.5x stronger.
    max_depth_m: float = 4.0
    # BC loss weights of the normalised (dx, dy, dyaw) action dims: heading weighted up
    action_dim_weights: list[float] = field(default_factory=lambda: [1.0, 1.0, 12.0])
    batch_size: int = 64
    stage1_steps: int = 2500  # behaviour cloning steps of stage 1
    dagger_rounds: int = 2  # DAgger rounds after stage 1 (the last round number)
    dagger_episodes: int = 200  # rollouts per round
    dagger_beta0: float = 0.5  # round r executes the expert's command with p = beta0 / 2**(r-1)
    dagger_steps: int = 800  # BC steps after each round's rollouts
    # peak lr of each round's BC (cosine to a tenth of it). 1e-3, the stage 1 peak, is what the
    # shipped rounds 1-4 ran with (the field was not wired before 2026-12-20; the model card
    # then said 5e-4)
    dagger_lr_max: float = 1e-3
    # world kinds the DAgger rollouts draw from (default: the expert data's mix)
    dagger_kinds: list[str] = field(default_factory=lambda: list(KIND_MIX))
    # bodies the DAgger rollouts draw from (default: the expert data's mix)
    dagger_robots: list[str] = field(default_factory=lambda: list(ROBOT_MIX))
    # 'kind:robot' pairs the DAgger rollouts draw from instead of dagger_kinds x dagger_robots
    # (each rollout one pair, a pair listed twice drawn twice as often): puts a body in the
    # world where its size decides the route ('curb:go2' climbs, 'curb:turtlebot4' goes round)
    dagger_pairs: list[str] = field(default_factory=list)
    # the controller DAgger rollouts drive through: the node's depth guard after each decision,
    # the correction gate (train.dagger). Both off for rounds 1-4 of the shipped checkpoint
    dagger_guard: bool = False
    dagger_correction: bool = False  # see dagger_guard
    # DAgger rollouts start with the node's look-around (start_scan, ea_nav_core.heading_scan),
    # so the rounds label the states the deployed policy reaches after it. Off before round 11
    dagger_scan: bool = False
    # still views of world starts at many headings, labelled by the expert from rest
    # (train.scan_views: the input the look-around scores); worlds drawn like the DAgger
    # rollouts (dagger_kinds x dagger_robots or dagger_pairs), every BC round and stage 2 train
    # on them. 0: none (every checkpoint before r15)
    scan_views: int = 0
    scan_view_headings: int = 12  # views per world, evenly spaced round the circle
    scan_view_weight: int = 2  # training samples per view (a view file has weight + 1 rows)
    # continue from a trained checkpoint instead of stage 1: the DAgger rounds first_round ..
    # dagger_rounds start from it (their seeds and betas are those of their round numbers), and
    # their BC runs on the expert data, those rounds and extra_data (model card, "r5")
    init_checkpoint: str = ''
    first_round: int = 1  # with init_checkpoint: the first round to run
    # episode directories of earlier runs (e.g. another rebuild's data/dagger_5) that every BC
    # round and stage 2 train on besides this run's own data; each must hold episodes
    extra_data: list[str] = field(default_factory=list)
    stage2_steps: int = 800  # stage 2 (Spatial Perception, correction) steps, encoders frozen
    # stage 2 weighs errors near obstacles up (EANavConfig.distance_near_gain); 0: the plain
    # Huber of the shipped model. 3 was tried (model card, "Tried and not shipped")
    distance_near_gain: float = 0.0
    # stage 2: a correction bin is labelled feasible only with this clearance, m (0: the
    # shipped rule, collision-free; TrainConfig.feasible_clearance_m)
    feasible_clearance_m: float = 0.0
    label_stride: int = 10  # stage 2: exact labels for every n-th frame
    val_episodes: int = 24  # fresh episodes tau is calibrated on
    hindsight_prob: float = 0.3  # share of samples whose goal is relabelled to a later pose
    progress: bool = True  # progress bars


def _log(out: Path, step: str, info: dict, did_work: bool = True) -> None:
    """Record a step's result; a step resumed with nothing left to do keeps its first entry."""
    path = out / 'rebuild_log.json'
    log = json.loads(path.read_text()) if path.exists() else {}
    if not did_work and step in log:
        return
    log[step] = info
    write_text_atomic(path, json.dumps(log, indent=2) + '\n')


def _logged(out: Path, step: str) -> dict:
    path = out / 'rebuild_log.json'
    return json.loads(path.read_text()).get(step, {}) if path.exists() else {}


def _trained(out_dir: Path) -> bool:
    return (out_dir / 'model.safetensors').exists()


def _train(
    cfg: RebuildConfig,
    stage: str,
    out_dir: Path,
    data: list[str],
    steps: int,
    init_from: str = '',
    **extra,
) -> str:
    from ea_nav_core.train.config import TrainConfig
    from ea_nav_core.train.loop import train

    model = out_dir / 'model.safetensors'
    if model.exists():
        return str(model)
    tc = TrainConfig(
        stage=stage,
        out_dir=str(out_dir),
        data=data,
        preset=cfg.preset,
        depth_grid=cfg.depth_grid if not init_from else 0,
        max_depth_m=cfg.max_depth_m if not init_from else 0.0,
        action_dim_weights=list(cfg.action_dim_weights),
        init_from=init_from,
        steps=steps,
        batch_size=cfg.batch_size,
        hindsight_prob=cfg.hindsight_prob,
        seed=cfg.seed,
        threads=cfg.threads,
        log_every=50,
        ckpt_every=250,
        resume=True,
        progress=cfg.progress,
        **extra,
    )
    train(tc)
    return str(model)


def _episodes(cfg: RebuildConfig, folder: Path, n: int, seed: int, heading_prob: float) -> None:
    from ea_nav_core.sim.episodes import generate_episodes

    generate_episodes(
        folder,
        n,
        kinds=KIND_MIX,
        categories=ROBOT_MIX,
        seed=seed,
        workers=cfg.workers,
        random_heading_prob=heading_prob,
        progress=cfg.progress,
    )


def parse_pairs(pairs: list[str]) -> tuple[tuple[str, str], ...]:
    """``dagger_pairs`` entries 'kind:robot' as (kind, robot) tuples; a ValueError names the
    entry that is not one (unknown kind or robot, no colon)."""
    from ea_nav_core.sim.catalogue import CATEGORIES, SCALED_ROBOT
    from ea_nav_core.sim.worlds import WORLD_KINDS

    out = []
    for entry in pairs:
        kind, sep, robot = entry.partition(':')
        if not sep or kind not in WORLD_KINDS or robot not in (*CATEGORIES, SCALED_ROBOT):
            raise ValueError(
                f'dagger_pairs entry {entry!r} is not kind:robot with kind in '
                f'{sorted(WORLD_KINDS)} and robot in {sorted((*CATEGORIES, SCALED_ROBOT))}'
            )
        out.append((kind, robot))
    return tuple(out)


def check_mix(kinds: list[str], robots: list[str]) -> None:
    """A ValueError naming ``dagger_kinds`` or ``dagger_robots`` and the entry that is not a
    world kind or a body category (or the list if it is empty), so that a typo fails before
    any work rather than at the first rollout that draws it, hours into a run."""
    from ea_nav_core.sim.catalogue import CATEGORIES, SCALED_ROBOT
    from ea_nav_core.sim.worlds import WORLD_KINDS

    for name, values, known in (
        ('dagger_kinds', kinds, tuple(WORLD_KINDS)),
        ('dagger_robots', robots, (*CATEGORIES, SCALED_ROBOT)),
    ):
        if not values:
            raise ValueError(f'{name} is empty; give at least one of {sorted(known)}')
        wrong = [v for v in values if v not in known]
        if wrong:
            raise ValueError(f'{name}: {wrong} not in {sorted(known)}')


def _default_tau(path: Path, why: str) -> tuple[float, str]:
    """Store the policy's default tau in ``path`` when the sweep cannot choose one."""
    from ea_nav_core.model.checkpoint import load_checkpoint, read_metadata, save_checkpoint
    from ea_nav_core.policy import CORRECTION_THRESHOLD_KEY, DEFAULT_CORRECTION_THRESHOLD

    criterion = f'default {DEFAULT_CORRECTION_THRESHOLD:g}: calibration impossible ({why})'
    print(f'[ea-nav rebuild] WARNING: tau = {criterion}')
    meta = {k: v for k, v in read_metadata(path).items() if k not in ('format', 'ea_nav_config')}
    meta[CORRECTION_THRESHOLD_KEY] = f'{DEFAULT_CORRECTION_THRESHOLD:g}'
    meta[CORRECTION_THRESHOLD_KEY + '_criterion'] = criterion
    save_checkpoint(load_checkpoint(path), path, meta)
    return DEFAULT_CORRECTION_THRESHOLD, criterion


def _scan_views(cfg: RebuildConfig, out: Path, pairs) -> str:
    """Step 2b: ``data/scan_views`` (``train.scan_views``), seeded 3000 + seed."""
    from ea_nav_core.train.scan_views import generate_scan_views

    folder = out / 'data' / 'scan_views'
    t0 = time.perf_counter()
    counts = generate_scan_views(
        folder,
        cfg.scan_views,
        tuple(cfg.dagger_kinds),
        tuple(cfg.dagger_robots),
        seed=3000 + cfg.seed,
        headings=cfg.scan_view_headings,
        weight=cfg.scan_view_weight,
        workers=cfg.workers,
        pairs=pairs,
        progress=cfg.progress,
    )
    _log(out, 'scan_views', {**counts, 'wall_s': time.perf_counter() - t0},
         did_work=counts['new_worlds'] > 0)  # fmt: skip
    return str(folder)


def rebuild(cfg: RebuildConfig) -> Path:
    """Run (or resume) every step; returns the final checkpoint's path."""
    from ea_nav_core.train.dagger import generate_dagger_round

    pairs = parse_pairs(cfg.dagger_pairs)  # a wrong entry fails here, before any work
    if not pairs and (cfg.dagger_rounds or cfg.scan_views):
        check_mix(cfg.dagger_kinds, cfg.dagger_robots)
    out = Path(cfg.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    (out / 'rebuild_config.json').write_text(json.dumps(asdict(cfg), indent=2) + '\n')
    expert = out / 'data' / 'expert'
    t0 = time.perf_counter()
    had = len(list(expert.glob(EPISODE_GLOB))) >= cfg.expert_episodes
    _episodes(cfg, expert, cfg.expert_episodes, 100 + cfg.seed, cfg.random_heading_prob)
    _log(out, 'data', {'episodes': cfg.expert_episodes, 'wall_s': time.perf_counter() - t0},
         did_work=not had)  # fmt: skip

    if cfg.init_checkpoint:
        if not Path(cfg.init_checkpoint).is_file():
            raise FileNotFoundError(f'init_checkpoint {cfg.init_checkpoint!r} does not exist')
        if not 1 <= cfg.first_round <= cfg.dagger_rounds:
            raise ValueError(
                f'first_round must be in 1..dagger_rounds ({cfg.dagger_rounds}) with '
                f'init_checkpoint, got {cfg.first_round}'
            )
        ckpt = cfg.init_checkpoint
    else:
        t0 = time.perf_counter()
        had = _trained(out / 'stage1')
        ckpt = _train(cfg, 'pretrain', out / 'stage1', [str(expert)], cfg.stage1_steps)
        _log(out, 'stage1', {'checkpoint': ckpt, 'wall_s': time.perf_counter() - t0},
             did_work=not had)  # fmt: skip

    for d in cfg.extra_data:
        if not any(Path(d).glob(EPISODE_GLOB)):
            raise FileNotFoundError(f'extra_data {d!r} holds no {EPISODE_GLOB}')
    data = [str(expert), *cfg.extra_data]
    if cfg.scan_views:
        data.append(_scan_views(cfg, out, pairs))
    for r in range(cfg.first_round if cfg.init_checkpoint else 1, cfg.dagger_rounds + 1):
        t0 = time.perf_counter()
        beta = cfg.dagger_beta0 / 2 ** (r - 1)
        round_dir = out / 'data' / f'dagger_{r}'
        counts = generate_dagger_round(
            ckpt,
            round_dir,
            cfg.dagger_episodes,
            tuple(cfg.dagger_kinds),
            tuple(cfg.dagger_robots),
            seed=1000 * r + cfg.seed,
            beta=beta,
            workers=cfg.workers,
            progress=cfg.progress,
            guard=cfg.dagger_guard,
            use_correction=cfg.dagger_correction,
            start_scan=cfg.dagger_scan,
            pairs=pairs,
        )
        data.append(str(round_dir))
        had = _trained(out / f'dagger_{r}') and counts['new'] == 0
        ckpt = _train(
            cfg,
            'pretrain',
            out / f'dagger_{r}',
            data,
            cfg.dagger_steps,
            init_from=ckpt,
            lr_max=cfg.dagger_lr_max,
            lr_min=cfg.dagger_lr_max / 10,
        )
        info = {'beta': beta, 'rollouts': counts, 'checkpoint': ckpt,
                'wall_s': time.perf_counter() - t0}  # fmt: skip
        if (
            counts['new'] == 0
        ):  # resumed after the rollouts: keep the counts of the run that did them
            info['rollouts'] = _logged(out, f'dagger_{r}').get('rollouts', counts)
        _log(out, f'dagger_{r}', info, did_work=not had)

    t0 = time.perf_counter()
    had = _trained(out / 'stage2')
    ckpt = _train(
        cfg,
        'finetune',
        out / 'stage2',
        data,
        cfg.stage2_steps,
        init_from=ckpt,
        exact_labels=True,
        label_stride=cfg.label_stride,
        distance_near_gain=cfg.distance_near_gain,
        feasible_clearance_m=cfg.feasible_clearance_m,
    )
    _log(out, 'stage2', {'checkpoint': ckpt, 'wall_s': time.perf_counter() - t0},
         did_work=not had)  # fmt: skip

    t0 = time.perf_counter()
    final = out / 'model.safetensors'
    if not final.exists():
        from ea_nav_core.evaluate.calibrate import calibrate_checkpoint

        val = out / 'data' / 'val'
        _episodes(cfg, val, cfg.val_episodes, 200 + cfg.seed, 0.0)
        # calibration writes tau into the copy's metadata; model.safetensors appears when done
        with atomic_path(final, keep_extension=True) as tmp:
            shutil.copyfile(ckpt, tmp)
            try:
                sweep = calibrate_checkpoint(
                    str(tmp), [str(val)], None, exclude_data=data,
                    report=str(out / 'calibration.md'),
                )  # fmt: skip
                tau, criterion = sweep.tau, sweep.criterion
            except ValueError as exc:  # e.g. no high-risk validation sample at toy sizes
                tau, criterion = _default_tau(tmp, str(exc))
        _log(out, 'calibrate', {'tau': tau, 'criterion': criterion,
                                'wall_s': time.perf_counter() - t0})  # fmt: skip
    return final
