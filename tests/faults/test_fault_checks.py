"""The pure pieces behind the fault handling, without DDS: input checks, the decoder thread,
the signal phases, the adapters' bounds and the checkpoint refusals."""

from __future__ import annotations

import math
import signal
import subprocess
import sys
import threading
import time
import zipfile

import numpy as np
import pytest

from ea_nav_core.model.checkpoint import CheckpointError, read_metadata
from ea_nav_ros.decoding import LatestDecoder
from ea_nav_ros.input_checks import (
    ODOM_RESTART_S,
    OdometryGuard,
    clean_depth,
    future_stamp_problem,
    pair_problem,
)
from ea_nav_ros.sync import Frame, FramePair
from msg_adapters import AdapterError, image_to_rgb, rgb_to_compressed, rgb_to_image

S = 1_000_000_000


def test_clean_depth_refuses_an_image_without_a_valid_pixel_and_drops_far_values():
    for value in (math.nan, math.inf, -1.0, 0.0, 1e30):
        assert 'no valid pixel' in clean_depth(np.full((4, 6), value, np.float32))
    depth = np.array([[1.5, 1e30], [np.nan, 2.0]], np.float32)
    assert clean_depth(depth) is None
    assert np.isnan(depth[0, 1]) and depth[1, 1] == 2.0


def test_future_stamps_beyond_the_timeout_are_named():
    assert future_stamp_problem(10 * S, 9 * S, 0.5) is not None
    assert 'ahead of the node clock' in future_stamp_problem(30 * S, 1 * S, 0.5)
    assert future_stamp_problem(int(9.4 * S), 9 * S, 0.5) is None  # small skew is fine
    assert future_stamp_problem(30 * S, 0, 0.5) is None  # no time yet: nothing to compare


def _frame(stamp_s: float, shape) -> Frame:
    return Frame(int(stamp_s * S), 0, np.zeros(shape, np.float32))


def test_pair_problem_names_a_frozen_pair_and_a_different_view():
    pair = FramePair(_frame(1.0, (48, 64, 3)), _frame(1.0, (48, 64)))
    assert pair_problem(pair, int(1.2 * S), 0.5, 0.05, None, None) is None
    frozen = pair_problem(pair, int(2.0 * S), 0.5, 0.05, _frame(2.0, (2, 2)), _frame(1.9, (2, 2)))
    assert 'no fresh RGB/depth pair' in frozen and 'differ by 0.100 s' in frozen
    view = FramePair(_frame(1.0, (48, 64, 3)), _frame(1.0, (64, 64)))
    assert 'aspect ratio' in pair_problem(view, S, 0.5, 0.05, None, None)
    scaled = FramePair(_frame(1.0, (720, 1280, 3)), _frame(1.0, (360, 640)))
    assert pair_problem(scaled, S, 0.5, 0.05, None, None) is None  # same view, other size


def test_odometry_guard_refuses_a_jump_and_accepts_a_restart_that_persists():
    guard = OdometryGuard()
    assert guard.check(0.0, 0.0, 0) == (None, False)
    assert guard.check(0.1, 0.0, S // 10) == (None, False)  # 1 m/s
    reason, restarted = guard.check(1e6, 0.0, S // 5)
    assert 'jumped' in reason and not restarted
    assert guard.check(0.15, 0.0, int(0.25 * S)) == (None, False)  # back on track
    t = S
    for _ in range(20):  # a driver restarted its odometry at (50, 50): consistent from now on
        reason, restarted = guard.check(50.0, 50.0, t)
        if restarted:
            break
        t += S // 10
    assert restarted and (t - S) * 1e-9 >= ODOM_RESTART_S - 1e-9


def test_latest_decoder_decodes_the_newest_and_counts_the_dropped():
    gate = threading.Event()
    handled, dropped = [], []

    def handle(topic, msg, arrival):
        gate.wait(2.0)
        handled.append((topic, msg))

    decoder = LatestDecoder(handle, dropped.append)
    try:
        decoder.submit('rgb', 0, 0)  # taken by the worker at once, then blocks on the gate
        time.sleep(0.05)
        for i in range(1, 6):
            decoder.submit('rgb', i, i)  # 1..4 are replaced before their turn
        decoder.submit('depth', 'd', 9)
        gate.set()
        deadline = time.monotonic() + 2.0
        while not decoder.idle() and time.monotonic() < deadline:
            time.sleep(0.01)
        assert handled == [('rgb', 0), ('rgb', 5), ('depth', 'd')]
        assert dropped == ['rgb'] * 4 and decoder.dropped == 4
    finally:
        assert decoder.close(1.0)


def test_raw_image_with_more_data_than_height_x_step_is_malformed():
    msg = rgb_to_image(np.zeros((4, 4, 3), np.uint8), 1, 'cam')
    msg.data = bytes(msg.data) + b'\0' * 7
    with pytest.raises(AdapterError, match='more than height x step'):
        image_to_rgb(msg)


def test_max_pixels_refuses_from_the_header_before_decoding():
    rgb = np.zeros((40, 50, 3), np.uint8)
    for msg in (rgb_to_image(rgb, 1, 'cam'), rgb_to_compressed(rgb, 1, 'cam', fmt='png')):
        assert image_to_rgb(msg).shape == (40, 50, 3)
        with pytest.raises(AdapterError, match='more than the 1999 px accepted'):
            image_to_rgb(msg, max_pixels=1999)


def test_checkpoint_errors_say_what_the_file_is(tmp_path):
    pt = tmp_path / 'model.pt'
    with zipfile.ZipFile(pt, 'w') as z:
        z.writestr('archive/data.pkl', b'\x80\x02}q\x00.')
    with pytest.raises(CheckpointError, match='zip archive'):
        read_metadata(pt)
    legacy = tmp_path / 'model.pth'
    legacy.write_bytes(b'\x80\x02}q\x00.')
    with pytest.raises(CheckpointError, match='pickle'):
        read_metadata(legacy)
    with pytest.raises(CheckpointError, match='is a directory'):
        read_metadata(tmp_path)


SIGNAL_CHILD = """
import signal, sys, time
signal.signal(signal.SIGINT, signal.SIG_IGN)  # as inherited by a background job
from ea_nav_ros import shutdown
signals = shutdown.install()
signals.enter(shutdown.Phase[sys.argv[1]])
try:
    print('ready', flush=True)
    deadline = time.monotonic() + 5.0
    while not signals.requested.is_set() and time.monotonic() < deadline:
        time.sleep(0.01)
    print('flag' if signals.requested.is_set() else 'timeout', flush=True)
except KeyboardInterrupt:
    print('interrupt', flush=True)
"""


@pytest.mark.parametrize(
    ('phase', 'expected', 'code'),
    [('IMPORTING', '', 0), ('STARTING', 'interrupt', 0), ('RUNNING', 'flag', 0)],
)
def test_signal_phases_answer_sigint_even_when_inherited_ignored(phase, expected, code):
    proc = subprocess.Popen(
        [sys.executable, '-c', SIGNAL_CHILD, phase],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    assert proc.stdout.readline().strip() == 'ready'
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == code, err
    assert out.strip() == expected
    if phase == 'IMPORTING':
        assert 'during start-up, nothing published' in err


def test_shutdown_does_not_wait_forever_for_a_hung_callback():
    """A callback that never returns (a hung model) must not hang the node's exit: the
    executor's workers are joined for a bounded time only."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    from ea_nav_ros.spinning import shutdown_executor

    release, entered = threading.Event(), threading.Event()

    def hang():
        entered.set()
        release.wait(20.0)

    context = Context()
    rclpy.init(context=context, domain_id=59)
    node = Node('hung_callback', context=context)
    timer = node.create_timer(0.01, hang)
    executor = MultiThreadedExecutor(num_threads=2, context=context)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    try:
        assert entered.wait(5.0)
        t0 = time.monotonic()
        assert shutdown_executor(executor, timeout_s=0.5) is False  # still busy, reported
        assert time.monotonic() - t0 < 3.0
    finally:
        release.set()
        node.destroy_timer(timer)
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_spin_thread_closes_without_an_exception_in_its_thread():
    """``SpinThread.close`` leaves the spin loop before it shuts the executor down. Shutting an
    executor down from another thread while ``Executor.spin`` runs raised in the spin thread
    (InvalidHandle, or AttributeError on the executor's destroyed guard condition) in 23 of 300
    such cycles; the same cycles through ``SpinThread`` must raise in none."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import MultiThreadedExecutor
    from rclpy.node import Node

    from ea_nav_ros.spinning import SpinThread

    raised: list[BaseException] = []
    previous = threading.excepthook
    threading.excepthook = lambda args: raised.append(args.exc_value)
    try:
        for i in range(150):
            context = Context()
            rclpy.init(context=context, domain_id=59)
            node = Node('spin_thread_cycles', context=context)
            node.create_timer(0.0005, lambda: None)  # keeps the spin thread in its wait sets
            executor = MultiThreadedExecutor(num_threads=4, context=context)
            executor.add_node(node)
            spinner = SpinThread(executor).start()
            time.sleep(0.005 * (i % 7))
            assert spinner.close(timeout_s=2.0), f'cycle {i}: the spin thread did not stop'
            assert not spinner.is_alive()
            node.destroy_node()
            rclpy.try_shutdown(context=context)
    finally:
        threading.excepthook = previous
    assert not raised, f'{len(raised)} exceptions in spin threads, first: {raised[0]!r}'
