"""Heavy decoding must never starve the control tick or the watchdog (domain 56).

The node reads compressed RGB (``rgb_compressed``). PNGs that declare 8000 x 8000 (187 kB) or
4000 x 4000 (47 kB) pixels at the rig's 15 Hz used to take every executor thread: no cmd_vel
for seconds right after a moving command. They are refused from their header now (WARN, zero),
and a large frame that is accepted (4K UHD) is decoded off the executor.
"""

from __future__ import annotations

import time

import cv2
import numpy as np
import pytest
from harness import (
    ARRIVAL_FAULT_S,
    MAX_GAP_S,
    RECOVERY_S,
    NodeProcess,
    Rig,
    Window,
    record,
    run_fault,
)
from test_node_support import ros_session

from msg_adapters import rgb_to_compressed

pytestmark = pytest.mark.ros
DOMAIN = 56
TOPIC = 'camera/color/image_raw/compressed'


def _png(side_w: int, side_h: int) -> bytes:
    ok, data = cv2.imencode(
        '.png', np.zeros((side_h, side_w, 3), np.uint8), [cv2.IMWRITE_PNG_COMPRESSION, 9]
    )
    assert ok
    return data.tobytes()


@pytest.fixture(scope='module')
def rig(untrained):
    node = NodeProcess(DOMAIN, {'checkpoint': untrained, 'rgb_compressed': True})
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            rig = Rig(context, name='fault_decode_rig', compressed=True)
            executor.add_node(rig.node)
            start()
            assert rig.driver.wait_matched(30.0), 'node process did not come up'
            rig.start()
            rig.send_goal(3.0, 0.0)
            yield rig
            rig.close()
    finally:
        node.stop()


def _compressed_rgb(payload: bytes):
    def fault(stamp, msgs):
        msg = rgb_to_compressed(np.zeros((8, 8, 3), np.uint8), stamp, 'camera_color_optical_frame')
        msg.format = 'rgb8; png compressed bgr8'
        msg.data = payload
        return {**msgs, 'rgb': msg}

    return fault


@pytest.mark.parametrize(('width', 'height'), [(8000, 8000), (4000, 4000)])
def test_decompression_bomb_png_is_refused_without_starving_the_tick(rig, width, height):
    payload = _png(width, height)

    def apply():
        rig.fault = _compressed_rgb(payload)

    def undo():
        rig.fault = None

    run_fault(
        rig,
        f'compressed PNG {width}x{height} ({len(payload) // 1000} kB) at 15 Hz',
        apply,
        undo,
        2.0,
        ARRIVAL_FAULT_S,
        'more than the',
    )


def test_large_valid_frames_are_decoded_off_the_executor(rig):
    """4K UHD PNGs (accepted) at 15 Hz: commands keep their rate whatever decoding costs."""
    payload = _png(3840, 2160)
    assert rig.wait_moving(RECOVERY_S + 4.0) is not None
    t0 = time.monotonic()
    rig.fault = _compressed_rgb(payload)
    time.sleep(2.0)
    t1 = time.monotonic()
    rig.fault = None
    win = Window.of(rig, t0, t1)
    assert win.max_gap_s <= MAX_GAP_S, f'{win.max_gap_s:.3f} s without a command'
    assert len(win.commands) >= 15, f'{len(win.commands)} commands in 2 s'
    record(
        'compressed PNG 3840x2160 (valid) at 15 Hz',
        stop_s=None,
        max_gap_s=round(win.max_gap_s, 3),
        recovery_s=None,
    )
    assert rig.wait_moving(RECOVERY_S) is not None
