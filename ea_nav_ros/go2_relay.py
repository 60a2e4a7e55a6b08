"""ea_nav_go2_relay: ea_nav's cmd_vel to a Unitree Go2 driver, with a stop that really stops.

A zero Twist does not stop a Go2 on the two ROS 2 drivers people run:

- go2_ros2_sdk (abizovnuralem): its cmd_vel handler
  (``application/services/robot_control_service.py``, ``handle_cmd_vel``) sends a Move only
  ``if x != 0.0 or y != 0.0 or z != 0.0``: an all-zero Twist is dropped and the dog keeps its
  last velocity. It subscribes Twist on ``cmd_vel_out`` (the output of its twist_mux, whose
  input is ``cmd_vel``; reliable, depth 10) and ``go2_interfaces/msg/WebRtcReq`` on
  ``webrtc_req``, which forwards ``api_id`` to the dog's ``rt/api/sport/request``.
- unitree_ros2 (Unitree's own, CycloneDDS): no cmd_vel at all; sport mode is driven by
  ``unitree_api/msg/Request`` on ``/api/sport/request`` (``header.identity.api_id`` 1008 Move
  with JSON ``{"x": vx, "y": vy, "z": vyaw}``, 1003 StopMove), as its ``SportClient`` does.

So this relay reads ea_nav's command (remap ea_nav's ``cmd_vel`` to ``ea_nav/cmd_vel``; the
launch file does with ``driver:=go2_ros2_sdk`` or ``driver:=unitree_ros2``) and sends

================  ===========================================  =============================
driver            non-zero command                              zero command / no command
================  ===========================================  =============================
go2_ros2_sdk      Twist on ``cmd_vel`` (twist_mux, so the       WebRtcReq ``api_id`` 1003
                  joystick keeps priority)                      (StopMove) on ``webrtc_req``
unitree_ros2      Request ``api_id`` 1008 (Move) on             Request ``api_id`` 1003
                  ``/api/sport/request``                        (StopMove)
================  ===========================================  =============================

StopMove is sent on every change to zero and when no command came for ``input_timeout`` s
(ea_nav died or was stopped), then ``stop_repeats`` (3) more times ``stop_repeat_period`` s
apart, in case one is lost; then the relay is quiet (the remote or a joystick can drive).
Parameters: ``driver`` (``go2_ros2_sdk``), ``input_stamped`` (false: ea_nav's Twist; true:
TwistStamped), ``input_timeout`` (0.5 s), ``stop_repeat_period`` (0.5 s), ``stop_repeats``
(3). Test it with the dog on its stand and the remote's emergency stop at hand.
"""

from __future__ import annotations

import json
import math
import sys
import time
from dataclasses import dataclass

import rclpy
from geometry_msgs.msg import Twist, TwistStamped
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node

from ea_nav_ros.params import double_descriptor, integer_descriptor, plain_descriptor
from ea_nav_ros.spinning import spin

__all__ = [
    'API_MOVE',
    'API_STOP_MOVE',
    'DRIVERS',
    'Go2Relay',
    'RelayLogic',
    'main',
]

API_STOP_MOVE = 1003  # Unitree sport API ids (unitree_ros2 ros2_sport_client.h, go2_ros2_sdk)
API_MOVE = 1008
SPORT_TOPIC = 'rt/api/sport/request'  # the dog-side topic go2_ros2_sdk forwards WebRtcReq to
DRIVERS = ('go2_ros2_sdk', 'unitree_ros2')
NODE_NAME = 'ea_nav_go2_relay'
INPUT_TOPIC = 'ea_nav/cmd_vel'


@dataclass(frozen=True)
class Out:
    """What to send: ``stop`` (StopMove) or a move (vx [m/s], vyaw [rad/s])."""

    stop: bool
    vx: float = 0.0
    vyaw: float = 0.0


class RelayLogic:
    """The relay's decisions without ROS: commands and the clock in, what to send out.

    A stop (a zero or non-finite command, or silence for ``input_timeout_s``) sends StopMove
    at once and then ``stop_repeats`` more times, ``stop_repeat_s`` apart, in case one is lost;
    after that the relay stays quiet, so a joystick (twist_mux) can drive the dog again."""

    def __init__(self, input_timeout_s: float, stop_repeat_s: float, stop_repeats: int = 3):
        self.input_timeout_s, self.stop_repeat_s = float(input_timeout_s), float(stop_repeat_s)
        self.stop_repeats = int(stop_repeats)
        self._last_input_s: float | None = None
        self._last_stop_s: float | None = None
        self._repeats_left = 0
        self._moving = False

    def command(self, vx: float, vyaw: float, now_s: float) -> Out | None:
        self._last_input_s = now_s
        if not (math.isfinite(vx) and math.isfinite(vyaw)) or (vx == 0.0 and vyaw == 0.0):
            if self._moving or self._last_stop_s is None:
                return self._stop(now_s)
            return self._repeat(now_s)
        self._moving = True
        return Out(False, float(vx), float(vyaw))

    def tick(self, now_s: float) -> Out | None:
        """Called periodically: StopMove when the input went silent or a repeat is due."""
        silent = self._last_input_s is None or now_s - self._last_input_s > self.input_timeout_s
        if silent and self._moving:
            return self._stop(now_s)
        if not self._moving:
            return self._repeat(now_s)
        return None

    def _repeat(self, now_s: float) -> Out | None:
        if self._last_stop_s is None or self._repeats_left <= 0:
            return None
        if now_s - self._last_stop_s >= self.stop_repeat_s:
            self._repeats_left -= 1
            self._last_stop_s = now_s
            return Out(True)
        return None

    def _stop(self, now_s: float) -> Out:
        self._moving, self._last_stop_s = False, now_s
        self._repeats_left = self.stop_repeats
        return Out(True)


def go2_ros2_sdk_stop():
    """go2_interfaces/msg/WebRtcReq: StopMove to the dog's sport service."""
    from go2_interfaces.msg import WebRtcReq

    return WebRtcReq(id=0, topic=SPORT_TOPIC, api_id=API_STOP_MOVE, parameter='', priority=0)


def unitree_request(out: Out):
    """unitree_api/msg/Request: StopMove, or Move with the SportClient's JSON."""
    from unitree_api.msg import Request

    request = Request()
    if out.stop:
        request.header.identity.api_id = API_STOP_MOVE
    else:
        request.header.identity.api_id = API_MOVE
        request.parameter = json.dumps({'x': out.vx, 'y': 0.0, 'z': out.vyaw})
    return request


class Go2Relay(Node):
    """The relay node (module docstring); ``sent`` keeps what went out, for tests."""

    def __init__(self, **node_kwargs) -> None:
        super().__init__(NODE_NAME, **node_kwargs)
        string, boolean = ParameterType.PARAMETER_STRING, ParameterType.PARAMETER_BOOL
        driver = self.declare_parameter(
            'driver',
            'go2_ros2_sdk',
            plain_descriptor(f'Go2 driver: one of {DRIVERS}.', string, read_only=True),
        ).value
        if driver not in DRIVERS:
            raise ValueError(f'parameter driver: {driver!r} is not one of {DRIVERS}')
        stamped = self.declare_parameter(
            'input_stamped',
            False,
            plain_descriptor('Input is TwistStamped (ea_nav cmd_vel_stamped).', boolean, True),
        ).value
        timeout = self.declare_parameter(
            'input_timeout',
            0.5,
            double_descriptor('No command for this long [s] sends StopMove.', 0.05, 10.0),
        ).value
        repeat = self.declare_parameter(
            'stop_repeat_period',
            0.5,
            double_descriptor('StopMove is resent this often [s] while stopped.', 0.05, 10.0),
        ).value
        repeats = self.declare_parameter(
            'stop_repeats',
            3,
            integer_descriptor('StopMove resends after a stop.', 0, 100, read_only=True),
        ).value
        self.driver = driver
        self.logic = RelayLogic(timeout, repeat, repeats)
        self.sent: list[Out] = []
        if driver == 'go2_ros2_sdk':
            from go2_interfaces.msg import WebRtcReq

            self._twist_pub = self.create_publisher(Twist, 'cmd_vel', 10)
            self._stop_pub = self.create_publisher(WebRtcReq, 'webrtc_req', 10)
        else:
            from unitree_api.msg import Request

            self._request_pub = self.create_publisher(Request, '/api/sport/request', 10)
        self.create_subscription(TwistStamped if stamped else Twist, INPUT_TOPIC, self._on_cmd, 10)
        self.create_timer(0.05, self._on_timer)
        self.get_logger().info(
            f'Go2 relay for {driver}: {INPUT_TOPIC} -> '
            + (
                'cmd_vel (moves), webrtc_req StopMove (stops)'
                if driver == 'go2_ros2_sdk'
                else '/api/sport/request Move / StopMove'
            )
        )

    def _on_cmd(self, msg) -> None:
        twist = getattr(msg, 'twist', msg)
        self._send(self.logic.command(twist.linear.x, twist.angular.z, time.monotonic()))

    def _on_timer(self) -> None:
        self._send(self.logic.tick(time.monotonic()))

    def _send(self, out: Out | None) -> None:
        if out is None:
            return
        self.sent.append(out)
        if self.driver == 'unitree_ros2':
            self._request_pub.publish(unitree_request(out))
        elif out.stop:
            self._stop_pub.publish(go2_ros2_sdk_stop())
        else:
            twist = Twist()
            twist.linear.x, twist.angular.z = out.vx, out.vyaw
            self._twist_pub.publish(twist)

    def stop_now(self) -> None:
        """A final StopMove (shutdown)."""
        self._send(Out(True))


def main(args=None) -> int:
    rclpy.init(args=args)
    try:
        node = Go2Relay()
    except ValueError as exc:
        print(f'{NODE_NAME}: {exc}', file=sys.stderr)
        rclpy.try_shutdown()
        return 1
    return spin(node, num_threads=1, before_shutdown=node.stop_now)


if __name__ == '__main__':
    sys.exit(main())
