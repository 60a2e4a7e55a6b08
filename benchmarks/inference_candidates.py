"""Candidate speed-ups of the paper preset's inference parts, against the yardstick, one run.

    python benchmarks/inference_candidates.py [--threads 2] [--rounds 8] [--onnx] [--compile]
        [--bf16]

Times each part of a paper-preset tick (batch 1, random weights) under each candidate:
RGB encoder per frame (DINOv3-S), depth encoder (ConvNeXt-T) and the transformer heads with
the correction gate (input encoder transformer, action head, Spatial Perception, Risk-Aware
Correction, the re-check), as fp32, bf16 weights, fp32 weights under bf16 autocast,
channels-last convolutions, int8 dynamic quantisation of every ``nn.Linear`` (heads, and the
depth encoder, whose ConvNeXt blocks do most of their work in ``nn.Linear`` MLPs), ONNX
Runtime for the depth encoder and the heads, fp32 and with its own dynamic int8
quantisation (``--onnx``, needs ``onnxruntime``, ``onnx`` and ``onnxscript``, not in the
requirements) and ``torch.compile`` of the bf16 heads (``--compile``, warm-up time printed).
Candidates and the yardstick (one fp32 forward of timm ``vit_small_patch16_dinov3`` at 224)
run interleaved, round by round, so that load from other processes hits all of them alike;
median and min per candidate, ratios to the yardstick's median and min. The largest output
difference to fp32 of each candidate is printed too. Prints only; asserts nothing.

The bf16 candidates run only where the CPU multiplies bf16 natively
(``ea_nav_core.inference.native_bf16``) or with ``--bf16``: emulated, each takes seconds.
"""

from __future__ import annotations

import argparse
import copy
import os
import platform
import tempfile
import time

import numpy as np
import torch

from ea_nav_core.inference import native_bf16, prepare_model
from ea_nav_core.model import EANav, EANavConfig


def heads(model, feats, depth_tokens, goal, body):
    """A gate-on tick without the encoders: context, plan, distances, correction, re-check."""
    out = model.forward_from_cache(feats, depth_tokens, goal, body)
    logits = model.predict_feasibility_logits(out['context'], out['z_dist'], out['waypoints'])
    dist, _ = model.predict_distances(out['context'], out['waypoints'], body)
    return torch.cat([out['waypoints'].flatten(), logits.flatten(), dist.flatten()]).float()


def bf16_copy(model, channels_last=False):
    m = copy.deepcopy(model).to(torch.bfloat16)
    m.normaliser.float()
    if channels_last:
        m.input_encoder.depth_encoder.to(memory_format=torch.channels_last)
    return m


def autocast(fn):
    def run():
        with torch.autocast('cpu', dtype=torch.bfloat16):
            return fn()

    return run


def onnx_candidates(model, depth, head_inputs, threads):
    """({label: run}, export seconds) of the depth encoder and the heads with the gate under
    ONNX Runtime, fp32 and with ONNX Runtime's dynamic int8 quantisation of the matrix
    multiplies (u8 weights; s8 was slower and further off on the AVX2 EPYC), or None without
    onnxruntime."""
    try:
        import onnx
        import onnxruntime as ort
        from onnxruntime.quantization import QuantType, quantize_dynamic
    except ImportError:
        print('onnxruntime / onnx not importable: ONNX candidates skipped')
        return None

    class Depth(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.model = model

        def forward(self, x):
            return self.model.encode_depth(x)

    class Heads(torch.nn.Module):
        def __init__(self):
            super().__init__()
            self.model = model

        def forward(self, feats, tokens, goal, body):
            return heads(self.model, feats, tokens, goal, body)

    folder = tempfile.mkdtemp()
    t0 = time.perf_counter()
    runs = {}
    for name, net, inputs in (
        ('depth', Depth(), (depth,)),
        ('heads+gate', Heads(), head_inputs),
    ):
        path = os.path.join(folder, f'{name}.onnx')
        torch.onnx.export(net.eval(), inputs, path, dynamo=True)
        graph = onnx.load(path)
        del graph.graph.value_info[:]  # the exporter's shapes trip the quantiser's re-inference
        onnx.save(graph, path)
        quantize_dynamic(path, path + '.int8', weight_type=QuantType.QUInt8)
        quantize_dynamic(
            path, path + '.mm8', weight_type=QuantType.QUInt8, op_types_to_quantize=['MatMul']
        )
        files = (('fp32', path), ('int8 dynamic', path + '.int8'), ('int8 MatMul', path + '.mm8'))
        for label, file in files:
            options = ort.SessionOptions()
            options.intra_op_num_threads = threads
            # no busy-waiting worker threads after a run: they would slow the candidates after
            options.add_session_config_entry('session.intra_op.allow_spinning', '0')
            session = ort.InferenceSession(file, options, providers=['CPUExecutionProvider'])
            feed = {i.name: x.numpy() for i, x in zip(session.get_inputs(), inputs, strict=True)}
            runs[f'{name} onnxruntime {label}'] = lambda s=session, f=feed: torch.from_numpy(
                s.run(None, f)[0]
            )
    return runs, time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--threads', type=int, default=2)
    ap.add_argument('--rounds', type=int, default=8)
    ap.add_argument('--onnx', action='store_true')
    ap.add_argument('--compile', action='store_true')
    ap.add_argument('--bf16', action='store_true', help='bf16 candidates without native bf16')
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    print(
        f'{platform.processor() or platform.machine()}, {args.threads} threads, torch '
        f'{torch.__version__}, load average {os.getloadavg()[0]:.2f}; batch 1; '
        f'native bf16: {"yes" if native_bf16("cpu") else "no"}'
    )
    with_bf16 = args.bf16 or native_bf16('cpu')
    import timm

    torch.manual_seed(0)
    model = EANav(EANavConfig.preset('paper')).eval()
    vit = timm.create_model(
        'vit_small_patch16_dinov3', pretrained=False, img_size=224, num_classes=0
    ).eval()
    g = torch.Generator().manual_seed(0)
    rgb = torch.rand(1, 1, 3, 224, 224, generator=g)
    depth = torch.rand(1, 1, 224, 224, generator=g) * 5
    goal, body = torch.tensor([[2.0, 0.3]]), torch.tensor([[0.34, 0.34, 0.35, 0.015]])
    x = torch.rand(1, 3, 224, 224, generator=g)
    notes = []
    with torch.inference_mode():
        feats = model.encode_frames(rgb.expand(1, 4, 3, 224, 224).contiguous())
        tokens = model.encode_depth(depth)
        bf = bf16_copy(model)
        bf_cl = bf16_copy(model, channels_last=True)
        cl = copy.deepcopy(model)
        cl.input_encoder.depth_encoder.to(memory_format=torch.channels_last)
        q8 = prepare_model(copy.deepcopy(model), 'int8')  # what the fast path ships
        q8_cl = copy.deepcopy(q8)
        q8_cl.input_encoder.depth_encoder.to(memory_format=torch.channels_last)
        cands = {
            'yardstick fp32': lambda: vit(x),
            'rgb/frame fp32': lambda: model.encode_frames(rgb),
            'rgb/frame bf16 weights': lambda: bf.encode_frames(rgb),
            'rgb/frame autocast bf16': autocast(lambda: model.encode_frames(rgb)),
            'depth fp32': lambda: model.encode_depth(depth),
            'depth fp32 channels-last': lambda: cl.encode_depth(depth),
            'depth bf16 weights': lambda: bf.encode_depth(depth),
            'depth bf16 weights channels-last': lambda: bf_cl.encode_depth(depth),
            'depth autocast bf16': autocast(lambda: model.encode_depth(depth)),
            'depth autocast bf16 channels-last': autocast(lambda: cl.encode_depth(depth)),
            'heads+gate fp32': lambda: heads(model, feats, tokens, goal, body),
            'heads+gate bf16 weights': lambda: heads(bf, feats, tokens, goal, body),
            'heads+gate autocast bf16': autocast(lambda: heads(model, feats, tokens, goal, body)),
            'heads+gate int8 dynamic': lambda: heads(q8, feats, tokens, goal, body),
            'depth int8 dynamic': lambda: q8.encode_depth(depth),
            'depth int8 dynamic channels-last': lambda: q8_cl.encode_depth(depth),
        }
        if not with_bf16:
            cands = {k: v for k, v in cands.items() if 'bf16' not in k}
            notes.append('bf16 candidates left out: no native bf16 here (--bf16 runs them)')
        if args.onnx:
            made = onnx_candidates(model, depth, (feats, tokens, goal, body), args.threads)
            if made is not None:
                cands.update(made[0])
                notes.append(f'ONNX export and quantisation: {made[1]:.1f} s')
        if args.compile:
            compiled = torch.compile(lambda f, d: heads(bf, f, d, goal, body))
            t0 = time.perf_counter()
            compiled(feats, tokens)
            notes.append(
                f'torch.compile warm-up of the bf16 heads: {time.perf_counter() - t0:.1f} s'
            )
            cands['heads+gate bf16 torch.compile'] = lambda: compiled(feats, tokens)
        refs = {'rgb': model.encode_frames(rgb), 'dep': tokens, 'hea': cands['heads+gate fp32']()}
        diffs = {}
        for label, fn in cands.items():
            out = fn()
            ref = refs.get(label[:3])
            if ref is not None:
                diffs[label] = float((out.float() - ref.float()).abs().max())
            fn()
        times = {label: [] for label in cands}
        for _ in range(args.rounds):
            for label, fn in cands.items():
                t0 = time.perf_counter()
                fn()
                times[label].append(time.perf_counter() - t0)
    y_med = float(np.median(times['yardstick fp32'])) * 1e3
    y_min = float(np.min(times['yardstick fp32'])) * 1e3
    for line in notes:
        print(line)
    print(
        f'{"candidate":36} {"median ms":>9} {"min ms":>8} {"med/yard":>8} {"min/yard":>8} maxdiff'
    )
    for label, t in times.items():
        med, low = float(np.median(t)) * 1e3, float(np.min(t)) * 1e3
        diff = f'{diffs[label]:.3g}' if label in diffs else ''
        print(f'{label:36} {med:9.1f} {low:8.1f} {med / y_med:8.2f} {low / y_min:8.2f} {diff}')
    print(f'load average after {os.getloadavg()[0]:.2f} (other processes share these cores)')


if __name__ == '__main__':
    main()
