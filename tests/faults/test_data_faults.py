"""Faults in the sensor data, injected into one running ``ea_nav_node`` process (domain 52).

Each case drives, injects the fault for a while, ends it and checks on cmd_vel and /diagnostics
what a robot sees (tests/faults/harness.py): a zero command soon after the fault, none moving
while it lasts, no gap between commands, a WARN naming the cause, and motion again after it.
"""

from __future__ import annotations

import contextlib
import math
import time

import numpy as np
import pytest
from harness import (
    ARRIVAL_FAULT_S,
    MAX_GAP_S,
    RECOVERY_S,
    STALE_FAULT_S,
    NodeProcess,
    Rig,
    Window,
    record,
    run_fault,
)
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from sensor_msgs.msg import Image
from test_node_support import ros_session, wait_for

from msg_adapters import depth_to_image, odometry

pytestmark = pytest.mark.ros
DOMAIN = 52
RGB = 'camera/color/image_raw'
DEPTH = 'camera/depth/image_rect_raw'


@pytest.fixture(scope='module')
def rig(untrained):
    node = NodeProcess(DOMAIN, {'checkpoint': untrained})
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            rig = Rig(context, name='fault_data_rig')
            executor.add_node(rig.node)
            start()
            assert rig.driver.wait_matched(30.0), 'node process did not come up'
            rig.start()
            rig.send_goal(3.0, 0.0)
            rig.node_process = node
            rig.params = AsyncParameterClient(rig.node, 'ea_nav')
            assert rig.params.wait_for_services(timeout_sec=20.0)
            yield rig
            rig.close()
            assert node.alive(), 'the node process died during the faults'
    finally:
        node.stop()


def _set(rig: Rig, **values):
    future = rig.params.set_parameters([Parameter(k, value=v) for k, v in values.items()])
    assert wait_for(future.done, 10.0), 'parameter service did not answer'
    return future.result().results


@contextlib.contextmanager
def _fault(rig: Rig, fn):
    rig.fault = fn
    try:
        yield
    finally:
        rig.fault = None


def _inject(rig: Rig, case: str, fn, within_s: float, warn: str, seconds: float = 1.2):
    def apply():
        rig.fault = fn

    def undo():
        rig.fault = None

    return run_fault(rig, case, apply, undo, seconds, within_s, warn)


def _replace(key: str, make):
    def fault(stamp, msgs):
        return {**msgs, key: make(stamp, msgs[key])}

    return fault


# ------------------------------------------------------------------ malformed, per input
def _bad_encoding(stamp, msg):
    msg.encoding = 'bogus16'
    return msg


def _short_data(stamp, msg):
    msg.data = bytes(msg.data)[:100]
    return msg


def _long_data(stamp, msg):
    msg.data = bytes(msg.data) + bytes(64)  # more than height x step
    return msg


def _nan_quaternion(stamp, msg):
    msg.pose.pose.orientation.w = math.nan
    return msg


def _bad_intrinsics(stamp, msg):
    msg.k = [math.nan] * 9
    return msg


MALFORMED = [
    ('rgb_bad_encoding', 'rgb', _bad_encoding, f'{RGB} malformed'),
    ('rgb_data_longer_than_step_x_height', 'rgb', _long_data, 'more than height x step'),
    ('depth_data_too_short', 'depth', _short_data, f'{DEPTH} malformed'),
    ('odom_nan_quaternion', 'odom', _nan_quaternion, 'odom malformed'),
    ('camera_info_nan_k', 'info', _bad_intrinsics, 'camera_info malformed'),
]


@pytest.mark.parametrize(
    ('case', 'key', 'corrupt', 'warn'), MALFORMED, ids=[m[0] for m in MALFORMED]
)
def test_malformed_message_stops_and_recovers(rig, case, key, corrupt, warn):
    _inject(rig, f'malformed: {case}', _replace(key, corrupt), ARRIVAL_FAULT_S, warn)


# ------------------------------------------------------------------ depth with no valid pixel
def _float_depth(value: float):
    def make(stamp, msg):
        depth = np.full((64, 64), value, dtype=np.float32)
        image = Image()
        image.header = msg.header
        image.height, image.width, image.encoding = 64, 64, '32FC1'
        image.step = 64 * 4
        image.data = depth.tobytes()
        return image

    return make


@pytest.mark.parametrize('value', [math.nan, math.inf, -2.0, 0.0, 1e30])
def test_depth_without_a_valid_pixel_stops(rig, value):
    fault = _replace('depth', _float_depth(value))
    _inject(rig, f'depth all {value:g} m', fault, ARRIVAL_FAULT_S, 'no valid pixel', 1.0)


# ------------------------------------------------------------------ pairing and staleness
def _depth_earlier(offset_s: float):
    def fault(stamp, msgs):
        depth = depth_to_image(
            rig_depth(), stamp - int(offset_s * 1e9), 'camera_depth_optical_frame'
        )
        return {**msgs, 'depth': depth}

    return fault


def rig_depth() -> np.ndarray:
    return np.full((64, 64), 2.0, dtype=np.float32)


@pytest.mark.parametrize(
    ('slop_s', 'offset_s'),
    [(0.01, 0.5 / 15.0), (0.0, 0.001)],  # half a frame apart; the valid sync_slop 0.0
    ids=['half_frame_skew', 'sync_slop_zero'],
)
def test_fresh_frames_that_never_pair_stop_the_robot(rig, slop_s, offset_s):
    """RGB and depth keep arriving fresh, but no pair forms: the last pair must not be
    driven on (the issue measured seconds of driving, latency 0.17 -> 2.9 s)."""
    assert _set(rig, sync_slop=slop_s)[0].successful
    try:
        win = _inject(
            rig,
            f'frozen pair: sync_slop {slop_s}, depth {offset_s * 1e3:.1f} ms early',
            _depth_earlier(offset_s),
            STALE_FAULT_S,
            'no fresh RGB/depth pair',
            1.5,
        )
        assert win.warnings(f'differ by {offset_s:.3f} s')
    finally:
        assert _set(rig, sync_slop=0.05)[0].successful


def _without(key: str):
    def fault(stamp, msgs):
        return {k: v for k, v in msgs.items() if k != key}

    return fault


@pytest.mark.parametrize(('key', 'topic'), [('depth', DEPTH), ('rgb', RGB), ('odom', 'odom')])
def test_stale_input_stops(rig, key, topic):
    _inject(rig, f'stale: {topic} stops', _without(key), STALE_FAULT_S, f'{topic} stale', 1.5)


def test_rgb_and_depth_of_different_views_stop(rig):
    def narrow(stamp, msg):
        return depth_to_image(
            np.full((48, 64), 2.0, np.float32), stamp, 'camera_depth_optical_frame'
        )

    _inject(
        rig, 'depth 64x48 vs RGB 64x64', _replace('depth', narrow), ARRIVAL_FAULT_S, 'aspect ratio'
    )


# ------------------------------------------------------------------ stamps and odometry
def test_burst_of_future_stamps_does_not_hold_the_robot_afterwards(rig):
    offsets = iter([5, 10, 15, 20, 25, 30, 30, 30])

    def future(stamp, msgs):
        ahead = int(next(offsets, 30) * 1e9)
        shifted = dict(msgs)
        for msg in shifted.values():
            msg.header.stamp.sec += ahead // 1_000_000_000
        return shifted

    def apply():
        rig.fault = future

    def undo():
        rig.fault = None

    # recovery (checked by run_fault) within RECOVERY_S, not when the wall clock reaches +30 s
    run_fault(
        rig,
        'burst of frames 5-30 s in the future',
        apply,
        undo,
        0.55,
        ARRIVAL_FAULT_S,
        'ahead of the node clock',
    )


def test_odometry_jump_is_refused(rig):
    def jump(stamp, msg):
        return odometry(1e6, 0.0, 0.0, 0.0, 0.0, stamp)

    _inject(rig, 'odometry jumps 1e6 m', _replace('odom', jump), ARRIVAL_FAULT_S, 'jumped', 0.8)


# ------------------------------------------------------------------ bursts
def test_burst_of_1000_good_frames_keeps_commands_flowing(rig):
    assert rig.wait_moving(RECOVERY_S) is not None
    t0 = time.monotonic()
    for _ in range(1000):
        rig.publish_once()
    t1 = time.monotonic()
    time.sleep(0.3)
    win = Window.of(rig, t0, time.monotonic())
    record(
        'burst: 1000 good frames', stop_s=None, max_gap_s=round(win.max_gap_s, 3), recovery_s=None
    )
    assert win.max_gap_s <= MAX_GAP_S, f'{win.max_gap_s:.3f} s without a command'
    assert t1 - t0 < 60.0
    assert rig.wait_moving(RECOVERY_S) is not None


def test_burst_of_1000_malformed_frames_stops_then_recovers(rig):
    def apply():
        with _fault(rig, _replace('rgb', _bad_encoding)):
            for _ in range(1000):
                rig.publish_once()
        rig.fault = _replace('rgb', _bad_encoding)  # keep it bad while the window lasts

    def undo():
        rig.fault = None

    run_fault(
        rig,
        'burst: 1000 malformed RGB',
        apply,
        undo,
        0.5,
        ARRIVAL_FAULT_S + 1.0,
        f'{RGB} malformed',
    )


# ------------------------------------------------------------------ two commanders
def test_second_cmd_vel_publisher_stops_the_robot(rig):
    other = []

    def apply():
        other.append(rig.other_cmd_vel_publisher())

    def undo():
        rig.node.destroy_publisher(other.pop())

    run_fault(rig, 'second publisher on cmd_vel', apply, undo, 1.5, STALE_FAULT_S, 'publishers')


# ------------------------------------------------------------------ goals and parameters
def test_goal_1e300_m_away_is_refused_and_the_old_goal_kept(rig):
    assert rig.wait_moving(RECOVERY_S) is not None
    t0 = time.monotonic()
    rig.send_goal(1e300, 0.0)
    time.sleep(0.8)
    win = Window.of(rig, t0, time.monotonic())
    assert not [d for d in win.diagnostics if d[1] >= 2], win.messages()  # no ERROR ticks
    assert [c for c in win.commands if c[1:] != (0.0, 0.0)], 'stopped driving to the old goal'
    out = rig.node_process.output()
    assert 'goal_pose rejected' in out and 'overflow' not in out.lower()


BAD_PARAMETERS = [
    ('embodiment.width', -0.5),
    ('embodiment.width', math.nan),
    ('embodiment.max_traversable_height', 5.0),
    ('embodiment.length', 'wide'),
    ('sensor_timeout', math.inf),
    ('goal', [1e300, 0.0]),
]


@pytest.mark.parametrize(
    ('name', 'value'), BAD_PARAMETERS, ids=[f'{n}={v}' for n, v in BAD_PARAMETERS]
)
def test_bad_parameter_is_refused_with_a_reason_and_driving_goes_on(rig, name, value):
    result = _set(rig, **{name: value})[0]
    assert not result.successful and result.reason, result
    assert rig.wait_moving(RECOVERY_S) is not None
