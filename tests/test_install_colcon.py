"""ea_nav built and installed the way a robot does: colcon (ament_python), then the installed node.

Domain 50. colcon (from requirements-build.txt) builds this checkout against the venv's ament
prefix (where the PyPI ROS wheels live, as /opt/ros/jazzy on a robot) into a fresh install
space; the test checks what a robot user runs from there (package index entry, package.xml,
launch file, configs, viewer layouts, executables, the shipped checkpoint), then starts the
installed ``ea_nav_node`` from ``install/setup.sh`` with an installed config and talks to it
over DDS: it must import from the install space, come up, publish zero commands without inputs
and send a final zero on SIGINT.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import Twist
from rclpy.node import Node
from test_node_support import ros_session, wait_for

pytestmark = pytest.mark.ros
DOMAIN = 50
ROOT = Path(__file__).resolve().parent.parent
PREFIX = Path(sys.prefix)  # the venv: the PyPI wheels' ament prefix
COLCON = PREFIX / 'bin' / 'colcon'


@pytest.fixture(scope='module')
def install(tmp_path_factory) -> Path:
    if not COLCON.exists():
        pytest.fail('colcon missing: run scripts/setup.sh (requirements-build.txt)')
    work = tmp_path_factory.mktemp('colcon')
    env = {**os.environ, 'AMENT_PREFIX_PATH': str(PREFIX)}
    result = subprocess.run(
        [
            str(COLCON),
            '--log-base',
            str(work / 'log'),
            'build',
            '--base-paths',
            str(ROOT),
            '--packages-select',
            'ea_nav',
            '--build-base',
            str(work / 'build'),
            '--install-base',
            str(work / 'install'),
        ],
        cwd=work,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, (result.stdout + result.stderr)[-3000:]
    return work / 'install'


def test_colcon_install_space_has_what_a_robot_runs(install):
    share = install / 'ea_nav' / 'share' / 'ea_nav'
    assert (install / 'ea_nav/share/ament_index/resource_index/packages/ea_nav').is_file()
    assert (share / 'package.xml').is_file()
    assert (share / 'launch' / 'ea_nav.launch.py').read_text() == (
        ROOT / 'launch' / 'ea_nav.launch.py'
    ).read_text()
    for robot in ('turtlebot3_burger', 'turtlebot4', 'go2'):
        assert (share / 'config' / f'{robot}.yaml').is_file(), robot
    assert (share / 'config' / 'ea_nav.rviz').is_file()
    assert (share / 'config' / 'foxglove' / 'ea_nav_layout.json').is_file()
    executables = ('ea_nav_node', 'ea_nav_lifecycle_node', 'ea_nav_sim_bridge', 'ea_nav_go2_relay')
    for executable in (*executables, 'ea-nav-replay'):
        path = install / 'ea_nav' / 'lib' / 'ea_nav' / executable
        assert path.is_file() and os.access(path, os.X_OK), executable
    site = next((install / 'ea_nav' / 'lib').glob('python3*/site-packages'))
    assert list((site / 'ea_nav_core' / 'checkpoints').glob('*.safetensors'))
    assert (site / 'ea_nav_ros' / 'drivers.py').is_file()  # imported by the launch file


def _installed_env(install: Path) -> dict[str, str]:
    """The environment ``. install/setup.sh`` gives (AMENT_PREFIX_PATH, PYTHONPATH, PATH)."""
    script = f'. "{install}/setup.sh" && env -0'
    env = {**os.environ, 'AMENT_PREFIX_PATH': str(PREFIX)}
    out = subprocess.run(['sh', '-c', script], env=env, capture_output=True, check=True).stdout
    pairs = (item.split('=', 1) for item in out.decode().split('\0') if '=' in item)
    return {k: v for k, v in pairs} | {
        'ROS_DOMAIN_ID': str(DOMAIN),
        'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
        'PYTHONUNBUFFERED': '1',
    }


def test_installed_node_runs_from_the_install_space_over_dds(install):
    env = _installed_env(install)
    python = str(PREFIX / 'bin' / 'python')  # the interpreter colcon wrote into the scripts
    where = subprocess.run(
        [python, '-c', 'import ea_nav_ros.node as m; print(m.__file__)'],
        env=env,
        cwd=install,  # not the checkout: python -c puts the working directory on sys.path
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    assert where.startswith(str(install)), f'imported from {where}, not the install space'
    share = install / 'ea_nav' / 'share' / 'ea_nav'
    node = install / 'ea_nav' / 'lib' / 'ea_nav' / 'ea_nav_node'
    config = share / 'config' / 'turtlebot4.yaml'
    proc = subprocess.Popen(
        [str(node), '--ros-args', '--params-file', str(config)],
        env=env,
        cwd=install,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        with ros_session(DOMAIN) as (context, executor, start):
            probe = Node('install_probe', context=context)
            commands, statuses = [], []
            probe.create_subscription(Twist, 'cmd_vel', commands.append, 10)
            probe.create_subscription(
                DiagnosticArray,
                '/diagnostics',
                lambda m: statuses.extend(s.name for s in m.status),
                10,
            )
            executor.add_node(probe)
            start()
            assert wait_for(lambda: len(commands) >= 3, 60.0), 'installed node never commanded'
            assert all((c.linear.x, c.angular.z) == (0.0, 0.0) for c in commands)  # no inputs
            # diagnostics come once a second (and on changes): wait for one
            assert wait_for(lambda: any('ea_nav' in name for name in statuses), 5.0), statuses
            n = len(commands)
            proc.send_signal(signal.SIGINT)
            _, err = proc.communicate(timeout=30.0)
            assert proc.returncode == 0, err[-2000:]
            assert wait_for(lambda: len(commands) > n, 2.0), 'no final zero after SIGINT'
            assert 'Traceback' not in err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
