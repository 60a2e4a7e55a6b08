"""The managed (lifecycle) ea_nav node, so that nav2_lifecycle_manager can bring it up.

``EANavLifecycleNode`` is ``EANavNode`` on an rclpy ``LifecycleNode`` (console entry
``ea_nav_lifecycle_node``, node name ``ea_nav``; launch with ``managed:=true``). It is built
unconfigured: only the node and its lifecycle services exist. The transitions call the plain
node's own steps, so both run the same roles (params, startup, inputs, decision, outputs, ...):

==============  ===========================================================================
transition      what happens
==============  ===========================================================================
configure       ``EANavNode._configure``: parameters, the checkpoint, subscriptions,
                publishers, TF, the action server, timers. Inactive: the timers' gate is
                closed and commands are held, so nothing is published on cmd_vel
activate        the policy history and the watchdog start afresh, the gate opens: commanding
deactivate      the gate closes (a running tick is waited for), one zero command, held again
cleanup         every subscription, publisher, timer, service and action server made by
                configure is destroyed, the decoder thread ends, the model is freed.
                Parameters stay declared with their current values (as in Nav2's nodes)
shutdown        a final zero command if configured (nothing on cmd_vel after it), then as
                cleanup
==============  ===========================================================================

nav2_lifecycle_manager: list ``ea_nav`` in its ``node_names``; this node creates no bond (bondpy
is not on PyPI), so give that manager ``bond_timeout: 0.0``.
"""

from __future__ import annotations

import gc
import os
import sys

from ea_nav_ros import shutdown

if __name__ == '__main__' or os.path.basename(sys.argv[0]) == 'ea_nav_lifecycle_node':
    shutdown.install()  # Ctrl-C is answered from the first line on (ea_nav_ros.shutdown)

import rclpy
from rclpy.exceptions import ParameterUninitializedException
from rclpy.lifecycle import LifecycleNode, LifecycleState, TransitionCallbackReturn
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from ea_nav_ros.node import EANavNode
from ea_nav_ros.spinning import TimerGate, spin, startup_failed
from ea_nav_ros.startup import StartupError
from msg_adapters import topics

__all__ = ['EANavLifecycleNode', 'main']

_KINDS = ('publishers', 'subscriptions', 'timers', 'services', 'clients', 'waitables')


class EANavLifecycleNode(EANavNode, LifecycleNode):
    """The ea_nav node, managed. ``policy``: as ``EANavNode``'s (None: configure loads the
    ``checkpoint`` parameter; an object is kept across cleanup)."""

    MANAGED = True

    def __init__(self, *, policy=None, **node_kwargs) -> None:
        self._given_policy = policy
        self._configured = False
        self._base_entities: dict[str, list] = {}
        super().__init__(**node_kwargs)  # EANavNode with MANAGED: no configure yet
        self.lifecycle_transitions: list[str] = []  # what happened, in order (tests, logs)

    # ------------------------------------------------------------------ transitions
    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._base_entities = {kind: list(getattr(self, kind)) for kind in _KINDS}
        try:
            self._configure(self._given_policy)
        except StartupError as exc:
            self.get_logger().error(f'configure failed: {exc}')
            self._destroy_configured()
            return TransitionCallbackReturn.FAILURE
        self._configured = True
        return self._done('configure')

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        with self._lock:
            self._reset_policy = True  # frames seen while inactive are not this drive's
            self._watchdog.reset(self._watchdog_now() if self._wall_watchdog else None)
        with self._cmd_lock:
            self._held = False
        self._timer_gate = TimerGate()  # open: the control tick and the watchdog run
        self._status.force()
        return self._done('activate')

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._close_gate()
        self.publish_zero('deactivated: zero velocity, no command until activate', hold=True)
        return self._done('deactivate')

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._destroy_configured()
        return self._done('cleanup')

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._configured:
            self._close_gate()
            self.stop_for_shutdown()
            self._destroy_configured()
        return self._done('shutdown')

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        if self._configured:  # back to unconfigured, as after cleanup, with the robot stopped
            self._close_gate()
            self.publish_zero('lifecycle error: zero velocity', hold=True)
            self._destroy_configured()
        return TransitionCallbackReturn.SUCCESS

    # ------------------------------------------------------------------ helpers
    def declare_parameter(self, name, value=None, descriptor=None, ignore_override=False):
        """As Node's; a parameter declared by an earlier configure keeps its current value."""
        if self.has_parameter(name):
            try:
                return self.get_parameter(name)
            except ParameterUninitializedException:  # declared without a value (``goal``)
                return Parameter(name)
        return super().declare_parameter(name, value, descriptor, ignore_override)

    def _done(self, transition: str) -> TransitionCallbackReturn:
        self.lifecycle_transitions.append(transition)
        self.get_logger().info(f'lifecycle: {transition} done')
        return TransitionCallbackReturn.SUCCESS

    def _close_gate(self) -> None:
        """No tick or watchdog call after this one returns (a running one is waited for)."""
        if not self._timer_gate.stop(2.0):
            self.get_logger().error('a control tick is still running after 2 s')

    def _destroy_configured(self) -> None:
        """Undo configure: the entities it made, the decoder thread, the model."""
        if hasattr(self, '_timer_gate'):
            self._close_gate()
        if hasattr(self, '_decoder'):
            self._decoder.close(1.0)
        for kind in _KINDS:
            keep = {id(e) for e in self._base_entities.get(kind, ())}
            for entity in [e for e in getattr(self, kind) if id(e) not in keep]:
                self._destroy(kind, entity)
        self.remove_on_set_parameters_callback(self._validate_parameters)
        self.remove_post_set_parameters_callback(self._apply_parameters)
        self._policy = None
        self._configured = False
        gc.collect()
        torch = sys.modules.get('torch')
        if torch is not None and torch.cuda.is_available():
            torch.cuda.empty_cache()

    def _destroy(self, kind: str, entity) -> None:
        if kind == 'waitables':  # the NavigateToPose server (rclpy.action.ActionServer)
            if hasattr(entity, 'destroy'):
                entity.destroy()
            if entity in self.waitables:
                self.remove_waitable(entity)
            return
        destroy = {
            'publishers': self.destroy_publisher,
            'subscriptions': self.destroy_subscription,
            'timers': self.destroy_timer,
            'services': self.destroy_service,
            'clients': self.destroy_client,
        }[kind]
        destroy(entity)


def main(args=None) -> int:
    """Console entry ``ea_nav_lifecycle_node``: unconfigured until a lifecycle manager (or
    ``ros2 lifecycle set /ea_nav configure``) drives it. Exit code 0 on Ctrl-C or SIGTERM (a
    final zero first when configured), 1 when the node cannot be created."""
    signals = shutdown.install()
    signals.enter(shutdown.Phase.STARTING)
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
        node = EANavLifecycleNode()
        signals.enter(shutdown.Phase.RUNNING)
    except (StartupError, ValueError) as exc:
        return startup_failed(topics.NODE_NAME, exc)
    except KeyboardInterrupt:
        rclpy.try_shutdown()
        return 0

    def final_zero() -> None:
        signals.enter(shutdown.Phase.STOPPING)
        if node._configured:
            node.stop_for_shutdown()  # first: no tick can publish after it
            node.stop(timeout_s=1.0)

    return spin(node, num_threads=3, before_shutdown=final_zero, stop=signals.requested)


if __name__ == '__main__':
    sys.exit(main())
