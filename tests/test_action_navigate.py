"""The node's nav2_msgs/action/NavigateToPose server, driven by a real rclpy ActionClient.

Domain 46. A fake driver streams sensors (the untrained checkpoint moves whatever it sees);
the client sends goals to /ea_nav/navigate_to_pose (the default name, private so it never
meets Nav2's bt_navigator on navigate_to_pose) and reads feedback and results.
"""

from __future__ import annotations

import contextlib
import threading
import time

import pytest
from action_msgs.msg import GoalStatus
from nav2_msgs.action import NavigateToPose
from rclpy.action import ActionClient
from rclpy.parameter import Parameter
from test_node_support import RobotDriver, make_untrained_checkpoint, ros_session, wait_for

from ea_nav_ros.navigate_action import ERROR_GOAL_TRANSFORMATION, ERROR_NONE, ERROR_UNKNOWN

pytestmark = pytest.mark.ros
DOMAIN = 46
ACTION = '/ea_nav/navigate_to_pose'


@pytest.fixture(scope='module')
def untrained(tmp_path_factory) -> str:
    return make_untrained_checkpoint(tmp_path_factory.mktemp('checkpoint'))


class Streamer:
    """The driver's sensors at 15 Hz on a thread, until stopped."""

    def __init__(self, driver: RobotDriver) -> None:
        self.driver, self.running = driver, threading.Event()
        self.depth = True  # False: depth stops (goes stale)
        self.running.set()
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        while self.running.is_set():
            self.driver.publish(depth=self.depth)
            time.sleep(1 / 15)

    def stop(self) -> None:
        self.running.clear()
        self.thread.join(timeout=2.0)


@contextlib.contextmanager
def navigation(untrained: str, **params):
    from ea_nav_ros.node import EANavNode

    overrides = [Parameter('checkpoint', value=untrained)]
    # the fake driver never turns: no look-around (start_scan) before each goal
    overrides += [Parameter(k, value=v) for k, v in {'start_scan': False, **params}.items()]
    closers = []  # the client goes once the executor has stopped (ros_session)
    with ros_session(DOMAIN, closers=closers) as (context, executor, start):
        node = EANavNode(context=context, parameter_overrides=overrides)
        driver = RobotDriver(context)
        client = ActionClient(driver.node, NavigateToPose, ACTION)
        closers.append(client.destroy)
        executor.add_node(node)
        executor.add_node(driver.node)
        start()
        assert driver.wait_matched(), 'DDS discovery did not match the driver and the node'
        assert client.wait_for_server(timeout_sec=10.0), 'no NavigateToPose server'
        streamer = Streamer(driver)
        try:
            yield node, driver, client, streamer
        finally:
            streamer.stop()


def _goal(x: float, y: float, frame: str = 'odom') -> NavigateToPose.Goal:
    goal = NavigateToPose.Goal()
    goal.pose.header.frame_id = frame
    goal.pose.pose.position.x, goal.pose.pose.position.y = float(x), float(y)
    goal.pose.pose.orientation.w = 1.0
    return goal


def _done(future, timeout_s: float = 10.0):
    assert wait_for(future.done, timeout_s), 'the action server did not answer'
    return future.result()


def _send(client, goal, feedback: list | None = None):
    handle = _done(client.send_goal_async(goal, feedback_callback=feedback and feedback.append))
    assert handle.accepted
    return handle


def test_feedback_then_cancel_stops_within_one_period(untrained):
    with navigation(untrained) as (node, driver, client, _):
        feedback: list = [None]  # truthy list: _send appends to it
        handle = _send(client, _goal(3.0, 0.0), feedback)
        t0 = time.monotonic()
        assert wait_for(lambda: len(feedback) > 6, 5.0), 'fewer than 6 feedbacks in 5 s'
        assert wait_for(lambda: any(c[1] != 0.0 for c in driver.commands_since(t0)), 5.0), (
            'the robot did not move towards the action goal'
        )
        last = feedback[-1].feedback
        assert last.current_pose.header.frame_id == 'odom'
        assert abs(last.distance_remaining - 3.0) < 1e-3  # the driver's pose stays at the origin
        assert last.navigation_time.sec + last.navigation_time.nanosec * 1e-9 > 0.0
        cancel = _done(handle.cancel_goal_async())
        t_cancel = time.monotonic()
        assert len(cancel.goals_canceling) == 1
        result = _done(handle.get_result_async())
        assert result.status == GoalStatus.STATUS_CANCELED
        time.sleep(0.5)
        after = driver.commands_since(t_cancel + 0.1)  # one control period
        assert after and all(c[1:] == (0.0, 0.0) for c in after), after[:3]
        assert node.goal_odom is None


def test_preemption_arrival_and_goal_pose_supersede(untrained):
    with navigation(untrained) as (node, driver, client, _):
        first = _send(client, _goal(3.0, 0.0))
        second = _send(client, _goal(0.1, 0.0))  # inside goal_tolerance 0.25: reached
        r1 = _done(first.get_result_async())
        assert r1.status == GoalStatus.STATUS_ABORTED
        assert r1.result.error_code == ERROR_UNKNOWN and 'preempted' in r1.result.error_msg
        r2 = _done(second.get_result_async())
        assert r2.status == GoalStatus.STATUS_SUCCEEDED
        assert (r2.result.error_code, r2.result.error_msg) == (ERROR_NONE, '')
        third = _send(client, _goal(2.0, 1.0))
        time.sleep(0.3)
        driver.send_goal(4.0, 0.0)  # a goal_pose replaces the action's
        r3 = _done(third.get_result_async())
        assert r3.status == GoalStatus.STATUS_ABORTED and 'goal_pose' in r3.result.error_msg
        assert wait_for(lambda: node.goal_odom == (4.0, 0.0), 2.0)


def test_goals_sent_back_to_back_each_get_a_result(untrained):
    """Two goals sent without waiting for the first's acceptance, twelve times. The server's
    callbacks are reentrant, so the second can be accepted before the first one's execute
    callback has run; the first must still end (preempted, or reached if it ran first), never
    be left without a result (a CI run found it so)."""
    with navigation(untrained) as (_node, _driver, client, _):
        for i in range(12):
            sent = [client.send_goal_async(_goal(0.05 + 0.01 * k, 0.0)) for k in (0, 1)]
            handles = [_done(f) for f in sent]
            assert all(h.accepted for h in handles)
            results = [_done(h.get_result_async()) for h in handles]
            for r in results:
                preempted = (
                    r.status == GoalStatus.STATUS_ABORTED and 'preempted' in r.result.error_msg
                )
                assert r.status == GoalStatus.STATUS_SUCCEEDED or preempted, (i, r)
            assert any(r.status == GoalStatus.STATUS_SUCCEEDED for r in results), i


def test_unusable_goal_and_no_progress_abort_with_reasons(untrained):
    """A goal that cannot be used is aborted with its reason and leaves the running goal
    alone (it once preempted it first); the running one then aborts for lack of progress."""
    params = {'use_tf': False, 'action_abort_timeout': 0.6}
    with navigation(untrained, **params) as (node, _driver, client, streamer):
        handle = _send(client, _goal(3.0, 0.0))
        running = handle.get_result_async()
        assert wait_for(lambda: node.goal_odom == (3.0, 0.0), 2.0)
        bad = _done(_send(client, _goal(1.0, 0.0, frame='map')).get_result_async())
        assert bad.status == GoalStatus.STATUS_ABORTED
        assert bad.result.error_code == ERROR_GOAL_TRANSFORMATION
        assert 'map' in bad.result.error_msg and 'TF is off' in bad.result.error_msg
        time.sleep(0.3)
        assert not running.done(), 'the unusable goal ended the running one'
        assert node.goal_odom == (3.0, 0.0)
        streamer.depth = False  # depth goes stale: the robot cannot go on
        result = _done(running)
        assert result.status == GoalStatus.STATUS_ABORTED
        assert 'no progress' in result.result.error_msg
        assert 'camera/depth/image_rect_raw' in result.result.error_msg


def test_action_and_goal_topic_can_be_switched_off(untrained):
    from ea_nav_ros.node import EANavNode

    overrides = [
        Parameter('checkpoint', value=untrained),
        Parameter('action_name', value=''),
        Parameter('goal_topic', value=''),
    ]
    with ros_session(DOMAIN) as (context, executor, start):
        node = EANavNode(context=context, parameter_overrides=overrides)
        executor.add_node(node)
        start()
        assert node._action is None
        # this node's own entities (the DDS graph of the domain may still list the servers
        # of earlier tests' nodes for a while)
        subscribed = {sub.topic_name for sub in node.subscriptions}
        assert subscribed and not any(name.endswith('goal_pose') for name in subscribed)
        published = {pub.topic_name for pub in node.publishers}
        assert published and not any('_action' in name for name in published), published
        assert not any(type(w).__name__ == 'ActionServer' for w in node.waitables)
