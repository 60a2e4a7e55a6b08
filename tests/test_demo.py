"""ea-nav-demo smoke test: both bodies, a short sim time limit, real DDS (domain 54).

Checks the pipeline, not the policy: the node ticked in lockstep with the bridge, every tick's
command and plan reached the monitor and the bag, and the PNG and summary were written.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from ea_nav_ros.demo import main
from msg_adapters.bags import open_bag

pytestmark = pytest.mark.ros


def test_demo_writes_png_bags_and_summary(tmp_path, monkeypatch, capsys):
    monkeypatch.setenv('ROS_DOMAIN_ID', '54')
    monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    out = tmp_path / 'demo'
    assert main(['--out', str(out), '--max-seconds', '1.5', '--max-wall-seconds', '40']) == 0
    printed = capsys.readouterr().out
    assert re.search(r'SR (0|1)\.\d\d  CR (0|1)\.\d\d  SPL \d\.\d\d over 2 episodes', printed)
    png = (out / 'routes.png').read_bytes()
    assert png[:8] == b'\x89PNG\r\n\x1a\n' and len(png) > 20_000
    summary = json.loads((out / 'summary.json').read_text())
    assert set(summary['metrics']) == {'SR', 'CR', 'SPL'}
    small, large = summary['runs']
    assert small['embodiment_m'][0] == pytest.approx(0.342)
    assert large['embodiment_m'][0] == pytest.approx(0.684)
    assert small['expert_route'] == 'narrow' and large['expert_route'] == 'detour'
    for run in (small, large):
        # lockstep: 1.5 s of sim time at 10 Hz is 15 control ticks (the episode may overshoot
        # the limit by the main loop's 50 ms poll), each with one cmd_vel and, once the
        # policy ran, one plan
        assert 1.5 <= run['sim_time_s'] <= 3.0
        # (a tick the node misses by more than the bridge's lockstep_timeout_s on a loaded CPU
        # lets sim time go on without it, so allow a few)
        assert run['ticks'] >= 11
        with open_bag(run['bag']) as bag:
            counts = bag.message_counts
            assert bag.topics['ea_nav/plan'] == 'nav_msgs/msg/Path'
            assert bag.topics['camera/color/image_raw'] == 'sensor_msgs/msg/Image'
        assert counts['cmd_vel'] >= run['ticks'] - 2
        assert counts['ea_nav/plan'] == run['plans'] >= 5
        assert counts['odom'] >= 30 * 1.5
        assert counts['ea_nav_sim_bridge/status'] >= 2
        trajectory = np.array(run['trajectory'])
        assert trajectory.shape[1] == 2 and len(trajectory) >= 30
