"""``ea-nav``: generate simulator episodes, train either stage, run the paper's experiments.

    ea-nav generate --out data/pretrain --episodes 300 --kinds easy hard indoor --seed 0
    ea-nav train --stage pretrain --data data/pretrain --out-dir runs/pretrain --steps 2000
    torchrun --nproc_per_node 2 -m ea_nav_core.cli train ...   # DDP, gloo on CPU
    ea-nav eval --checkpoint runs/finetune/model.safetensors --out reports

``ea-nav train`` has one flag per field of ``ea_nav_core.train.config.TrainConfig``
(``--out-dir``, ``--steps``, ``--no-augment``, ...); ``ea-nav eval`` one per field of
``ea_nav_core.evaluate.config.EvalConfig``.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import typing

__all__ = ['main', 'build_parser']


def _add_dataclass_flags(parser: argparse.ArgumentParser, cls) -> None:
    hints = typing.get_type_hints(cls)
    for f in dataclasses.fields(cls):
        flag = '--' + f.name.replace('_', '-')
        kind = hints[f.name]
        default = (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        )
        origin = typing.get_origin(kind)
        if kind is bool:
            parser.add_argument(
                flag, dest=f.name, action=argparse.BooleanOptionalAction, default=default
            )
        elif origin is list:
            (item,) = typing.get_args(kind)
            parser.add_argument(flag, dest=f.name, nargs='*', type=item, default=default)
        else:
            parser.add_argument(flag, dest=f.name, type=kind, default=default)


def _generate(args: argparse.Namespace) -> int:
    from ea_nav_core.sim.episodes import generate_episodes

    paths = generate_episodes(
        args.out,
        args.episodes,
        kinds=args.kinds,
        categories=args.categories,
        seed=args.seed,
        image_size=args.image_size,
        frame_every=args.frame_every,
        workers=args.workers,
        max_steps=args.max_steps,
        depth_noise_per_m=args.depth_noise,
        dropout=args.dropout,
    )
    print(f'[ea-nav generate] {len(paths)} episodes in {args.out}')
    return 0


def _train(args: argparse.Namespace) -> int:
    from ea_nav_core.train.config import TrainConfig
    from ea_nav_core.train.loop import train

    names = {f.name for f in dataclasses.fields(TrainConfig)}
    cfg = TrainConfig(**{k: v for k, v in vars(args).items() if k in names})
    summary = train(cfg)
    if summary.get('world_size', 1) == 1 or summary.get('rank', 0) == 0:
        print(
            f'[ea-nav train] {summary["stage"]}: {summary["steps_done"]}/'
            f'{summary["steps_total"]} steps in {summary["wall_s"]:.0f} s -> {cfg.out_dir}'
        )
    return 0


def _eval(args: argparse.Namespace) -> int:
    from ea_nav_core.evaluate.config import EvalConfig
    from ea_nav_core.evaluate.run import run_evaluation

    names = {f.name for f in dataclasses.fields(EvalConfig)}
    cfg = EvalConfig(**{k: v for k, v in vars(args).items() if k in names})
    written = run_evaluation(cfg)
    for path in written:
        print(path)
    return 0


def build_parser() -> argparse.ArgumentParser:
    from ea_nav_core.evaluate.config import EvalConfig
    from ea_nav_core.train.config import TrainConfig

    parser = argparse.ArgumentParser(prog='ea-nav', description=__doc__.split('\n')[0])
    sub = parser.add_subparsers(dest='command', required=True)

    gen = sub.add_parser('generate', help='simulator episodes for training (expert demos)')
    gen.add_argument('--out', required=True, help='directory for episode_NNNNN.npz files')
    gen.add_argument('--episodes', type=int, required=True, help='number of episodes')
    gen.add_argument(
        '--kinds', nargs='+', default=['easy', 'hard', 'indoor', 'gap', 'overhang', 'curb']
    )
    gen.add_argument(
        '--categories',
        nargs='+',
        default=None,
        help='embodiment categories (default: all of the catalogue)',
    )
    gen.add_argument('--seed', type=int, default=0)
    gen.add_argument('--image-size', type=int, default=64, help='square image side, px')
    gen.add_argument('--frame-every', type=int, default=1, help='record every k-th 0.1 s step')
    gen.add_argument('--workers', type=int, default=1, help='processes')
    gen.add_argument('--max-steps', type=int, default=600, help='control steps (0.1 s)')
    gen.add_argument(
        '--depth-noise', type=float, default=0.0, help='depth noise sigma = this * z^2 (m)'
    )
    gen.add_argument('--dropout', type=float, default=0.0, help='depth dropout probability')
    gen.set_defaults(func=_generate)

    tr = sub.add_parser('train', help='stage 1 (pretrain) or stage 2 (finetune)')
    _add_dataclass_flags(tr, TrainConfig)
    tr.set_defaults(func=_train)

    ev = sub.add_parser('eval', help="the paper's five experiments -> Markdown + PNG")
    _add_dataclass_flags(ev, EvalConfig)
    ev.set_defaults(func=_eval)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, FileNotFoundError) as err:
        print(f'ea-nav {args.command}: error: {err}', file=sys.stderr)
        return 2


if __name__ == '__main__':
    sys.exit(main())
