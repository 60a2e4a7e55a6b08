"""The fast inference path: plan deviation from fp32 within bounds, RGB encoded off the tick."""

import threading
import time

import numpy as np
import pytest
import torch

from ea_nav_core.correction import BINS_DEG
from ea_nav_core.embodiment import Embodiment
from ea_nav_core.inference import (
    FAST_DISTANCE_TOL_M,
    FAST_WAYPOINT_TOL_M,
    fast_precision,
    native_bf16,
)
from ea_nav_core.model import EANav, EANavConfig
from ea_nav_core.policy import Policy

TB4 = Embodiment.preset('turtlebot4')
FEASIBLE_DEG = {-20.0, 15.0, 40.0}


def frames(n, size, seed=0):
    rng = np.random.default_rng(seed)
    h, w = (size * 3) // 4, size
    out = []
    for _ in range(n):
        depth = rng.uniform(0.3, 5.0, (h, w)).astype(np.float32)
        depth[:2] = np.nan
        out.append((rng.integers(0, 256, (h, w, 3), dtype=np.uint8), depth))
    return out


def clear_bins(model):
    """Keep the correction head's input dependence but move every bin far from tau = 0.5, so
    that the decision is defined by the weights, not by rounding."""
    with torch.no_grad():
        last = model.risk_aware_correction.head[-1]
        last.bias.copy_(torch.tensor([6.0 if b in FEASIBLE_DEG else -6.0 for b in BINS_DEG]))
    return model


def twin(cfg, seed=0):
    """Two models with the same weights (one for each path)."""
    torch.manual_seed(seed)
    a = clear_bins(EANav(cfg).eval())
    b = EANav(cfg).eval()
    b.load_state_dict(a.state_dict())
    return a, b


def tick(policy, rgb, depth, stamp, submit=True, **kw):
    if submit and policy.submit_frame(rgb, stamp):
        assert policy.wait_prefetched()
    return policy.step(rgb, depth, [2.0, 0.4], TB4, stamp, **kw)


@pytest.fixture(scope='module')
def reduced_paper():
    """The paper preset's parts (DINOv3-S/16, ConvNeXt-T, width 384, 6 heads) at 64 px with
    fewer transformer layers, so that it runs in seconds."""
    return EANavConfig.preset(
        'paper', image_size=64, rgb_grid=4, encoder_layers=2, spatial_layers=1, correction_layers=1
    )


def int8_layers(model) -> int:
    from torch.ao.nn.quantized.dynamic import Linear as DynamicInt8Linear

    return sum(isinstance(m, DynamicInt8Linear) for m in model.modules())


@pytest.mark.parametrize('precision', ['bf16', 'int8'])
@pytest.mark.parametrize(
    ('risk_threshold', 'verify'),
    [(-1e9, None), (1e9, None), (1e9, -1e9)],
    ids=['safe', 'gate', 'gate-verified'],  # verified: the batched bin check runs in bf16 too
)
def test_fast_path_stays_within_its_bounds_of_fp32(
    reduced_paper, risk_threshold, verify, precision
):
    a, b = twin(reduced_paper)
    ref, fast = Policy(a), Policy(b, inference='fast', precision=precision)
    assert fast.precision == precision
    if precision == 'bf16':
        assert fast.model.compute_dtype == torch.bfloat16
    else:  # every linear layer but the RGB encoder's is int8; the rest stays fp32
        assert fast.model.compute_dtype == torch.float32
        assert int8_layers(fast.model) > 0
        assert int8_layers(fast.model.input_encoder.rgb_encoder) == 0
        assert int8_layers(fast.model.input_encoder.depth_encoder) > 0
    worst_wp = worst_dist = 0.0
    for i, (rgb, depth) in enumerate(frames(6, 64)):
        kw = {'risk_threshold': risk_threshold, 'correction_min_clearance_m': verify}
        p = tick(ref, rgb, depth, 0.2 * i, **kw)
        q = tick(fast, rgb, depth, 0.2 * i, **kw)
        assert q.rgb_lag_s == 0.0 and q.history_full == p.history_full
        assert (q.correction_deg, q.stopped, q.risky) == (p.correction_deg, p.stopped, p.risky)
        worst_wp = max(worst_wp, np.abs(p.raw_waypoints - q.raw_waypoints).max())
        worst_dist = max(
            worst_dist,
            np.abs(p.raw_distances - q.raw_distances).max(),
            np.abs(p.distances - q.distances).max(),
        )
        assert np.all(np.isfinite(q.waypoints)) and q.waypoints.dtype == np.float64
    fast.close()
    assert worst_wp < FAST_WAYPOINT_TOL_M
    assert worst_dist < FAST_DISTANCE_TOL_M
    assert worst_wp > 0.0  # bf16 / int8 really ran: the paths are not the same computation


def test_int8_is_refused_off_the_cpu_and_named():
    model = EANav(EANavConfig.preset('tiny'))
    model.to('meta')
    with pytest.raises(ValueError, match="precision 'int8' runs on the CPU only"):
        Policy(model, device='meta', precision='int8')
    with pytest.raises(ValueError, match='precision must be one of'):
        Policy(EANav(EANavConfig.preset('tiny')), precision='fp16')


def _encoder_threads(model):
    seen = []
    model.input_encoder.rgb_encoder.register_forward_hook(
        lambda mod, inp, out: seen.append(threading.current_thread().name)
    )
    return seen


def test_rgb_is_encoded_off_the_tick_once_per_frame():
    _, model = twin(EANavConfig.preset('tiny'))
    seen = _encoder_threads(model)
    fast = Policy(model, inference='fast')
    for i, (rgb, depth) in enumerate(frames(5, 64)):
        plan = tick(fast, rgb, depth, 0.2 * i)
        assert plan.rgb_lag_s == 0.0
    assert seen == ['ea_nav_rgb_prefetch'] * 5
    assert fast.prefetcher.encoded == 5
    assert tick(fast, *frames(1, 64)[0], 0.8, submit=False).rgb_lag_s == 0.0
    assert seen == ['ea_nav_rgb_prefetch'] * 5  # the same stamp again: its cached encoding
    fast.close()


def test_a_recent_prefetched_frame_stands_in_within_the_lag_bound():
    _, model = twin(EANavConfig.preset('tiny'))
    seen = _encoder_threads(model)
    fast = Policy(model, inference='fast')
    (rgb, depth), (rgb2, depth2) = frames(2, 64)
    tick(fast, rgb, depth, 1.0)
    assert seen == ['ea_nav_rgb_prefetch']
    # the tick's own frame never reached the thread; the one 50 ms before stands in for it
    plan = tick(fast, rgb2, depth2, 1.05, submit=False)
    assert plan.rgb_lag_s == pytest.approx(0.05) and len(seen) == 1
    # 100 ms is half the history interval: too old, the tick encodes its own frame
    plan = tick(fast, rgb2, depth2, 1.1, submit=False)
    assert plan.rgb_lag_s == 0.0 and seen[1:] == [threading.current_thread().name]
    fast.close()


def test_reset_drops_prefetched_frames_and_skips_close_frames():
    _, model = twin(EANavConfig.preset('tiny'))
    seen = _encoder_threads(model)
    fast = Policy(model, inference='fast', prefetch_interval_s=0.05)
    (rgb, depth), (rgb2, _) = frames(2, 64)
    fast.submit_frame(rgb, 2.0)
    fast.wait_prefetched()
    fast.submit_frame(rgb2, 2.03)  # within prefetch_interval_s of the cached 2.0: skipped
    fast.wait_prefetched()
    assert fast.prefetcher.encoded == 1 and fast.prefetcher.skipped == 1
    fast.reset()
    plan = tick(fast, rgb, depth, 2.04, submit=False)  # the 2.0 frame is gone with the reset
    assert plan.rgb_lag_s == 0.0 and len(seen) == 2
    fast.close()
    fast.submit_frame(rgb, 3.0)  # closed: ignored
    assert fast.wait_prefetched(1.0) and fast.prefetcher.encoded == 1


def test_a_bad_frame_does_not_stop_the_thread():
    _, model = twin(EANavConfig.preset('tiny'))
    fast = Policy(model, inference='fast')
    fast.submit_frame(np.zeros((8, 8), np.uint8), 0.0)  # not (h, w, 3): the thread records it
    assert fast.wait_prefetched()
    assert isinstance(fast.prefetcher.error, ValueError)
    rgb, depth = frames(1, 64)[0]
    assert tick(fast, rgb, depth, 0.2).rgb_lag_s == 0.0
    assert fast.prefetcher.encoded == 1
    fast.close()


def test_fast_path_without_submitted_frames_is_the_bf16_reference():
    a, b = twin(EANavConfig.preset('tiny'))
    a.input_encoder.depth_encoder.to(memory_format=torch.channels_last)  # as the fast path
    bf16, fast = Policy(a, precision='bf16'), Policy(b, inference='fast', precision='bf16')
    assert not bf16.submit_frame(np.zeros((4, 4, 3), np.uint8), 0.0)  # reference: no thread
    for i, (rgb, depth) in enumerate(frames(4, 64)):
        p = tick(bf16, rgb, depth, 0.2 * i, risk_threshold=1e9)
        q = tick(fast, rgb, depth, 0.2 * i, submit=False, risk_threshold=1e9)
        assert np.array_equal(p.raw_waypoints, q.raw_waypoints)
        assert np.array_equal(p.distances, q.distances)
    fast.close()


@pytest.mark.parametrize(
    ('avx512_bf16', 'amx', 'want'),
    [(False, False, 'int8'), (True, False, 'bf16'), (False, True, 'bf16')],
)
def test_fast_path_uses_bf16_only_where_the_cpu_multiplies_it(
    monkeypatch, reduced_paper, avx512_bf16, amx, want
):
    # without AVX-512-BF16 / AMX, torch emulates bf16: 17x the yardstick on an AVX2 EPYC, where
    # int8 linear layers halved the fp32 tick of the paper preset (ConvNeXt-T depth encoder)
    monkeypatch.setattr(torch.cpu, '_is_avx512_bf16_supported', lambda: avx512_bf16)
    monkeypatch.setattr(torch.cpu, '_is_amx_tile_supported', lambda: amx)
    assert native_bf16('cpu') is (want == 'bf16')
    tiny = Policy(EANav(EANavConfig.preset('tiny')), inference='fast')
    assert tiny.precision == ('bf16' if want == 'bf16' else 'fp32')  # int8: no gain on tiny
    tiny.close()
    fast = Policy(EANav(reduced_paper), inference='fast')
    assert fast.precision == want
    dtype = torch.bfloat16 if want == 'bf16' else torch.float32
    assert fast.model.compute_dtype == dtype
    assert (int8_layers(fast.model) > 0) is (want == 'int8')
    fast.close()
    # CUDA without bf16 falls back to fp32 (PyTorch's int8 layers run on the CPU only)
    monkeypatch.setattr(torch.cuda, 'is_available', lambda: True)
    monkeypatch.setattr(torch.cuda, 'is_bf16_supported', lambda: False)
    assert fast_precision('cuda') == 'fp32'
    # an explicit precision wins over the detection
    assert Policy(EANav(EANavConfig.preset('tiny')), precision='fp32').precision == 'fp32'


def test_tiny_reference_is_unchanged_by_the_inference_switch():
    a, b = twin(EANavConfig.preset('tiny'))
    default, named = Policy(a), Policy(b, inference='reference')
    assert default.precision == 'fp32' and default.prefetcher is None
    rgb, depth = frames(1, 64)[0]
    assert np.array_equal(
        tick(default, rgb, depth, 0.0).raw_waypoints, tick(named, rgb, depth, 0.0).raw_waypoints
    )


@pytest.mark.parametrize(
    'kwargs, match',
    [
        ({'inference': 'turbo'}, 'inference'),
        ({'inference': 'fast', 'cache_frames': False}, 'cache_frames'),
        ({'inference': 'fast', 'max_rgb_lag_s': float('nan')}, 'max_rgb_lag_s'),
    ],
)
def test_bad_settings_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Policy(EANav(EANavConfig.preset('tiny')), **kwargs)


# --- the node: parameter, loading, frames handed to the encoder as they are decoded ----------


def _node_values(**changes) -> dict:
    from ea_nav_ros.params import _descriptors, _profile_descriptors

    values = {name: default for name, (default, _) in _descriptors().items()}
    values.update({name: d for name, (d, _) in _profile_descriptors('turtlebot4').items()})
    values.update(robot='turtlebot4', goal=None, correction_threshold=0.5, **changes)
    return values


def test_inference_parameter_selects_the_path_the_node_loads(tmp_path):
    from ea_nav_core.model.checkpoint import save_checkpoint
    from ea_nav_ros.params import settings_from_values
    from ea_nav_ros.startup import load_policy, ready_line

    assert settings_from_values(_node_values()).inference == 'reference'
    with pytest.raises(ValueError, match='parameter inference'):
        settings_from_values(_node_values(inference='turbo'))
    path = tmp_path / 'tiny.safetensors'
    save_checkpoint(EANav(EANavConfig.preset('tiny')), path, {'trained': 'false'})
    settings = settings_from_values(_node_values(checkpoint=str(path), inference='fast'))
    policy, _ = load_policy(settings)
    assert policy.inference == 'fast'
    assert policy.precision == fast_precision('cpu', policy.cfg)
    assert policy.device.type == 'cpu'
    line = ready_line(settings, 'camera/color/image_raw', policy)
    what = 'int8 linear layers' if policy.precision == 'int8' else f'{policy.precision} weights'
    assert f'inference fast with {what}' in line
    assert ('no native bf16' in line) is (policy.precision != 'bf16')
    assert ('int8 linear layers' in line) is (policy.precision == 'int8')
    assert 'inference' not in ready_line(settings, 'camera/color/image_raw')
    policy.close()


def test_node_hands_decoded_rgb_frames_to_the_encoder_thread():
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.context import Context
    from rclpy.parameter import Parameter

    from ea_nav_ros.node import EANavNode
    from msg_adapters import depth_to_image, odometry, rgb_to_image

    _, model = twin(EANavConfig.preset('tiny'))
    seen = _encoder_threads(model)
    policy = Policy(model, inference='fast')
    context = Context()
    rclpy.init(context=context, domain_id=97)
    # no look-around: its ticks reset the history and encode their own frame (start_scan)
    no_scan = [Parameter('start_scan', value=False)]
    node = EANavNode(context=context, policy=policy, parameter_overrides=no_scan)
    goal = PoseStamped()
    goal.header.frame_id = 'odom'
    goal.pose.position.x, goal.pose.orientation.w = 3.0, 1.0
    try:
        node._on_goal_pose(goal)
        for rgb, depth in frames(3, 64):
            stamp = node.get_clock().now().nanoseconds
            node._on_rgb(rgb_to_image(rgb, stamp, 'camera'))
            node._on_depth(depth_to_image(depth, stamp, 'camera'))
            node._on_odometry(odometry(0.0, 0.0, 0.0, 0.0, 0.0, stamp))
            assert node.wait_decoded(5.0)
            node._on_control_tick()
            assert node.last_plan is not None and node.last_plan.rgb_lag_s == 0.0
            time.sleep(0.25)  # the next frame 0.25 s later: outside prefetch_interval_s
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        policy.close()
    # A new goal resets the policy on its first tick, which drops the frame encoded before it
    # and encodes that tick's frame in the tick; every later tick finds its frame encoded.
    assert seen[-2:] == ['ea_nav_rgb_prefetch'] * 2
    assert seen.count('MainThread') <= 1
