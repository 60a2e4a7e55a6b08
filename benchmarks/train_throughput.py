"""Training throughput of both stages and DAgger labelling speed, beside the model's own forward.

    python benchmarks/train_throughput.py [--threads 1] [--batch 64] [--steps 12]

Prints, in one run on this machine (the CPU is named in the output):
- stage 1 (BC, encoders trained) and stage 2 (all three heads, encoders frozen): samples/s of a
  full optimiser step (forward, backward, Adam) at ``--batch``, with the batch built from
  simulator episodes (``TrainingSet``, as the training loop does) and with a prebuilt batch
  (the model alone);
- the transformer and heads alone on encoder features computed beforehand (what a stage 2 with
  cached frozen-encoder features would cost; the training loop does not cache them yet);
- DAgger: states/s of the expert's label (``sim.expert.expert_plan``: a plan from the state on
  the reusable ``PathPlanner`` field + a 16-step tracked rollout), of a whole DAgger tick
  (render + policy + label), and one ``Policy.step`` (batch 1) for scale;
- stage 2's labels from the simulator's exact geometry: frames/s when a data folder is labelled
  and when its cache is found again (``data.label_cache``: what a later run of the chain pays
  for a folder an earlier run labelled).
Episodes are generated into temporary folders (4 short expert episodes each); nothing is kept.
"""

from __future__ import annotations

import argparse
import platform
import tempfile
import time

import numpy as np
import torch


def _rate(fn, n: int, warmup: int = 2) -> float:
    """Calls per second of ``fn`` (median of ``n`` timed calls after ``warmup``)."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(n):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return 1.0 / float(np.median(times))


def _step_fn(model, opt, batch_fn, stage):
    def step():
        loss, _ = model(batch_fn(), stage=stage)
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()

    return step


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--threads', type=int, default=1)
    parser.add_argument('--batch', type=int, default=64)
    parser.add_argument('--steps', type=int, default=12)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    torch.manual_seed(0)

    from ea_nav_core.model import EANavConfig

    print(f'machine: {platform.processor() or platform.machine()}, torch {torch.__version__}, '
          f'{args.threads} thread(s), batch {args.batch}')  # fmt: skip
    cfg = EANavConfig.preset('tiny', depth_grid=8, action_dim_weights=(1.0, 1.0, 12.0))
    b, n = args.batch, args.steps
    stages = _stage_rates(cfg, _training_set(cfg), b, n)
    label_rate, policy_rate, render_rate = _dagger_rates(cfg, n)
    dagger_tick = 1.0 / (1.0 / label_rate + 1.0 / policy_rate + 1.0 / render_rate)
    built, reused = _label_rates(cfg)

    rows = [
        ('stage 1 step, batch built from episodes', stages['s1_data'] * b, 'samples/s'),
        ('stage 1 step, prebuilt batch (model alone)', stages['s1_model'] * b, 'samples/s'),
        ('batch building alone', stages['build'] * b, 'samples/s'),
        ('stage 2 step, encoders frozen, prebuilt batch', stages['s2_model'] * b, 'samples/s'),
        ('stage 2 transformer + heads on cached features', stages['s2_cached'] * b, 'samples/s'),
        ('DAgger expert label (plan + 16-step rollout)', label_rate, 'states/s'),
        ('render 64 x 64 RGB-D', render_rate, 'frames/s'),
        ('Policy.step batch 1 (forward, cached frames)', policy_rate, 'ticks/s'),
        ('DAgger tick (render + policy + label)', dagger_tick, 'states/s'),
        ('stage 2 exact labels, folder labelled', built, 'frames/s'),
        ('stage 2 exact labels, folder cache found', reused, 'frames/s'),
    ]
    for name, value, unit in rows:
        print(f'{name:<50s} {value:10.1f} {unit}')
    print(
        f'ratios: stage 2 cached / uncached {stages["s2_cached"] / stages["s2_model"]:.2f}x; '
        f'stage 1 with batch building / model alone '
        f'{stages["s1_data"] / stages["s1_model"]:.2f}x; '
        f'stage 2 labels cached / built {reused / built:.0f}x'
    )
    return 0


def _training_set(cfg):
    """A ``TrainingSet`` over 4 short expert episodes generated into a temporary folder."""
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.data.sim_dataset import load_sim_episodes
    from ea_nav_core.data.training_set import TrainingSet
    from ea_nav_core.sim.episodes import generate_episodes

    with tempfile.TemporaryDirectory() as tmp:
        generate_episodes(tmp, 4, kinds=('hard',), categories=('turtlebot4',), progress=False)
        records, _ = load_sim_episodes([tmp])
    return TrainingSet(records, model_timing(cfg, records[0].dt_s), hindsight_prob=0.3)


def _label_rates(cfg) -> tuple[float, float]:
    """Frames/s of stage 2's exact labels over 4 gap and curb episodes (label stride 4): built,
    then found in the folder's cache by a second call."""
    from ea_nav_core.data.risk_build import cached_risk_labels
    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.data.sim_dataset import load_sim_episodes
    from ea_nav_core.sim.episodes import generate_episodes
    from ea_nav_core.train.config import TrainConfig

    with tempfile.TemporaryDirectory() as tmp:
        data = f'{tmp}/episodes'
        generate_episodes(
            data, 4, kinds=('gap', 'curb'), categories=('turtlebot4',), progress=False
        )
        records, _ = load_sim_episodes([data])
        timing = model_timing(cfg, records[0].dt_s)
        tc = TrainConfig(data=[data], out_dir=f'{tmp}/run', stage='finetune', exact_labels=True,
                         label_stride=4, progress=False)  # fmt: skip
        rates = []
        for _ in range(2):
            t = time.perf_counter()
            labels = cached_risk_labels(tc, records, timing, cfg, verbose=False)
            rates.append(len(labels.frame_index()) / (time.perf_counter() - t))
    return rates[0], rates[1]


def _stage_rates(cfg, data, b: int, n: int) -> dict[str, float]:
    """Optimiser steps per second of both stages (and of batch building alone)."""
    from ea_nav_core.model import EANav

    fixed = data.batch(0, b, seed=0)
    model = EANav(cfg)
    opt = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], 1e-4)
    counter = iter(range(10**9))
    s1_data = _rate(_step_fn(model, opt, lambda: data.batch(next(counter), b, 0), 'pretrain'), n)
    s1_model = _rate(_step_fn(model, opt, lambda: fixed, 'pretrain'), n)
    build = _rate(lambda: data.batch(next(counter), b, 0), n)

    h = cfg.horizon
    fixed2 = dict(fixed)
    fixed2.update(
        dist=torch.rand(b, h),
        feasible=(torch.rand(b, 19) > 0.5).float(),
        dist_mask=torch.ones(b),
        corr_mask=torch.ones(b),
    )
    model.set_frozen(rgb=True, depth=True)
    opt2 = torch.optim.Adam([p for p in model.parameters() if p.requires_grad], 1e-4)
    s2_model = _rate(_step_fn(model, opt2, lambda: fixed2, 'finetune'), n)
    with torch.no_grad():
        feats = model.encode_frames(fixed['rgb'])
        depth_tok = model.encode_depth(fixed['depth'])

    def cached_step():
        out = model.forward_from_cache(feats, depth_tok, fixed['goal'], fixed['embodiment'])
        loss = out['waypoints'].square().mean() + out['distances'].square().mean()
        opt2.zero_grad(set_to_none=True)
        loss.backward()
        opt2.step()

    s2_cached = _rate(cached_step, n)
    return {
        's1_data': s1_data,
        's1_model': s1_model,
        'build': build,
        's2_model': s2_model,
        's2_cached': s2_cached,
    }


def _dagger_rates(cfg, n: int) -> tuple[float, float, float]:
    """(expert labels, ``Policy.step`` ticks, 64 x 64 renders) per second."""
    from ea_nav_core.embodiment import robot_profile
    from ea_nav_core.model import EANav
    from ea_nav_core.policy import Policy
    from ea_nav_core.sim.camera import CameraConfig
    from ea_nav_core.sim.expert import PathPlanner, expert_plan
    from ea_nav_core.sim.simulator import Simulator
    from ea_nav_core.sim.worlds import make_world

    prof = robot_profile('turtlebot4')
    world = make_world('hard', 11)
    planner = PathPlanner(world, prof.embodiment)
    path = planner.path_from(world.start[:2])
    states = [(p[0], p[1], 0.3) for p in path[:: max(1, len(path) // 40)]]
    it = iter(range(10**9))

    def label():
        s = states[next(it) % len(states)]
        expert_plan(planner, prof, s, 0.1, 0.0, 16, 0.1)

    label_rate = _rate(label, 3 * n)
    policy = Policy(EANav(cfg).eval())
    rgb = np.zeros((64, 64, 3), np.uint8)
    depth = np.full((64, 64), 3.0, np.float32)
    tick = iter(range(10**9))
    policy_rate = _rate(
        lambda: policy.step(rgb, depth, (3.0, 0.0), prof.embodiment, 0.1 * next(tick)), 3 * n
    )
    sim = Simulator(world, prof, CameraConfig(64, 64))
    render_rate = _rate(sim.render, 3 * n)
    return label_rate, policy_rate, render_rate


if __name__ == '__main__':
    raise SystemExit(main())
