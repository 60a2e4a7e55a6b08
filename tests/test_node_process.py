"""The ea_nav node as a separate process (the console script), as a robot would run it.

Domain 42. The config YAMLs load through --ros-args --params-file and their values arrive;
SIGINT publishes a final zero command within a second and exits 0, also when the node was
started with SIGINT ignored (a background job of a non-interactive shell: the cause of the old
"cold start" hang, see ea_nav_ros/shutdown.py); a missing or incompatible checkpoint or an
invalid parameter fails at start with one line on stderr and exit code 1.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from rclpy.parameter_client import AsyncParameterClient
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for

pytestmark = pytest.mark.ros
DOMAIN = 42
ROOT = Path(__file__).resolve().parents[1]
NODE_EXE = Path(sys.executable).with_name('ea_nav_node')


def _node_command(*ros_args: str) -> list[str]:
    exe = [str(NODE_EXE)] if NODE_EXE.exists() else [sys.executable, '-m', 'ea_nav_ros.node']
    return [*exe, '--ros-args', *ros_args]


def _env() -> dict[str, str]:
    env = dict(os.environ)
    env.update(
        ROS_DOMAIN_ID=str(DOMAIN),
        ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST',
        RMW_IMPLEMENTATION='rmw_fastrtps_cpp',
        OMP_NUM_THREADS='1',
        PYTHONUNBUFFERED='1',
    )
    return env


@pytest.fixture(scope='module')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))


def _with_sigint_ignored(command: list[str]) -> list[str]:
    """``command`` started as a non-interactive shell starts a background job (``bash
    scripts/test.sh ... &``): SIGINT ignored, inherited through exec. The cause of the old
    cold-start hang. (A shell trap, not preexec_fn, which is unsafe with DDS threads.)"""
    return ['/bin/sh', '-c', 'trap \'\' INT; exec "$0" "$@"', *command]


def test_the_shipped_checkpoint_starts_and_ticks():
    # started the way a background job of a non-interactive shell is: SIGINT ignored
    proc = subprocess.Popen(
        _with_sigint_ignored(_node_command()),
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            driver = RobotDriver(context, name='fake_shipped')
            executor.add_node(driver.node)
            start()
            assert driver.wait_matched(30.0), 'node process did not come up'
            driver.send_goal(3.0, 0.0)
            driver.stream(1.2)
            assert len(driver.commands) >= 5
            assert all(abs(v) <= 0.22 + 1e-9 for _, v, _ in driver.commands)  # TurtleBot 3
            t_sigint = time.monotonic()
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30.0)
            assert proc.returncode == 0, err[-2000:]
            assert wait_for(lambda: driver.commands_since(t_sigint), 2.0), 'no final zero'
            final = driver.commands[-1]  # nothing is published after the final zero
            assert final[1:] == (0.0, 0.0)
            assert final[0] - t_sigint < 1.0, f'final zero {final[0] - t_sigint:.3f} s after'

    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


@pytest.mark.parametrize('config', ['turtlebot3_burger', 'turtlebot4', 'go2'])
def test_config_yaml_loads_drives_and_sigint_sends_a_final_zero(config, untrained):
    path = ROOT / 'config' / f'{config}.yaml'
    expected = yaml.safe_load(path.read_text())['ea_nav']['ros__parameters']
    # the untrained checkpoint moves in any scene, so the final zero below is a real stop
    proc = subprocess.Popen(
        _node_command('--params-file', str(path), '-p', f'checkpoint:={untrained}'),
        env=_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            driver = RobotDriver(context, name=f'fake_{config}')
            executor.add_node(driver.node)
            start()
            client = AsyncParameterClient(driver.node, 'ea_nav')
            assert client.wait_for_services(timeout_sec=30.0), 'node process did not come up'
            names = sorted(expected)
            future = client.get_parameters(names)
            assert wait_for(future.done, 20.0)
            got = {}
            for name, value in zip(names, future.result().values, strict=True):
                got[name] = {
                    1: value.bool_value,
                    2: value.integer_value,
                    3: value.double_value,
                    4: value.string_value,
                }[value.type]
            assert got == expected
            assert driver.wait_matched()
            driver.send_goal(3.0, 0.0)
            assert driver.stream_until_moving(5.0), 'the node process never commanded motion'
            driver.stream(0.3)
            limit_v, limit_w = expected['max_linear_speed'], expected['max_angular_speed']
            assert all(
                abs(v) <= limit_v + 1e-9 and abs(w) <= limit_w + 1e-9
                for _, v, w in driver.commands
            )
            t_sigint = time.monotonic()
            proc.send_signal(signal.SIGINT)
            out, err = proc.communicate(timeout=30.0)
            assert proc.returncode == 0, err[-2000:]
            assert wait_for(lambda: driver.commands_since(t_sigint), 2.0)
            assert driver.commands[-1][1:] == (0.0, 0.0), 'last command after SIGINT not zero'
            assert 'Traceback' not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()


def _write_foreign_safetensors(path: Path) -> None:
    from safetensors.numpy import save_file

    save_file({'weight': np.zeros((3, 3), dtype=np.float32)}, str(path))


@pytest.mark.parametrize('case', ['missing', 'incompatible', 'invalid_parameter'])
def test_start_failures_are_one_line_and_exit_1(case, tmp_path):
    if case == 'missing':
        args, needle = ['-p', f'checkpoint:={tmp_path / "nope.safetensors"}'], 'does not exist'
    elif case == 'incompatible':
        foreign = tmp_path / 'foreign.safetensors'
        _write_foreign_safetensors(foreign)
        args, needle = ['-p', f'checkpoint:={foreign}'], 'cannot be loaded'
    else:
        args = ['-p', 'embodiment.max_traversable_height:=0.5']  # TurtleBot 3: H = 0.192 m
        needle = 'max_traversable_height'
    proc = subprocess.run(
        _node_command(*args), env=_env(), capture_output=True, text=True, timeout=60
    )
    assert proc.returncode == 1, proc.stderr[-2000:]
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, proc.stderr
    assert lines[0].startswith('ea_nav: ') and needle in lines[0]
    assert 'Traceback' not in proc.stderr
