"""Policy tick latency of both presets against a DINOv3-S/16 forward pass measured in the same run.

    python benchmarks/policy_latency.py [--threads 2] [--ticks 12] [--device cpu] [--presets paper]
        [--bf16]

Prints median / p90 ms per ``Policy.step`` (batch 1) with the frame cache, without it (all k
frames re-encoded), the paper preset's bare RGB + depth encoder passes, the bf16 path, the
fast path (``inference='fast'``: bf16 where native, else int8 linear layers on a CPU; RGB
encoded off the tick by ``submit_frame``; the tick
waits, untimed, until the frame is encoded, as a frame that arrived before the tick is) and
the fast path at the precisions it did not pick (fp32, and int8 on a CPU) and
their plan deviations from fp32, each also as a ratio to one fp32 forward pass of timm
``vit_small_patch16_dinov3`` at 224 x 224 (the yardstick). The yardstick runs before and after
the whole run and, for every tick case, between its timed ticks (about 12 times): a case's
ratios divide by the yardstick median measured among its own ticks, so that load from other
processes that comes and goes during the run hits both sides of the ratio alike. Two gate
cases: 'safe' (risk_threshold -1e9: no correction) and 'gate' (risk_threshold +1e9: the
correction head and the re-check run every tick). Weights are random (no pretrained files
here); latency does not depend on them, plan deviation does a little.
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np
import torch

from ea_nav_core.embodiment import Embodiment
from ea_nav_core.inference import (
    FAST_DISTANCE_TOL_M,
    FAST_WAYPOINT_TOL_M,
    fast_precision,
    native_bf16,
)
from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.policy import Policy

# Documented tolerance of the optimised (bf16) path, from this benchmark: largest waypoint
# difference to the fp32 plan over the run, metres, and largest distance-head difference.
BF16_WAYPOINT_TOL_M = 0.02
BF16_DISTANCE_TOL_M = 0.05
WITH_BF16 = False  # --bf16: the bf16 reference rows also where bf16 is emulated (seconds a tick)


def sync(device):
    if device.type == 'cuda':
        torch.cuda.synchronize()


def stats_ms(samples):
    a = np.asarray(samples) * 1e3
    return float(np.median(a)), float(np.percentile(a, 90))


class Yardstick:
    """One fp32 forward of timm ``vit_small_patch16_dinov3`` at 224 x 224, batch 1."""

    def __init__(self, device):
        import timm

        self.device = device
        self.vit = (
            timm.create_model(
                'vit_small_patch16_dinov3', pretrained=False, img_size=224, num_classes=0
            )
            .eval()
            .to(device)
        )
        self.x = torch.rand(1, 3, 224, 224, device=device)

    def once(self) -> float:
        """Seconds of one forward."""
        with torch.inference_mode():
            t = time.perf_counter()
            self.vit(self.x)
            sync(self.device)
            return time.perf_counter() - t

    def ms(self, reps=15) -> float:
        """Median ms over ``reps`` forwards after 3 warm-up ones."""
        return stats_ms([self.once() for _ in range(reps + 3)][3:])[0]


YARD: Yardstick | None = None  # set by main; run_ticks interleaves it with the ticks


def inputs(cfg, n, seed=0):
    rng = np.random.default_rng(seed)
    h, w = (cfg.image_size * 3) // 4, cfg.image_size  # the policy resizes: feed 4:3 frames
    out = []
    for _ in range(n):
        depth = rng.uniform(0.3, 6.0, (h, w)).astype(np.float32)
        depth[: h // 10] = np.nan
        out.append((rng.integers(0, 256, (h, w, 3), dtype=np.uint8), depth))
    return out


def run_ticks(policy, frames, risk_threshold, warmup=3, encode_times=None):
    """((median, p90, yardstick median) ms, plans). A yardstick forward runs before timed
    ticks spread over the case (about 12 of them). A fast-path policy gets each RGB frame
    through ``submit_frame`` first (its off-tick encoding lands in ``encode_times``, seconds)."""
    body = Embodiment.preset('turtlebot4')
    times, plans, yard = [], [], []
    policy.reset()
    stride = max(1, (len(frames) - warmup) // 12)  # about 12 yardstick forwards per case
    for i, (rgb, depth) in enumerate(frames):
        if YARD is not None and i >= warmup and (i - warmup) % stride == 0:
            yard.append(YARD.once())
        if policy.submit_frame(rgb, 0.2 * i):
            policy.wait_prefetched()
            if encode_times is not None and i >= warmup:
                encode_times.append(policy.prefetcher.last_encode_s)
        plan = policy.step(
            rgb,
            depth,
            [2.0, 0.3],
            body,
            0.2 * i,
            risk_threshold=risk_threshold,
            max_linear_speed=0.31,
            max_angular_speed=1.9,
        )
        if i >= warmup:
            times.append(plan.tick_s)
        plans.append(plan)
    y = stats_ms(yard)[0] if yard else float('nan')
    return (*stats_ms(times), y), plans


def encoder_passes_ms(model, cfg, device, reps):
    S = cfg.image_size
    rgb = torch.rand(1, 1, 3, S, S, device=device)
    depth = torch.rand(1, 1, S, S, device=device) * 5
    times = []
    with torch.inference_mode():
        for i in range(reps + 2):
            t = time.perf_counter()
            model.encode_frames(rgb)
            model.encode_depth(depth)
            sync(device)
            if i >= 2:
                times.append(time.perf_counter() - t)
    return stats_ms(times)[0]


def params_m(module):
    return sum(p.numel() for p in module.parameters()) / 1e6


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--ticks', type=int, default=12, help='timed ticks per case (paper preset)')
    ap.add_argument('--device', default='cpu')
    ap.add_argument('--presets', default='tiny,paper', help='comma-separated: tiny, paper')
    ap.add_argument('--bf16', action='store_true', help='bf16 rows without native bf16 (slow)')
    args = ap.parse_args()
    global WITH_BF16
    WITH_BF16 = args.bf16
    torch.set_num_threads(args.threads)
    device = torch.device(args.device)
    name = (
        torch.cuda.get_device_name(device)
        if device.type == 'cuda'
        else f'{platform.processor() or platform.machine()}, {args.threads} threads'
    )
    print(
        f'device: {name}; torch {torch.__version__}; batch 1; native bf16: '
        f'{"yes" if native_bf16(device) else "no"} (the fast path runs '
        f'{fast_precision(device, EANavConfig.preset("paper"))} weights here for the paper '
        'preset)'
    )
    global YARD
    YARD = Yardstick(device)
    y0 = YARD.ms()
    print(f'yardstick DINOv3-S/16 fp32 forward @224: {y0:.1f} ms (before)')
    rows = []
    for preset, ticks in (('tiny', 100), ('paper', args.ticks)):
        if preset in args.presets.split(','):
            rows += preset_rows(preset, ticks, device)
    y1 = YARD.ms()
    y = 0.5 * (y0 + y1)
    print(
        f'yardstick DINOv3-S/16 fp32 forward @224: {y1:.1f} ms (after), mean {y:.1f} ms; a '
        "case's ratios use the yardstick median measured between its own ticks ('yard ms'), "
        'rows without one the mean'
    )
    head = f'{"case":44} {"median ms":>10} {"p90 ms":>8} {"yard ms":>8} {"med/yard":>9}'
    print(f'{head} {"p90/yard":>9}')
    for label, med, p90, *own in rows:
        if label.endswith('encoder passes'):
            print(f'{label:44} {med:10.2f} {p90:8.2f}   (ratio to the encoder passes)')
            continue
        yc = own[0] if own and np.isfinite(own[0]) else y
        print(f'{label:44} {med:10.2f} {p90:8.2f} {yc:8.1f} {med / yc:9.2f} {p90 / yc:9.2f}')
    print(
        'targets: tiny < 10 ms; paper fp32 cache <= 1.3x its encoder passes; paper fast tick '
        'gate < 0.8x yardstick (p90 < 1.0x)'
    )


def preset_rows(preset: str, ticks: int, device) -> list[tuple]:
    """(label, median ms, p90 ms) of one preset's cases; the paper preset adds its encoder
    passes, the ratios to them and the bf16 fast path (printing its plan deviation)."""
    rows = []
    torch.manual_seed(0)
    cfg = EANavConfig.preset(preset)
    model = EANav(cfg).eval()
    frames = inputs(cfg, ticks + 3)
    if preset == 'paper':
        enc = model.input_encoder
        p_rgb, p_depth = params_m(enc.rgb_encoder), params_m(enc.depth_encoder)
        print(
            f'paper params: total {params_m(model):.2f} M, RGB encoder DINOv3-S '
            f'{p_rgb:.2f} M (frozen), depth encoder ConvNeXt-T {p_depth:.2f} M, '
            f'rest {params_m(model) - p_rgb - p_depth:.2f} M'
        )
        e = encoder_passes_ms(model.to(device), cfg, device, max(5, ticks // 3))
        rows.append(('paper  RGB+depth encoder passes fp32', e, e))
    else:
        print(f'tiny params: total {params_m(model):.3f} M')
    for cache in (True, False):
        policy = Policy(model, device=device, cache_frames=cache)
        for case, thr in (('safe', -1e9), ('gate', 1e9)):
            if not cache and case == 'gate':
                continue
            (med, p90, yc), plans = run_ticks(policy, frames, thr)
            label = f'{preset:6} fp32 {"cache" if cache else "no cache"} {case}'
            rows.append((label, med, p90, yc))
            if preset == 'paper' and cache:
                rows.append((f'{preset:6} fp32 {case} / encoder passes', med / e, p90 / e))
            if preset == 'paper' and cache and case == 'gate':
                ref_plans = plans
    if preset == 'paper':
        if native_bf16(device) or WITH_BF16:
            rows += bf16_rows(model, cfg, frames, ref_plans, device)
        else:
            print('bf16 reference rows left out: no native bf16 here (--bf16 runs them)')
        rows += fast_rows(model, cfg, frames, ref_plans, device)
        # the fast path at the precisions it did not pick, for comparison in the same run
        others = ('fp32', 'int8') if device.type == 'cpu' else ('fp32',)
        for precision in others:
            if precision != fast_precision(device, cfg):
                rows += fast_rows(model, cfg, frames, ref_plans, device, precision=precision)
    return rows


def deviation(ref_plans, plans) -> dict:
    """Largest raw waypoint / raw distance / final distance difference [m] and the share of
    ticks with the same correction decision (bin, stop or none)."""
    pairs = list(zip(ref_plans, plans, strict=True))
    return {
        'wp': max(np.abs(a.raw_waypoints - b.raw_waypoints).max() for a, b in pairs),
        'dist': max(np.abs(a.raw_distances - b.raw_distances).max() for a, b in pairs),
        'final': max(np.abs(a.distances - b.distances).max() for a, b in pairs),
        'same_bin': float(
            np.mean(
                [(a.correction_deg, a.stopped) == (b.correction_deg, b.stopped) for a, b in pairs]
            )
        ),
    }


def fast_rows(model, cfg, frames, ref_plans, device, precision=None) -> list[tuple]:
    """The fast path's rows (ticks, and the RGB encoding it moved off the tick) at
    ``precision`` (None: what the fast path picks on this device); prints its plan deviation
    from the fp32 ``ref_plans`` against ``ea_nav_core.inference``'s bounds."""
    rows = []
    copy_ = EANav(cfg).eval()
    copy_.load_state_dict(model.state_dict())  # same weights; the policy casts its own copy
    fast = Policy(copy_, device=device, inference='fast', precision=precision)
    encode_s = []
    for case, thr in (('safe', -1e9), ('gate', 1e9)):
        (med, p90, yc), plans = run_ticks(fast, frames, thr, encode_times=encode_s)
        rows.append((f'paper  fast ({fast.precision}) tick {case}', med, p90, yc))
    enc_med, enc_p90 = stats_ms(encode_s)
    rows.append((f'paper  fast ({fast.precision}) RGB encode off tick', enc_med, enc_p90, yc))
    fast.close()
    d = deviation(ref_plans, plans)
    ok = d['wp'] < FAST_WAYPOINT_TOL_M and max(d['dist'], d['final']) < FAST_DISTANCE_TOL_M
    print(
        f'fast ({fast.precision}) vs fp32 plan (gate case): max waypoint diff '
        f'{d["wp"] * 100:.2f} cm, max raw / '
        f'final distance diff {d["dist"] * 100:.2f} / {d["final"] * 100:.2f} cm, same '
        f'correction decision {d["same_bin"]:.0%} of ticks -> {"within" if ok else "OUTSIDE"} '
        f'bounds ({FAST_WAYPOINT_TOL_M * 100:.0f} cm / {FAST_DISTANCE_TOL_M * 100:.0f} cm)'
    )
    return rows


def bf16_rows(model, cfg, frames, ref_plans, device) -> list[tuple]:
    """The bf16 fast path's latency rows; prints its plan deviation from the fp32 ``ref_plans``
    (the 'gate' case) against the documented tolerance."""
    rows = []
    fast = Policy(EANav(cfg).eval(), device=device, precision='bf16')
    fast.model.load_state_dict(model.state_dict())  # same weights, cast on copy
    for case, thr in (('safe', -1e9), ('gate', 1e9)):
        (med, p90, yc), plans = run_ticks(fast, frames, thr)
        rows.append((f'paper  bf16 cache {case}', med, p90, yc))
    pairs = list(zip(ref_plans, plans, strict=True))
    wp = max(np.abs(a.raw_waypoints - b.raw_waypoints).max() for a, b in pairs)
    dist = max(np.abs(a.raw_distances - b.raw_distances).max() for a, b in pairs)
    same_bin = np.mean([a.correction_deg == b.correction_deg for a, b in pairs])
    verdict = 'within' if wp < BF16_WAYPOINT_TOL_M and dist < BF16_DISTANCE_TOL_M else 'OUTSIDE'
    print(
        f'bf16 vs fp32 plan: max waypoint diff {wp * 100:.2f} cm, max distance diff '
        f'{dist * 100:.2f} cm, same correction bin {same_bin:.0%} of ticks -> '
        f'{verdict} tolerance ({BF16_WAYPOINT_TOL_M * 100:.0f} cm / '
        f'{BF16_DISTANCE_TOL_M * 100:.0f} cm)'
    )
    return rows


if __name__ == '__main__':
    main()
