"""The policy's inference paths and the background RGB encoder of the fast one (no rclpy).

``Policy(model, inference=...)``:

- ``'reference'`` (default): the model as given (fp32 unless ``precision`` says otherwise);
  each tick encodes its own RGB frame (once, then it is cached) and the depth frame. The slow
  path every other path is measured against.
- ``'fast'``: the device's fastest measured precision (``fast_precision``): bfloat16 weights
  where the hardware multiplies bf16 natively (AMX / AVX-512-BF16 CPUs, tensor cores on CUDA;
  normalisation and kinematics stay float32), on other CPUs int8 dynamically quantised linear
  layers in the depth encoder and the transformer heads (``quantize_linear_int8``; the RGB
  encoder, convolutions and attention products stay fp32), fp32 on other devices; the depth
  encoder's weights in channels-last layout (ConvNeXt's per-block NCHW <-> NHWC permutes then
  need no copies); and RGB frames encoded **off the control tick**:
  ``Policy.submit_frame(rgb, stamp_s)`` (the node calls it for every decoded RGB frame) hands
  the frame to one background thread, which encodes the newest submitted frame and keeps it in
  the policy's feature cache. The tick then runs the depth encoder and the transformer heads
  only (bf16 autocast, ONNX Runtime and ``torch.compile`` were measured and not taken, and
  int8 where bf16 is native: ``benchmarks/inference_candidates.py``).
  Rules (``FramePrefetcher``):

  * only the newest pending frame is kept; a frame less than ``prefetch_interval_s`` after the
    newest cached one is skipped (default ``DEFAULT_PREFETCH_INTERVAL_S`` = 0.09 s: about one
    encoding per 10 Hz tick, every third frame of a 30 Hz camera, every frame at 10 Hz; at
    0.05 s the thread encoded every other 30 Hz frame and took a whole core on this 2-core
    machine);
  * the tick uses its own frame's encoding when it is cached (waiting for it while the thread
    encodes it); otherwise the newest frame the thread encoded, when it is older than the tick's
    stamp by less than ``max_rgb_lag_s`` (default half a history interval, the tolerance every
    other history slot already has; ``Plan.rgb_lag_s`` says by how much); otherwise the tick
    encodes the frame itself as the reference path does. A policy that is never given frames
    through ``submit_frame`` therefore behaves like a reference policy at the fast path's
    precision.

Deviation from the reference on the same weights and frames is measured by
``benchmarks/policy_latency.py`` and bounded in ``tests/test_inference.py``
(``FAST_WAYPOINT_TOL_M``, ``FAST_DISTANCE_TOL_M``).
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import torch

__all__ = [
    'DEFAULT_PREFETCH_INTERVAL_S',
    'FAST_DISTANCE_TOL_M',
    'FAST_WAYPOINT_TOL_M',
    'INFERENCE_MODES',
    'FramePrefetcher',
    'fast_precision',
    'native_bf16',
    'prepare_model',
    'quantize_linear_int8',
]

INFERENCE_MODES = ('reference', 'fast')
DEFAULT_PREFETCH_INTERVAL_S = 0.09  # s, smallest stamp spacing of frames encoded off the tick
PREFETCH_WAIT_S = 2.0  # s, longest wait of a tick for the encoding of its own frame
# Bounds of the fast path's plan deviation from the fp32 reference (same weights, same frames):
# largest raw waypoint difference [m] and largest predicted distance difference [m].
FAST_WAYPOINT_TOL_M = 0.02
FAST_DISTANCE_TOL_M = 0.05


def native_bf16(device: str | torch.device = 'cpu') -> bool:
    """Whether ``device`` multiplies bfloat16 in hardware, so bf16 weights make it faster.

    CUDA: ``torch.cuda.is_bf16_supported()``. CPU: AVX-512-BF16 or AMX-BF16 tiles (x86; what
    ``torch.cpu`` reports). Without them PyTorch emulates bf16 by converting every operand: on
    an AMD EPYC (Zen 3, AVX2 only) the paper preset's bf16 tick measured 17x the fp32
    yardstick against 3.1x for fp32 (``benchmarks/policy_latency.py``, 2026-12-23). Other CPUs
    (e.g. ARM) count as without: fp32 is the safe choice there until measured.
    """
    device = torch.device(device)
    if device.type == 'cuda':
        return bool(torch.cuda.is_available() and torch.cuda.is_bf16_supported())
    if device.type != 'cpu':
        return False
    checks = ('_is_avx512_bf16_supported', '_is_amx_tile_supported')
    return any(bool(getattr(torch.cpu, name, lambda: False)()) for name in checks)


def fast_precision(device: str | torch.device = 'cpu', cfg=None) -> str:
    """The fast path's weight precision on ``device`` for a model of config ``cfg``: 'bf16'
    where it is native; on other CPUs 'int8' for the paper's ConvNeXt-T depth encoder (on the
    AVX2 EPYC the paper preset's gate tick took 121 ms against 240 ms in fp32, plans within
    0.4 cm / 0.6 cm, same decisions: ``benchmarks/policy_latency.py``, 2026-12-23); 'fp32'
    elsewhere: CUDA without bf16 (PyTorch's int8 layers are CPU-only) and the small conv
    encoders of the tiny preset (the shipped tiny model was no faster in int8, 25.3 against
    23.6 ms a step, and its distances moved by up to 6 cm). ``cfg`` None: as for ConvNeXt-T."""
    if native_bf16(device):
        return 'bf16'
    convnext = cfg is None or getattr(cfg, 'depth_encoder', None) == 'convnext_tiny'
    return 'int8' if torch.device(device).type == 'cpu' and convnext else 'fp32'


def quantize_linear_int8(module: torch.nn.Module, skip: tuple[torch.nn.Module, ...] = ()) -> None:
    """Replace every ``nn.Linear`` under ``module`` (outside ``skip``) in place by PyTorch's
    dynamically quantised int8 linear layer (weights int8 per tensor, activations quantised per
    call; fbgemm / oneDNN kernels, CPU only). Convolutions, normalisation and attention's own
    matrix products stay fp32. PyTorch marks ``torch.ao`` quantisation deprecated (it works in
    the pinned 2.14.1); its warnings are silenced here."""
    import warnings

    from torch.ao.nn.quantized.dynamic import Linear as DynamicInt8Linear
    from torch.ao.quantization import default_dynamic_qconfig

    skipped = {id(m) for s in skip for m in s.modules()}
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        for parent in list(module.modules()):
            if id(parent) in skipped:
                continue
            for name, child in list(parent.named_children()):
                if type(child) is torch.nn.Linear and id(child) not in skipped:
                    child.qconfig = default_dynamic_qconfig
                    setattr(parent, name, DynamicInt8Linear.from_float(child))


def prepare_model(model, precision: str, channels_last: bool = False):
    """Cast ``model`` in place for ``precision``: 'bf16' casts the weights to bfloat16 (the
    normaliser's buffers stay float32); 'int8' quantises the linear layers of everything but
    the RGB encoder to int8 (``quantize_linear_int8``; the depth encoder's ConvNeXt MLPs and
    the transformer heads; CPU only); ``channels_last`` puts the depth encoder's weights in
    channels-last layout. Returns the model."""
    if precision == 'bf16':
        model.to(torch.bfloat16)
        model.normaliser.float()
    elif precision == 'int8':
        device = next(model.parameters()).device
        if device.type != 'cpu':
            raise ValueError(f"precision 'int8' runs on the CPU only, the model is on {device}")
        quantize_linear_int8(model, skip=(model.input_encoder.rgb_encoder,))
    if channels_last:
        model.input_encoder.depth_encoder.to(memory_format=torch.channels_last)
    return model


@dataclass
class _Pending:
    rgb: np.ndarray
    stamp_s: float
    generation: int


class FramePrefetcher:
    """One daemon thread that encodes the newest submitted RGB frame off the control tick.

    ``encode(rgb, stamp_s, generation)`` does the work (preprocess, encode, store in the
    policy's cache; it decides itself whether a result is still wanted). ``newest_stamp()``
    gives the newest cached stamp (None when empty): frames within ``interval_s`` of it are
    skipped. Started on the first ``submit``; ``close`` stops it.
    """

    def __init__(
        self,
        encode: Callable[[np.ndarray, float, int], None],
        newest_stamp: Callable[[], float | None],
        interval_s: float,
    ) -> None:
        self._encode = encode
        self._newest_stamp = newest_stamp
        self.interval_s = float(interval_s)
        self._cond = threading.Condition()
        self._pending: _Pending | None = None
        self._busy: _Pending | None = None  # the frame being encoded now
        self._thread: threading.Thread | None = None
        self._closed = False
        self.encoded = 0  # frames encoded by the thread
        self.skipped = 0  # frames dropped (a newer one came, or within interval_s)
        self.last_encode_s = float('nan')  # wall time of the last encoding, s
        self.error: BaseException | None = None  # the last exception of the thread

    def submit(self, rgb: np.ndarray, stamp_s: float, generation: int) -> None:
        """Queue ``rgb`` (replacing a pending, not yet started frame). Never blocks on a model."""
        with self._cond:
            if self._closed:
                return
            if self._pending is not None:
                self.skipped += 1
            self._pending = _Pending(rgb, float(stamp_s), generation)
            if self._thread is None:
                self._thread = threading.Thread(
                    target=self._run, name='ea_nav_rgb_prefetch', daemon=True
                )
                self._thread.start()
            self._cond.notify_all()

    def wait_for(self, stamp_s: float, timeout_s: float = PREFETCH_WAIT_S) -> None:
        """Return once no frame stamped at or before ``stamp_s`` is pending or being encoded
        (or after ``timeout_s``)."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while True:
                waiting = [
                    f
                    for f in (self._pending, self._busy)
                    if f is not None and f.stamp_s <= stamp_s
                ]
                left = deadline - time.monotonic()
                if not waiting or left <= 0 or self._thread is None:
                    return
                self._cond.wait(left)

    def idle(self, timeout_s: float = 10.0) -> bool:
        """Wait until nothing is pending or being encoded; True when idle."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._pending is not None or self._busy is not None:
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._pending = None
            self._cond.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)

    def _take(self) -> _Pending | None:
        with self._cond:
            while self._pending is None and not self._closed:
                self._cond.wait()
            if self._closed:
                return None
            frame, self._pending = self._pending, None
            newest = self._newest_stamp()
            if newest is not None and 0.0 <= frame.stamp_s - newest < self.interval_s:
                self.skipped += 1
                self._cond.notify_all()
                return _Pending(frame.rgb, float('nan'), -1)  # nothing to encode
            self._busy = frame
            return frame

    def _run(self) -> None:
        while True:
            frame = self._take()
            if frame is None:
                return
            if frame.generation < 0:
                continue
            t0 = time.perf_counter()
            try:
                self._encode(frame.rgb, frame.stamp_s, frame.generation)
                self.encoded += 1
                self.last_encode_s = time.perf_counter() - t0
            except Exception as exc:  # a bad frame must not kill the thread; the tick re-encodes
                self.error = exc
            finally:
                with self._cond:
                    self._busy = None
                    self._cond.notify_all()
