"""``ea-nav``: generate simulator episodes, train either stage, run the paper's experiments.

    ea-nav generate --out data/pretrain --episodes 300 --kinds easy hard indoor --seed 0
    ea-nav train --stage pretrain --data data/pretrain --out-dir runs/pretrain --steps 2000
    torchrun --nproc_per_node 2 -m ea_nav_core.cli train ...   # DDP, gloo on CPU
    ea-nav calibrate --checkpoint runs/finetune/model.safetensors --data data/val
    ea-nav eval --checkpoint runs/finetune/model.safetensors --out reports
    ea-nav rebuild --out-dir runs/rebuild   # the shipped checkpoint, end to end, resumable
    ea-nav average a.safetensors b.safetensors --out soup.safetensors   # weight mean
    ea-nav scan-choice reports/table5_embodiment_episodes.csv   # where the look-around faces
    ea-nav gate-roc --checkpoint a.safetensors b.safetensors   # the risk gate's separation
    ea-nav bag-info run.bag --bag-layout realsense_ros1   # what a bag offers for fine-tuning

``ea-nav train`` has one flag per field of ``ea_nav_core.train.config.TrainConfig``
(``--out-dir``, ``--steps``, ``--no-augment``, ...); ``ea-nav eval`` one per field of
``ea_nav_core.evaluate.config.EvalConfig``. ``ea-nav calibrate`` picks tau on validation
episodes and writes it into the checkpoint (``ea_nav_core.evaluate.calibrate``).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import re
import sys
import types
import typing
from pathlib import Path

__all__ = ['main', 'build_parser']


_FIELD_LINE = re.compile(r'([a-z_][a-z0-9_]*)\s*:[^#]*?(?:#\s*(.*))?$')


def field_comments(cls) -> dict[str, str]:
    """The comments the config class's source writes beside or above each field: the flags'
    help, so the config class stays the one place a knob is explained (empty without source)."""
    try:
        lines = inspect.getsource(cls).splitlines()[1:]
    except (OSError, TypeError):
        return {}
    out, pending = {}, []
    for line in lines:
        text = line.strip()
        if text.startswith('#'):
            pending.append(text.lstrip('#').strip())
            continue
        match = _FIELD_LINE.match(text) if not text.startswith(('def ', '@')) else None
        if match and match.group(1) in cls.__dataclass_fields__:
            said = ' '.join([*pending, match.group(2) or '']).strip()
            if said:
                out[match.group(1)] = said
        pending = []
    return out


def _add_dataclass_flags(parser: argparse.ArgumentParser, cls) -> None:
    hints = typing.get_type_hints(cls)
    comments = field_comments(cls)
    for f in dataclasses.fields(cls):
        flag = '--' + f.name.replace('_', '-')
        kind = hints[f.name]
        default = (
            f.default_factory() if f.default_factory is not dataclasses.MISSING else f.default
        )
        said = comments.get(f.name, '').replace('%', '%%')
        help_text = f'{said} [default: %(default)s]' if said else '[default: %(default)s]'
        origin = typing.get_origin(kind)
        if origin in (typing.Union, types.UnionType):  # X | None: a flag of type X
            (kind,) = [a for a in typing.get_args(kind) if a is not type(None)]
            origin = typing.get_origin(kind)
        if kind is bool:
            parser.add_argument(
                flag,
                dest=f.name,
                action=argparse.BooleanOptionalAction,
                default=default,
                help=help_text,
            )
        elif origin is list:
            (item,) = typing.get_args(kind)
            parser.add_argument(
                flag, dest=f.name, nargs='*', type=item, default=default, help=help_text
            )
        else:
            parser.add_argument(flag, dest=f.name, type=kind, default=default, help=help_text)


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
    if cfg.dry_run:
        return _print_bag_plans(cfg)
    summary = train(cfg)
    if summary.get('world_size', 1) == 1 or summary.get('rank', 0) == 0:
        print(
            f'[ea-nav train] {summary["stage"]}: {summary["steps_done"]}/'
            f'{summary["steps_total"]} steps in {summary["wall_s"]:.0f} s -> {cfg.out_dir}'
        )
    return 0


def _print_bag_plans(cfg) -> int:
    """The dry run: what each bag of ``cfg.bags`` offers; 2 when one cannot be used."""
    from ea_nav_core.data.bag_stream import plan_bag, sources_from_config

    if not cfg.bags:
        print('ea-nav: --dry-run looks at --bags; none given', file=sys.stderr)
        return 2
    bad = 0
    for source in sources_from_config(cfg):
        plan = plan_bag(source)
        print('\n'.join(plan.lines()))
        print(f'  body {source.embodiment}, camera mount {source.mount}')
        bad += bool(plan.problems) or plan.usable_frames < 2
    return 2 if bad else 0


def _bag_info(args: argparse.Namespace) -> int:
    from types import SimpleNamespace

    cfg = SimpleNamespace(bag_category='bag', **vars(args))
    return _print_bag_plans(cfg)


def _rebuild(args: argparse.Namespace) -> int:
    from ea_nav_core.train.rebuild import RebuildConfig, rebuild

    names = {f.name for f in dataclasses.fields(RebuildConfig)}
    final = rebuild(RebuildConfig(**{k: v for k, v in vars(args).items() if k in names}))
    print(f'[ea-nav rebuild] {final}')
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


def _compare(args: argparse.Namespace) -> int:
    from ea_nav_core.atomic_files import write_text_atomic
    from ea_nav_core.evaluate.compare import compare

    text, _ = compare(args.a, args.b, args.method, args.method_b)
    print(text)
    if args.out:
        out = Path(args.out)
        out.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(out, text)
        print(f'[ea-nav compare] wrote {out}')
    return 0


def _episode_rows(path: str, tool: str, needed, what: str) -> list[dict]:
    """The rows of an episode CSV of ``ea-nav eval``; exits naming the file or the missing
    columns (``what``: the file expected, for the message)."""
    import csv

    path = Path(path)
    if not path.is_file():
        raise SystemExit(f'[ea-nav {tool}] no such episode CSV: {path}')
    with path.open(newline='') as f:
        rows = list(csv.DictReader(f))
    missing = sorted(set(needed) - set(rows[0] if rows else ()))
    if missing:
        raise SystemExit(f'[ea-nav {tool}] {path} lacks the columns {missing} ({what})')
    return rows


def _print_and_write(text: str, out: str, tool: str) -> None:
    from ea_nav_core.atomic_files import write_text_atomic

    print(text)
    if out:
        write_text_atomic(Path(out), text + '\n')
        print(f'[ea-nav {tool}] wrote {out}')


def _route_view(args: argparse.Namespace) -> int:
    from ea_nav_core.evaluate.route_view import (
        DEFAULT_HFOV_DEG,
        route_view_markdown,
        route_view_summary,
    )

    rows = _episode_rows(
        args.csv,
        'route-view',
        ('method', 'world', 'seed', 'expected_route', 'route_match'),
        'expected table5_embodiment_episodes.csv from ea-nav eval',
    )
    hfov = DEFAULT_HFOV_DEG if args.hfov_deg is None else args.hfov_deg
    _print_and_write(
        route_view_markdown(route_view_summary(rows, hfov), hfov), args.out, 'route-view'
    )
    return 0


def _checkpoint_arg(checkpoint: str, tool: str) -> str:
    """``--checkpoint`` or the shipped one; exits naming the file when it does not exist."""
    from ea_nav_core.checkpoints import default_checkpoint_path

    checkpoint = checkpoint or str(default_checkpoint_path())
    if not Path(checkpoint).is_file():
        raise SystemExit(f'[ea-nav {tool}] no such checkpoint: {checkpoint}')
    return checkpoint


def _scan_choice(args: argparse.Namespace) -> int:
    from ea_nav_core.evaluate.scan_choice import scan_choice, scan_choice_markdown

    rows = _episode_rows(
        args.csv,
        'scan-choice',
        ('world', 'seed', 'robot', 'size', 'expected_route'),
        'expected table5_embodiment_episodes.csv from ea-nav eval',
    )
    checkpoint = _checkpoint_arg(args.checkpoint, 'scan-choice')
    choices = scan_choice(checkpoint, rows, args.headings, args.accept_score)
    title = f'Where the look-around faces at the start: {checkpoint}, {args.csv}'
    _print_and_write(scan_choice_markdown(choices, title), args.out, 'scan-choice')
    return 0


def _scan_views(args: argparse.Namespace) -> int:
    from ea_nav_core.train.scan_views import generate_scan_views

    counts = generate_scan_views(
        args.out, args.worlds, tuple(args.kinds), tuple(args.robots), seed=args.seed,
        headings=args.headings, weight=args.weight, image_size=args.image_size,
        workers=args.workers,
    )  # fmt: skip
    print(f'[ea-nav scan-views] {args.out}: {counts}')
    return 0


def _scan_fit(args: argparse.Namespace) -> int:
    from ea_nav_core.evaluate.scan_choice import score_fit

    checkpoint = _checkpoint_arg(args.checkpoint, 'scan-fit')
    try:
        fit = score_fit(checkpoint, args.views)
    except (FileNotFoundError, ValueError) as exc:
        raise SystemExit(f'[ea-nav scan-fit] {exc}') from exc
    text = (
        f'{checkpoint} on {fit["views"]} views of {fit["worlds"]} worlds '
        f'({args.views}): within-world correlation {fit["correlation"]:.3f}, '
        f'mean absolute error {fit["mae"]:.3f}, best heading within one step of the '
        f"expert's {100.0 * fit['best_within_one_step']:.1f} %"
    )
    _print_and_write(text, args.out, 'scan-fit')
    return 0


def _timeouts(args: argparse.Namespace) -> int:
    from ea_nav_core.evaluate.timeouts import (
        NEEDED_COLUMNS,
        budget_markdown,
        success_by_budget,
        timeouts_report,
    )

    rows = _episode_rows(
        args.csv,
        'timeouts',
        NEEDED_COLUMNS,
        'an *_episodes.csv of ea-nav eval; evaluations before 2026-12-24 did not write them',
    )
    if args.method:
        rows = [r for r in rows if r['method'] in args.method]
        if not rows:
            raise SystemExit(f'[ea-nav timeouts] {args.csv} has no rows of method {args.method}')
    text = timeouts_report(rows)
    if args.budget:
        text += (
            '\n\nSR % [Wilson 95 %] had each episode been allowed a multiple of its step limit '
            '(">=": the run stopped some episodes sooner; run it with a larger --max-steps):\n\n'
            + budget_markdown(success_by_budget(rows, args.budget))
        )
    _print_and_write(text, args.out, 'timeouts')
    return 0


def _gate_roc(args: argparse.Namespace) -> int:
    import time

    import torch

    from ea_nav_core.data.samples import model_timing
    from ea_nav_core.evaluate.config import EvalConfig
    from ea_nav_core.evaluate.gate_roc import gate_roc_markdown, gate_roc_rows
    from ea_nav_core.evaluate.offline import predict_test_set_shared
    from ea_nav_core.evaluate.run import held_out_records, table2_test_set, training_world_seeds
    from ea_nav_core.model.checkpoint import load_checkpoint
    from ea_nav_core.sim.simulator import CONTROL_DT_S

    torch.set_num_threads(args.threads)
    paths = [_checkpoint_arg(c, 'gate-roc') for c in args.checkpoint]
    models = [load_checkpoint(p) for p in paths]
    cfg = EvalConfig(
        out=args.work_dir, test_data=args.test_data, workers=args.workers, test_labels='exact'
    )
    t0 = time.perf_counter()
    records, _ = held_out_records(cfg, training_world_seeds(args.train_data))
    timing = model_timing(models[0].cfg, CONTROL_DT_S)
    for path, model in zip(paths[1:], models[1:], strict=True):
        if model_timing(model.cfg, CONTROL_DT_S) != timing:
            raise SystemExit(
                f'[ea-nav gate-roc] {path} reads frames at other times than {paths[0]} '
                '(frame_interval_s, horizon_dt_s): score it in a run of its own'
            )
    test = table2_test_set(cfg, records, timing)
    delta = models[0].cfg.risk_threshold_m
    results = {}
    for path, model in zip(paths, models, strict=True):
        pred, _ = predict_test_set_shared(model, records, timing, test)
        results[path] = gate_roc_rows(pred, test.dist, test.is_gt, delta, model.cfg.max_distance_m)
    text = (
        f"Spatial Perception's separation on Table 2's test set ({len(records)} held-out "
        f'episodes, {len(test)} samples, exact labels; high-risk: label minimum < {delta:g} m; '
        f'{time.perf_counter() - t0:.0f} s)\n\n' + gate_roc_markdown(results, delta)
    )
    _print_and_write(text, args.out, 'gate-roc')
    return 0


def _trace(args: argparse.Namespace) -> int:
    from ea_nav_core.atomic_files import write_text_atomic
    from ea_nav_core.embodiment import ROBOT_PROFILES
    from ea_nav_core.evaluate.trace import trace_csv, trace_episode, trace_table
    from ea_nav_core.sim.catalogue import BODY_SCALE_FACTORS
    from ea_nav_core.sim.worlds import WORLD_KINDS

    checkpoint = _checkpoint_arg(args.checkpoint, 'trace')
    if args.kind not in WORLD_KINDS:
        raise SystemExit(f'[ea-nav trace] --kind {args.kind!r}: choose one of {list(WORLD_KINDS)}')
    if args.robot not in ROBOT_PROFILES:
        raise SystemExit(
            f'[ea-nav trace] --robot {args.robot!r}: choose one of {sorted(ROBOT_PROFILES)}'
        )
    if args.size and args.size not in BODY_SCALE_FACTORS:
        raise SystemExit(
            f'[ea-nav trace] --size {args.size!r}: choose one of {list(BODY_SCALE_FACTORS)} '
            "or '' (the robot's own body)"
        )
    if args.speed_lookahead_steps < 0 or args.max_steps < 0 or args.every < 1:
        raise SystemExit(
            '[ea-nav trace] --speed-lookahead-steps and --max-steps must be >= 0, --every >= 1'
        )
    result = trace_episode(
        checkpoint,
        args.kind,
        args.seed,
        args.robot,
        args.size,
        speed_lookahead_steps=args.speed_lookahead_steps,
        max_steps=args.max_steps,
    )
    print(trace_table(result, args.every))
    if args.out:
        write_text_atomic(Path(args.out), trace_csv(result.rows))
        print(f'[ea-nav trace] wrote {args.out} ({len(result.rows)} ticks)')
    return 0


def _average(args: argparse.Namespace) -> int:
    from ea_nav_core.model.averaging import average_checkpoints

    meta = average_checkpoints(args.checkpoints, args.out, args.weights)
    print(
        f'[ea-nav average] {len(args.checkpoints)} checkpoints, weights '
        f'{meta["averaged_weights"]} -> {args.out} (tau {meta.get("correction_threshold", "?")} '
        'from the first: run ea-nav calibrate on it to choose its own)'
    )
    return 0


def _calibrate(args: argparse.Namespace) -> int:
    import torch

    from ea_nav_core.evaluate.calibrate import calibrate_checkpoint

    torch.set_num_threads(args.threads)
    sweep = calibrate_checkpoint(
        args.checkpoint,
        args.data,
        args.out,
        exclude_data=args.train_data,
        frame_stride=args.frame_stride,
        risk_threshold=args.risk_threshold,
        max_mda_deg=args.max_mda_deg,
        seed=args.seed,
        report=args.report,
        closed_loop_episodes=args.closed_loop_episodes,
        closed_loop_kinds=tuple(args.closed_loop_kinds),
        labels=args.labels,
    )
    best = next(r for r in sweep.rows if r['tau'] == sweep.tau)
    print(
        f'[ea-nav calibrate] tau = {sweep.tau:g} ({sweep.criterion}): CSR '
        f'{100 * best["CSR"]:.1f} %, MDA {best["MDA"]:.1f} deg on {sweep.n_samples} high-risk '
        f'samples -> {args.out or args.checkpoint}'
    )
    return 0


def build_parser() -> argparse.ArgumentParser:
    from ea_nav_core.control import DEFAULT_RISK_THRESHOLD_M
    from ea_nav_core.evaluate.config import EvalConfig
    from ea_nav_core.heading_scan import DEFAULT_SCAN_ACCEPT_SCORE
    from ea_nav_core.train.config import TrainConfig
    from ea_nav_core.train.rebuild import RebuildConfig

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

    info = sub.add_parser(
        'bag-info', help='what each bag offers for fine-tuning (the dry run of train --bags)'
    )
    info.add_argument('bags', nargs='+', help='bags: ROS 1 .bag, rosbag2 dir, .mcap, .db3')
    info.add_argument('--bag-topic', nargs='*', default=[], help='ROLE=TOPIC entries')
    info.add_argument('--bag-topics-yaml', default='', help='YAML "topics: {role: topic}"')
    info.add_argument('--bag-layout', default='', help='public layout (bagtools.layouts)')
    info.add_argument('--bag-embodiment', nargs='*', default=[], help='preset or L,W,H,P_max')
    info.add_argument('--bag-mount', nargs='*', default=[], help="'tf' or H,PITCH_DEG[,FWD]")
    info.add_argument('--bag-intrinsics', default='', help='fx,fy,cx,cy when no camera info')
    info.set_defaults(func=_bag_info)

    rb = sub.add_parser(
        'rebuild', help='the shipped checkpoint end to end: data, stage 1, DAgger, stage 2, tau'
    )
    _add_dataclass_flags(rb, RebuildConfig)
    rb.set_defaults(func=_rebuild)

    ev = sub.add_parser('eval', help="the paper's five experiments -> Markdown + PNG")
    _add_dataclass_flags(ev, EvalConfig)
    ev.set_defaults(func=_eval)

    cmp = sub.add_parser(
        'compare', help='two evaluations paired by world: differences with 95 %% intervals'
    )
    cmp.add_argument('a', help='ea-nav eval --out directory A (e.g. the candidate)')
    cmp.add_argument('b', help='ea-nav eval --out directory B (e.g. the shipped model)')
    cmp.add_argument('--method', default='ours_corr', help='method of A (Table 4 / 5 rows)')
    cmp.add_argument('--method-b', default=None, help='method of B (default: --method)')
    cmp.add_argument('--out', default='', help='also write the Markdown report here')
    cmp.set_defaults(func=_compare)

    rv = sub.add_parser(
        'route-view', help="Table 5's route match split by the route being in view at the start"
    )
    rv.add_argument('csv', help='table5_embodiment_episodes.csv of an ea-nav eval')
    rv.add_argument(
        '--hfov-deg', type=float, default=None, help="camera's horizontal FOV [default: the sim's]"
    )
    rv.add_argument('--out', default='', help='also write the Markdown table here')
    rv.set_defaults(func=_route_view)

    sc = sub.add_parser(
        'scan-choice',
        help='where the look-around would face at each Table 5 start (no driving; ~6 min)',
    )
    sc.add_argument('csv', help='table5_embodiment_episodes.csv of an ea-nav eval (its worlds)')
    sc.add_argument('--checkpoint', default='', help='policy [default: the shipped checkpoint]')
    sc.add_argument('--headings', type=int, default=24, help='headings scored per start')
    sc.add_argument(
        '--accept-score', type=float, default=DEFAULT_SCAN_ACCEPT_SCORE,
        help='a start heading scoring this is kept [default: the node\'s]',
    )  # fmt: skip
    sc.add_argument('--out', default='', help='also write the Markdown table here')
    sc.set_defaults(func=_scan_choice)

    sv = sub.add_parser(
        'scan-views', help='still views of world starts labelled by the expert (train.scan_views)'
    )
    sv.add_argument('--out', required=True, help='directory for episode_IIIII_JJ.npz files')
    sv.add_argument('--worlds', type=int, required=True, help='world starts')
    sv.add_argument('--kinds', nargs='+', default=['gap', 'overhang', 'curb'])
    sv.add_argument('--robots', nargs='+', default=['turtlebot4', 'go2', 'scaled_robot'])
    sv.add_argument('--seed', type=int, default=0)
    sv.add_argument('--headings', type=int, default=12, help='views per world')
    sv.add_argument('--weight', type=int, default=1, help='training samples per view')
    sv.add_argument('--image-size', type=int, default=64, help='square image side, px')
    sv.add_argument('--workers', type=int, default=2, help='processes')
    sv.set_defaults(func=_scan_views)

    sf = sub.add_parser(
        'scan-fit', help="how a policy's look-around score follows the expert's on still views"
    )
    sf.add_argument('views', help='a folder of ea-nav scan-views')
    sf.add_argument('--checkpoint', default='', help='policy [default: the shipped checkpoint]')
    sf.add_argument('--out', default='', help='also write the line here')
    sf.set_defaults(func=_scan_fit)

    to = sub.add_parser('timeouts', help='why the episodes of an evaluation timed out, per cell')
    to.add_argument('csv', help='table4_navigation_episodes.csv (or table5_...) of an ea-nav eval')
    to.add_argument('--method', nargs='+', default=None, help='only these methods')
    to.add_argument(
        '--budget',
        nargs='+',
        type=float,
        default=None,
        help='also the SR at these multiples of the step limit (from a run with a larger '
        '--max-steps), e.g. 1 1.5 2',
    )
    to.add_argument('--out', default='', help='also write the Markdown table here')
    to.set_defaults(func=_timeouts)

    tr = sub.add_parser(
        'trace', help="one closed-loop episode of the node's method, tick by tick (state, plan)"
    )
    tr.add_argument('--checkpoint', default='', help='[default: the shipped one]')
    tr.add_argument('--kind', required=True, help='world kind (gap, overhang, curb, hard, ...)')
    tr.add_argument('--seed', type=int, required=True, help='world seed')
    tr.add_argument('--robot', default='turtlebot4', help='[default: turtlebot4]')
    tr.add_argument('--size', default='', help="Body, Body+ or Body++ [default: '', its own]")
    tr.add_argument(
        '--speed-lookahead-steps', type=int, default=0, help='the node parameter [default: 0]'
    )
    tr.add_argument('--max-steps', type=int, default=0, help='0: the evaluation step limit')
    tr.add_argument('--every', type=int, default=10, help='print every n-th tick [default: 10]')
    tr.add_argument('--out', default='', help='also write every tick as CSV here')
    tr.set_defaults(func=_trace)

    gr = sub.add_parser(
        'gate-roc',
        help="Spatial Perception's separation of risky from safe trajectories (AUC, TPR at a "
        'FAR), apart from its threshold',
    )
    gr.add_argument('--checkpoint', nargs='+', default=[''], help='[default: the shipped one]')
    gr.add_argument('--train-data', nargs='*', default=[], help='training dirs: worlds dropped')
    gr.add_argument(
        '--test-data', default='', help="held-out episodes [default: made as ea-nav eval's]"
    )
    gr.add_argument('--work-dir', default='runs/gate_roc', help='where the test set is made')
    gr.add_argument('--workers', type=int, default=2)
    gr.add_argument('--threads', type=int, default=1)
    gr.add_argument('--out', default='', help='also write the Markdown here')
    gr.set_defaults(func=_gate_roc)

    avg = sub.add_parser(
        'average', help='the weighted mean of checkpoints fine-tuned from one start (a soup)'
    )
    avg.add_argument('checkpoints', nargs='+', help='.safetensors files, one architecture')
    avg.add_argument('--out', required=True, help='.safetensors to write')
    avg.add_argument(
        '--weights', nargs='+', type=float, default=None, help='one per checkpoint (default 1)'
    )
    avg.set_defaults(func=_average)

    cal = sub.add_parser('calibrate', help='choose tau on validation episodes, store it')
    cal.add_argument('--checkpoint', required=True, help='.safetensors to calibrate')
    cal.add_argument('--data', nargs='+', required=True, help='validation episode dirs')
    cal.add_argument('--out', default=None, help='checkpoint to write (default: in place)')
    cal.add_argument(
        '--train-data', nargs='*', default=[], help='training dirs: their worlds are dropped'
    )
    cal.add_argument('--frame-stride', type=int, default=3, help='every n-th frame')
    cal.add_argument(
        '--risk-threshold', type=float, default=DEFAULT_RISK_THRESHOLD_M, help='high-risk, m'
    )
    cal.add_argument('--max-mda-deg', type=float, default=15.0, help='MDA bound, deg')
    cal.add_argument('--seed', type=int, default=0)
    cal.add_argument('--report', default=None, help='Markdown file for the sweep table')
    cal.add_argument(
        '--closed-loop-episodes',
        type=int,
        default=0,
        help='validation worlds per kind for the closed-loop choice (0: offline criterion)',
    )
    cal.add_argument('--closed-loop-kinds', nargs='+', default=['hard', 'indoor'])
    cal.add_argument(
        '--labels',
        choices=('auto', 'exact', 'depth'),
        default='auto',
        help="feasible-bin labels: the simulator's boxes (exact), the depth labeller, or auto "
        '(exact when every episode has its obstacles)',
    )
    cal.add_argument('--threads', type=int, default=1, help='torch intra-op threads')
    cal.set_defaults(func=_calibrate)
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
