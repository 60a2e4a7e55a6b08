"""The ea_nav node in-process over Fast DDS: a fake robot driver publishes, cmd_vel comes back.

Domain 41. The node runs a seeded untrained tiny checkpoint made once for this module: its
commands are non-zero whatever the scene, so these tests check the node's plumbing and safety
rules, not what the shipped checkpoint has learnt (test_node_process.py starts the shipped one).
"""

from __future__ import annotations

import contextlib
import math
import time

import pytest
from nav_msgs.msg import Odometry, Path
from policy_doubles import ForwardPolicy
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Image
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for
from visualization_msgs.msg import MarkerArray

from ea_nav_core.policy import Policy
from ea_nav_ros.node import EANavNode

pytestmark = pytest.mark.ros
DOMAIN = 41
PERIOD_S = 0.1  # control_rate_hz 10 (the default)
HISTORY_S = 0.8  # tiny preset: k = 4 frames 0.2 s apart -> history full after 0.6 s


UNTRAINED: dict[str, str] = {}


@pytest.fixture(scope='module', autouse=True)
def _untrained_checkpoint(tmp_path_factory):
    UNTRAINED['path'] = make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))
    yield
    UNTRAINED.clear()


@contextlib.contextmanager
def running_node(
    params: dict | None = None, *, policy=None, stamped: bool = False, compressed: bool = False
):
    # the look-around before driving (start_scan) has its own test below; the fake driver's
    # pose never turns, so with it on every goal would begin with a long scan
    params = {'checkpoint': UNTRAINED['path'], 'start_scan': False, **(params or {})}
    overrides = [Parameter(k, value=v) for k, v in params.items()]
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(context=context, parameter_overrides=overrides, policy=policy)
        driver = RobotDriver(context, stamped=stamped, compressed=compressed)
        executor.add_node(node)
        executor.add_node(driver.node)
        start()
        assert driver.wait_matched(), 'DDS discovery did not match the driver and the node'
        yield node, driver


def _moving(commands) -> list:
    return [c for c in commands if c[1] != 0.0 or c[2] != 0.0]


def _future(future, timeout_s: float = 5.0):
    assert wait_for(future.done, timeout_s), 'parameter service did not answer'
    return future.result()


def test_drives_with_plan_markers_and_speed_limits():
    with running_node({'max_linear_speed': 0.05, 'max_angular_speed': 0.5}) as (node, driver):
        plans, markers = [], []
        driver.node.create_subscription(Path, '/ea_nav/plan', plans.append, 10)
        driver.node.create_subscription(MarkerArray, '/ea_nav/markers', markers.append, 10)
        outputs = node.output_publishers
        assert wait_for(lambda: outputs['markers'].get_subscription_count() > 0, 5.0)
        assert wait_for(lambda: outputs['plan'].get_subscription_count() > 0, 5.0)
        driver.send_goal(3.0, 0.0)
        t0 = time.monotonic()
        assert driver.stream_until_moving(HISTORY_S + 4.0), 'no motion with inputs and a goal'
        driver.stream(0.3)
        commands = driver.commands_since(t0)
        assert len(commands) >= 5, commands  # >= 0.6 s history + 0.3 s at 10 Hz
        assert all(abs(v) <= 0.05 + 1e-9 and abs(w) <= 0.5 + 1e-9 for _, v, w in commands)
        assert plans and len(plans[-1].poses) == 8 and plans[-1].header.frame_id == 'base_link'
        assert markers and len(markers[-1].markers[0].points) == 8
        assert len(markers[-1].markers[0].colors) == 8
        # the status goes out on the tick the state changes, but reaches the driver's
        # subscription through DDS and the executor: wait for it (sensors still streaming)
        moving = ('driving', 'correcting', 'blocked')
        end = time.monotonic() + 3.0
        while driver.last_diagnostic()[3]['state'] not in moving and time.monotonic() < end:
            driver.stream(0.1)
        _, level, _, values = driver.last_diagnostic()
        assert values['state'] in moving, values
        assert level == 0 or values['state'] == 'blocked'
        assert float(values['tick_latency_s']) > 0.0
        assert values['embodiment_m'] == '0.138 0.178 0.192 0.010'


def test_new_goal_starts_with_a_scan_in_place_that_start_scan_turns_off():
    # the untrained plan creeps (score < 0.7 of the limit): the node looks around first
    with running_node({'start_scan': True, 'max_angular_speed': 1.2}) as (_, driver):
        client = AsyncParameterClient(driver.node, 'ea_nav')
        assert client.wait_for_services(timeout_sec=5.0)
        driver.send_goal(3.0, 0.0)
        t0 = time.monotonic()
        assert driver.stream_until_moving(2.0), 'no command after the goal'
        driver.stream(0.5)
        turning = _moving(driver.commands_since(t0))
        assert len(turning) >= 3 and all(
            v == 0.0 and w == pytest.approx(0.75 * 1.2) for _, v, w in turning
        ), turning[:5]
        assert driver.last_diagnostic()[3]['state'] == 'scanning'
        off = _future(client.set_parameters([Parameter('start_scan', value=False)]))
        assert off.results[0].successful, off.results[0].reason
        t1 = time.monotonic()
        driver.stream(HISTORY_S + 1.0)
        after = driver.commands_since(t1 + 0.2)
        assert any(v != 0.0 for _, v, _ in after), 'start_scan off: the plan is not driven'
        assert driver.last_diagnostic()[3]['state'] != 'scanning'


def test_missing_then_stale_depth_stops_within_one_period_and_resumes():
    with running_node({'sensor_timeout': 0.3}) as (_, driver):
        driver.send_goal(3.0, 0.0)
        driver.stream(0.4, depth=False)
        _, level, message, _ = driver.last_diagnostic()
        assert level == 1 and 'camera/depth/image_rect_raw missing' in message
        assert not _moving(driver.commands)
        assert driver.stream_until_moving(HISTORY_S + 4.0)
        last_depth = time.monotonic()
        driver.stream(0.9, depth=False)
        stop_by = last_depth + 0.3 + PERIOD_S + 0.1  # timeout + one period + scheduling slack
        late = [c for c in driver.commands_since(stop_by)]
        assert late and not _moving(late), f'commands after the depth went stale: {late[:3]}'
        # the status goes out when the cause appears, not every tick: look from the last depth
        messages = [m for _, _, m, _ in driver.diagnostics_since(last_depth)]
        assert any('camera/depth/image_rect_raw stale' in m for m in messages), messages[-1:]
        # the policy refills its frame history first (HISTORY_S)
        assert driver.stream_until_moving(HISTORY_S + 4.0), 'no motion with fresh depth again'


def test_malformed_inputs_and_a_burst_leave_the_node_alive(capfd):
    with running_node() as (node, driver):
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(HISTORY_S + 4.0)
        bad = Image(height=64, width=64, encoding='bogus9', step=192, data=bytes(64 * 192))
        bad.header.stamp = driver.node.get_clock().now().to_msg()
        t_bad = time.monotonic()
        driver.rgb_pub.publish(bad)  # best effort: sent again until the node reports it

        def reported() -> float | None:
            for t, _, m, _ in driver.diagnostics_since(t_bad):
                if 'camera/color/image_raw malformed' in m and 'encoding' in m:
                    return t
            return None

        while reported() is None and time.monotonic() < t_bad + 3.0:
            driver.rgb_pub.publish(bad)
            driver.stream(0.05, rgb=False)
        t_seen = reported()
        assert t_seen is not None, 'no diagnostic named the malformed RGB message'
        driver.stream(0.3, rgb=False)
        after = driver.commands_since(t_seen)
        assert after and not _moving(after), f'moving after a malformed RGB frame: {after[:3]}'
        short = Image(height=64, width=64, encoding='rgb8', step=192, data=bytes(10))
        odom = Odometry()
        odom.pose.pose.orientation.w = float('nan')
        for _ in range(1000):
            driver.rgb_pub.publish(short)
            driver.odom_pub.publish(odom)
        ticks = node.tick_count
        client = AsyncParameterClient(driver.node, 'ea_nav')
        assert client.wait_for_services(timeout_sec=5.0)
        answer = _future(client.get_parameters(['robot']))
        assert answer.values[0].string_value == 'turtlebot3_burger'
        assert driver.stream_until_moving(HISTORY_S + 4.0), 'no motion after good inputs'
        assert node.tick_count > ticks + 2
        log = capfd.readouterr().err
        assert 'malformed message on camera/color/image_raw' in log
        assert 'malformed message on odom' in log
        assert log.count('malformed message on camera/color/image_raw') < 20  # throttled


def test_embodiment_updates_through_set_parameters_take_effect_or_are_rejected():
    with running_node() as (node, driver):
        client = AsyncParameterClient(driver.node, 'ea_nav')
        assert client.wait_for_services(timeout_sec=5.0)
        ok = _future(client.set_parameters([Parameter('embodiment.length', value=0.5)]))
        assert ok.results[0].successful, ok.results[0].reason
        driver.stream(0.3)
        assert driver.last_diagnostic()[3]['embodiment_m'] == '0.500 0.178 0.192 0.010'
        rejected = {
            'embodiment.max_traversable_height': (0.3, 'max_traversable_height'),
            'embodiment.width': (-0.1, 'out of range'),
            'embodiment.height': (math.nan, 'out of range'),
            'embodiment.length': ('long', 'type'),
            'robot': ('go2', 'read-only'),
            'max_linear_speed': (math.inf, 'out of range'),
        }
        for name, (value, reason) in rejected.items():
            result = _future(client.set_parameters([Parameter(name, value=value)])).results[0]
            assert not result.successful, name
            assert reason in result.reason, (name, result.reason)
        both = _future(
            client.set_parameters_atomically(
                [
                    Parameter('embodiment.length', value=0.6),
                    Parameter('embodiment.max_traversable_height', value=0.25),
                ]
            )
        )
        assert not both.result.successful and 'below embodiment.height' in both.result.reason
        names = [
            'embodiment.length',
            'embodiment.width',
            'embodiment.height',
            'embodiment.max_traversable_height',
        ]
        values = _future(client.get_parameters(names)).values
        assert [v.double_value for v in values] == [0.5, 0.178, 0.192, 0.01]
        assert node.settings.embodiment.length == 0.5


def test_goals_in_odom_base_and_unknown_frames(capfd):
    with running_node({'goal': [2.0, 0.0]}) as (node, driver):
        driver.pose = (1.0, 2.0, math.pi / 2)  # facing +y in odom
        driver.publish(rgb=False, depth=False)
        assert wait_for(lambda: node.goal_odom is not None, 2.0)
        gx, gy = node.goal_odom  # 2 m ahead of the start pose
        assert gx == pytest.approx(1.0, abs=1e-9) and gy == pytest.approx(4.0, abs=1e-9)
        driver.send_goal(1.0, 0.0, 'base_link')  # 1 m ahead of the robot: (1, 3) in odom
        assert wait_for(lambda: abs(node.goal_odom[1] - 3.0) < 1e-9, 2.0)
        assert node.goal_odom[0] == pytest.approx(1.0, abs=1e-9)
        driver.send_goal(7.0, 7.0, 'map')
        driver.send_goal(float('nan'), 0.0, 'odom')
        time.sleep(0.3)
        assert node.goal_odom == pytest.approx((1.0, 3.0), abs=1e-9)
        client = AsyncParameterClient(driver.node, 'ea_nav')
        assert client.wait_for_services(timeout_sec=5.0)
        # [0, 1] = 1 m to the left of the start pose (1, 2, +90 deg): (0, 2) in odom
        _future(client.set_parameters([Parameter('goal', value=[0.0, 1.0])]))
        assert node.goal_odom == pytest.approx((0.0, 2.0), abs=1e-9)
        bad = _future(client.set_parameters([Parameter('goal', value=[1.0, 2.0, 3.0])]))
        assert not bad.results[0].successful and 'goal' in bad.results[0].reason
        driver.send_goal(4.0, 5.0, 'odom')
        assert wait_for(lambda: node.goal_odom == (4.0, 5.0), 2.0)
        log = capfd.readouterr().err
        assert "unknown frame 'map'" in log
        assert 'not finite' in log


def test_goal_reached_stops_and_a_new_goal_restarts():
    with running_node({'goal_tolerance': 0.25}) as (_, driver):
        driver.send_goal(0.1, 0.0)
        driver.stream(HISTORY_S + 0.3)
        assert not _moving(driver.commands)
        _, level, message, values = driver.last_diagnostic()
        assert values['state'] == 'goal_reached' and 'goal reached' in message and level == 0
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(HISTORY_S + 4.0)


def test_backwards_time_jump_resets_and_says_so(capfd):
    with running_node({'use_sim_time': True}) as (node, driver):
        clock_pub = driver.node.create_publisher(Clock, '/clock', 10)
        assert wait_for(lambda: clock_pub.get_subscription_count() > 0, 5.0)
        driver.send_goal(3.0, 0.0)

        def run(start_s: float, seconds: float) -> None:
            t = start_s
            while t < start_s + seconds:
                ns = int(t * 1e9)
                msg = Clock()
                msg.clock.sec, msg.clock.nanosec = int(ns // 10**9), int(ns % 10**9)
                clock_pub.publish(msg)
                driver.publish(stamp_ns=ns)
                time.sleep(0.02)
                t += 0.05

        run(100.0, 1.5)
        ticks = node.tick_count
        assert ticks >= 5, 'the node did not tick on /clock'
        t_jump = time.monotonic()
        run(50.0, 1.5)
        messages = [m for _, _, m, _ in driver.diagnostics_since(t_jump)]
        jumps = [
            float(m.split('clock jumped back ')[1].split(' s')[0])
            for m in messages
            if 'clock jumped back' in m
        ]
        assert len(jumps) == 1 and 50.0 < jumps[0] < 52.0, messages[:2]  # ~101.45 s -> 50 s
        assert driver.last_diagnostic()[3]['time_jumps'] == '1'
        assert node.tick_count > ticks
        assert 'policy history, RGB/depth sync and odometry reset' in capfd.readouterr().err


class StallingPolicy:
    """The real policy; ``stall_s`` > 0 makes the next steps hang that long (a stuck model)."""

    def __init__(self) -> None:
        self.policy = Policy.load(UNTRAINED['path'])
        self.stall_s = 0.0
        self.stall_started: float | None = None

    def reset(self) -> None:
        self.policy.reset()

    def step(self, *args, **kwargs):
        if self.stall_s > 0.0:
            if self.stall_started is None:
                self.stall_started = time.monotonic()
            time.sleep(self.stall_s)
        return self.policy.step(*args, **kwargs)


def test_watchdog_publishes_zero_on_time_when_a_tick_overruns():
    policy = StallingPolicy()
    params = {'watchdog_factor': 2.0}  # deadline 0.2 s at 10 Hz
    with running_node(params, policy=policy) as (node, driver):
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(HISTORY_S + 4.0)
        policy.stall_s = 0.8
        driver.stream(1.2)
        policy.stall_s = 0.0
        started = policy.stall_started
        assert started is not None
        after = driver.commands_since(started)
        assert after and after[0][1:] == (0.0, 0.0)
        delay = after[0][0] - started
        assert delay < 0.2 + 0.15, f'watchdog zero came {delay:.3f} s after the stall began'
        assert not _moving(driver.commands_since(started)[:3])
        messages = [m for _, _, m, _ in driver.diagnostics_since(started)]
        assert any('overran its deadline' in m for m in messages)
        assert any('its command was dropped' in m for m in messages)
        assert driver.stream_until_moving(HISTORY_S + 4.0), 'no recovery after the stall'


def test_no_feasible_correction_means_no_forward_motion():
    # Every plan is risky (clearance threshold 5 m) and no bin can exceed tau = 1.
    params = {'risk_threshold': 5.0, 'correction_threshold': 1.0}
    with running_node(params) as (_, driver):
        driver.send_goal(3.0, 0.0)
        end = time.monotonic() + HISTORY_S + 2.0
        while (
            time.monotonic() < end
            and len([d for d in driver.diagnostics if d[3].get('state') == 'blocked']) < 3
        ):
            driver.stream(0.1)
        assert all(v <= 0.0 for _, v, _ in driver.commands)
        blocked = [d for d in driver.diagnostics if d[3].get('state') == 'blocked']
        assert all(float(d[3]['cmd.linear_x_mps']) == 0.0 for d in blocked)
        assert 'no feasible correction' in blocked[-1][2]


def test_twist_stamped_output_from_compressed_rgb():
    params = {'cmd_vel_stamped': True, 'rgb_compressed': True}
    with running_node(params, stamped=True, compressed=True) as (node, driver):
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(HISTORY_S + 4.0)
        assert set(driver.stamped_frames) == {'base_link'}
        assert node.received_count('camera/color/image_raw/compressed') > 5


def test_correction_threshold_defaults_to_the_checkpoints_calibrated_tau(tmp_path):
    import torch

    from ea_nav_core.model import EANav, EANavConfig
    from ea_nav_core.model.checkpoint import save_checkpoint

    torch.manual_seed(0)
    calibrated = tmp_path / 'calibrated.safetensors'
    save_checkpoint(
        EANav(EANavConfig.preset('tiny')),
        calibrated,
        extra_metadata={'correction_threshold': '0.7'},
    )
    with ros_session(DOMAIN) as (context, executor, _):
        node = EANavNode(
            context=context, parameter_overrides=[Parameter('checkpoint', value=str(calibrated))]
        )
        executor.add_node(node)
        assert node.settings.correction_threshold == pytest.approx(0.7)
        assert node.get_parameter('correction_threshold').value == pytest.approx(0.7)
        explicit = EANavNode(
            context=context,
            parameter_overrides=[
                Parameter('checkpoint', value=str(calibrated)),
                Parameter('correction_threshold', value=0.3),
            ],
        )
        executor.add_node(explicit)
        assert explicit.settings.correction_threshold == 0.3


def test_depth_guard_holds_back_a_drive_into_a_wall_seen_in_depth():
    # a wall 2 cm in front of the camera (over the front edge) and a plan that drives at it
    # with no risk predicted: no forward motion leaves the guard, and /diagnostics says why;
    # with depth_guard false the plan goes out
    import numpy as np

    with running_node(policy=ForwardPolicy()) as (_, driver):
        driver.depth = np.full_like(driver.depth, 0.02)
        driver.send_goal(3.0, 0.0)
        end = time.monotonic() + 3.0
        while time.monotonic() < end and not [
            d for d in driver.diagnostics if d[3].get('state') == 'guarded'
        ]:
            driver.stream(0.1)
        guarded = [d for d in driver.diagnostics if d[3].get('state') == 'guarded']
        assert guarded, driver.commands[-5:]
        assert 'depth guard' in guarded[-1][2]
        assert float(guarded[-1][3]['cmd.linear_x_mps']) <= 0.0, guarded[-1]
        driver.stream(0.5)
        assert all(v <= 0.0 for _, v, _ in driver.commands)
    with running_node({'depth_guard': False}, policy=ForwardPolicy()) as (_, driver):
        driver.depth = np.full_like(driver.depth, 0.02)
        driver.send_goal(3.0, 0.0)
        assert driver.stream_until_moving(3.0)
        driver.stream(0.3)
        assert max(v for _, v, _ in driver.commands) >= 0.2  # the plan, up to the speed limit
        assert not [d for d in driver.diagnostics if d[3].get('state') == 'guarded']
