"""ea_nav_go2_relay: the exact messages a Go2 driver receives when ea_nav moves and stops.

Domain 48. Fake drivers subscribe what go2_ros2_sdk and unitree_ros2 subscribe (Twist on
cmd_vel into its twist_mux and go2_interfaces/msg/WebRtcReq on webrtc_req; unitree_api/msg/
Request on /api/sport/request); the real ea_nav node, remapped to ea_nav/cmd_vel as the launch
file does, drives them through the relay.
"""

from __future__ import annotations

import contextlib
import json
import threading

from geometry_msgs.msg import Twist
from go2_interfaces.msg import WebRtcReq
from rclpy.node import Node
from rclpy.parameter import Parameter
from test_node_support import make_untrained_checkpoint, ros_session, wait_for
from unitree_api.msg import Request

from ea_nav_ros.go2_relay import API_MOVE, API_STOP_MOVE, Go2Relay, Out, RelayLogic

DOMAIN = 48


def test_logic_stops_on_zero_silence_and_repeats_a_few_times():
    logic = RelayLogic(input_timeout_s=0.5, stop_repeat_s=0.2, stop_repeats=2)
    assert logic.tick(0.0) is None  # nothing ever sent: nothing to stop yet
    assert logic.command(0.0, 0.0, 0.0) == Out(True)  # the first command is a stop
    assert logic.command(0.3, 0.1, 0.1) == Out(False, 0.3, 0.1)
    assert logic.command(0.0, 0.0, 0.2) == Out(True)
    assert logic.command(0.0, 0.0, 0.3) is None  # the repeat is not due yet
    assert logic.tick(0.41) == Out(True)
    assert logic.tick(0.62) == Out(True)
    assert logic.tick(0.9) is None and logic.tick(5.0) is None  # quiet after 2 repeats
    assert logic.command(0.2, 0.0, 6.0) == Out(False, 0.2, 0.0)
    assert logic.tick(6.4) is None
    assert logic.tick(6.6) == Out(True)  # silent for more than 0.5 s while moving
    assert logic.command(float('nan'), 0.0, 7.0) == Out(True)  # not finite: a stop (repeat)


class FakeGo2Driver:
    """What go2_ros2_sdk's driver and twist_mux subscribe, or unitree_ros2's sport service."""

    def __init__(self, node: Node, driver: str) -> None:
        self.lock = threading.Lock()
        self.received: list = []
        record = self._record
        if driver == 'go2_ros2_sdk':
            node.create_subscription(Twist, 'cmd_vel', record, 10)
            node.create_subscription(WebRtcReq, 'webrtc_req', record, 10)
        else:
            node.create_subscription(Request, '/api/sport/request', record, 10)

    def _record(self, msg) -> None:
        with self.lock:
            self.received.append(msg)

    def since(self, i: int) -> list:
        with self.lock:
            return list(self.received[i:])

    def count(self) -> int:
        with self.lock:
            return len(self.received)


@contextlib.contextmanager
def relay_session(driver: str):
    with ros_session(DOMAIN) as (context, executor, start):
        relay = Go2Relay(
            context=context,
            parameter_overrides=[Parameter('driver', value=driver)],
        )
        side = Node('fake_go2', context=context)
        fake = FakeGo2Driver(side, driver)
        ea_nav_out = side.create_publisher(Twist, 'ea_nav/cmd_vel', 10)
        executor.add_node(relay)
        executor.add_node(side)
        start()
        assert wait_for(lambda: ea_nav_out.get_subscription_count() > 0, 5.0)
        yield relay, fake, ea_nav_out


def _twist(v: float, w: float) -> Twist:
    msg = Twist()
    msg.linear.x, msg.angular.z = v, w
    return msg


def test_go2_ros2_sdk_moves_by_twist_and_stops_by_stopmove_never_a_zero_twist():
    with relay_session('go2_ros2_sdk') as (_relay, fake, ea_nav_out):
        mark = fake.count()
        ea_nav_out.publish(_twist(0.4, -0.2))
        assert wait_for(lambda: any(isinstance(m, Twist) for m in fake.since(mark)), 5.0)
        moves = [m for m in fake.since(mark) if isinstance(m, Twist)]
        assert (moves[0].linear.x, moves[0].angular.z) == (0.4, -0.2)
        mark = fake.count()
        ea_nav_out.publish(_twist(0.0, 0.0))
        assert wait_for(lambda: any(isinstance(m, WebRtcReq) for m in fake.since(mark)), 5.0)
        stop = next(m for m in fake.since(mark) if isinstance(m, WebRtcReq))
        assert (stop.api_id, stop.topic, stop.parameter, stop.id) == (
            1003,
            'rt/api/sport/request',
            '',
            0,
        )
        assert all(not isinstance(m, Twist) for m in fake.since(mark)), 'a zero Twist went out'
        # moving, then ea_nav goes silent: StopMove without any command
        ea_nav_out.publish(_twist(0.2, 0.0))
        assert wait_for(lambda: isinstance(fake.since(0)[-1], Twist), 5.0)
        mark = fake.count()
        assert wait_for(lambda: any(isinstance(m, WebRtcReq) for m in fake.since(mark)), 3.0)


def test_unitree_ros2_gets_sport_move_and_stopmove_requests():
    with relay_session('unitree_ros2') as (_relay, fake, ea_nav_out):
        mark = fake.count()
        ea_nav_out.publish(_twist(0.3, 0.5))
        assert wait_for(
            lambda: any(m.header.identity.api_id == API_MOVE for m in fake.since(mark)), 5.0
        )
        move = next(m for m in fake.since(mark) if m.header.identity.api_id == API_MOVE)
        assert json.loads(move.parameter) == {'x': 0.3, 'y': 0.0, 'z': 0.5}
        mark = fake.count()
        ea_nav_out.publish(_twist(0.0, 0.0))
        assert wait_for(
            lambda: any(m.header.identity.api_id == API_STOP_MOVE for m in fake.since(mark)), 5.0
        )
        stop = next(m for m in fake.since(mark) if m.header.identity.api_id == API_STOP_MOVE)
        assert stop.parameter == '' and len(stop.binary) == 0


def test_ea_nav_without_a_goal_stops_a_go2_through_the_relay(tmp_path):
    from ea_nav_ros.node import EANavNode

    with ros_session(DOMAIN) as (context, executor, start):
        relay = Go2Relay(context=context)
        node = EANavNode(
            context=context,
            parameter_overrides=[
                Parameter('checkpoint', value=make_untrained_checkpoint(tmp_path)),
                Parameter('robot', value='go2'),
            ],
            cli_args=['--ros-args', '-r', 'cmd_vel:=ea_nav/cmd_vel'],  # as the launch file
        )
        side = Node('fake_go2', context=context)
        fake = FakeGo2Driver(side, 'go2_ros2_sdk')
        for n in (relay, node, side):
            executor.add_node(n)
        start()
        # no sensors, no goal: ea_nav commands zero every tick; the dog gets StopMove
        assert wait_for(lambda: any(isinstance(m, WebRtcReq) for m in fake.since(0)), 10.0)
        assert not any(isinstance(m, Twist) for m in fake.since(0))
        assert all(m.api_id == API_STOP_MOVE for m in fake.since(0))
