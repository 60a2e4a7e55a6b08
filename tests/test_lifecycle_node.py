"""The managed ea_nav node (issue 11, item 4) driven through its real lifecycle services.

Domain 62. ``EANavLifecycleNode`` runs in-process with the seeded untrained checkpoint (it
commands motion in any scene once its history is full); a client node calls
``/ea_nav/change_state`` and ``/ea_nav/get_state`` (lifecycle_msgs) over Fast DDS, as
nav2_lifecycle_manager or ``ros2 lifecycle set`` would. What is asserted is what a robot would
see on cmd_vel: nothing before configure or while inactive, motion once active, a zero on
deactivate and nothing after it, a final zero on shutdown; and that cleanup really takes the
I/O down and configure can build it again.
"""

from __future__ import annotations

import time

import pytest
from lifecycle_msgs.msg import State, Transition
from lifecycle_msgs.srv import ChangeState, GetState
from rclpy.parameter import Parameter
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for

from ea_nav_ros.lifecycle_node import EANavLifecycleNode

pytestmark = pytest.mark.ros
DOMAIN = 62


@pytest.fixture(scope='module')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))


class Manager:
    """The lifecycle client a lifecycle manager is: ChangeState and GetState calls."""

    def __init__(self, node) -> None:
        self.change = node.create_client(ChangeState, '/ea_nav/change_state')
        self.get = node.create_client(GetState, '/ea_nav/get_state')
        assert self.change.wait_for_service(timeout_sec=10.0), 'no /ea_nav/change_state'
        assert self.get.wait_for_service(timeout_sec=10.0), 'no /ea_nav/get_state'

    @staticmethod
    def _call(client, request, timeout_s: float = 60.0):
        future = client.call_async(request)
        assert wait_for(future.done, timeout_s), f'{client.srv_name} did not answer'
        return future.result()

    def transition(self, transition_id: int) -> bool:
        return self._call(
            self.change, ChangeState.Request(transition=Transition(id=transition_id))
        ).success

    def state(self) -> int:
        return self._call(self.get, GetState.Request()).current_state.id


def _moving(commands) -> list:
    return [c for c in commands if c[1:] != (0.0, 0.0)]


def test_configure_activate_deactivate_cleanup_shutdown_over_the_lifecycle_services(untrained):
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavLifecycleNode(
            context=context, parameter_overrides=[Parameter('checkpoint', value=untrained)]
        )
        driver = RobotDriver(context)
        executor.add_node(node)
        executor.add_node(driver.node)
        start()
        manager = Manager(driver.node)
        cmd_vel_publishers = lambda: driver.node.count_publishers('/cmd_vel')  # noqa: E731

        # unconfigured: no I/O at all
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert cmd_vel_publishers() == 0 and not node.has_parameter('checkpoint')
        driver.stream(0.5)
        assert driver.commands == []

        # configure: checkpoint loaded, I/O declared, still no command
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert manager.state() == State.PRIMARY_STATE_INACTIVE
        assert node._policy is not None
        assert wait_for(lambda: cmd_vel_publishers() == 1, 5.0), 'configure made no cmd_vel'
        assert driver.wait_matched(), 'the inputs were not subscribed on configure'
        driver.send_goal(3.0, 0.0)
        driver.stream(1.5)  # long enough to fill the history and drive, were it active
        assert driver.commands == [], 'an inactive node published on cmd_vel'
        assert node.tick_count == 0

        # activate: drives on the synthetic inputs
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert manager.state() == State.PRIMARY_STATE_ACTIVE
        assert driver.stream_until_moving(6.0), 'no motion once active'

        # deactivate: one zero, then nothing, whatever the inputs do
        t_request = time.monotonic()
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)
        t_answer = time.monotonic()
        assert manager.state() == State.PRIMARY_STATE_INACTIVE
        driver.stream(1.0)
        after = driver.commands_since(t_request)
        zeros = [c for c in after if c[1:] == (0.0, 0.0)]
        assert zeros, 'deactivate sent no zero command'
        assert not [c for c in after if c[0] > zeros[-1][0]], 'commands after the zero'
        assert not _moving(c for c in after if c[0] > t_answer), 'moving after deactivate'
        ticks = node.tick_count
        driver.stream(0.5)
        assert node.tick_count == ticks, 'the control tick runs while inactive'

        # activate again: motion again (history and watchdog start afresh)
        assert manager.transition(Transition.TRANSITION_ACTIVATE)
        assert driver.stream_until_moving(6.0), 'no motion after the second activate'
        assert manager.transition(Transition.TRANSITION_DEACTIVATE)

        # cleanup: the model and the I/O are gone; configure builds them again
        assert manager.transition(Transition.TRANSITION_CLEANUP)
        assert manager.state() == State.PRIMARY_STATE_UNCONFIGURED
        assert node._policy is None
        assert wait_for(lambda: cmd_vel_publishers() == 0, 5.0), 'cleanup left cmd_vel'
        assert wait_for(lambda: driver.rgb_pub.get_subscription_count() == 0, 5.0)
        assert node.get_parameter('checkpoint').value == untrained  # still declared
        assert manager.transition(Transition.TRANSITION_CONFIGURE)
        assert wait_for(lambda: cmd_vel_publishers() == 1, 5.0)
        assert driver.wait_matched()

        # shutdown from inactive: a final zero, nothing after it
        n = len(driver.commands)
        assert manager.transition(Transition.TRANSITION_INACTIVE_SHUTDOWN)
        assert manager.state() == State.PRIMARY_STATE_FINALIZED
        assert wait_for(lambda: len(driver.commands) > n, 2.0), 'no final zero on shutdown'
        assert driver.commands[n][1:] == (0.0, 0.0)
        driver.stream(0.3)
        assert len(driver.commands) == n + 1
        assert node.lifecycle_transitions == [
            'configure',
            'activate',
            'deactivate',
            'activate',
            'deactivate',
            'cleanup',
            'configure',
            'shutdown',
        ]


def test_the_launch_file_and_the_package_start_the_lifecycle_node_with_managed_true():
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    launch = (root / 'launch' / 'ea_nav.launch.py').read_text()
    assert "'managed': (\n        'false'," in launch
    assert "LIFECYCLE_NODE = 'ea_nav_lifecycle_node'" in launch
    assert "if arg('managed').lower() != 'true' else LIFECYCLE_NODE" in launch
    assert (
        "'ea_nav_lifecycle_node = ea_nav_ros.lifecycle_node:main'"
        in (root / 'setup.py').read_text()
    )
    assert '<exec_depend>lifecycle_msgs</exec_depend>' in (root / 'package.xml').read_text()
