"""ea-nav-replay: drive the real ea_nav node from a recording and record what it publishes.

``ea-nav-replay IN --out OUT [--params-file FILE] [--rgb-topic T] [--depth-topic T]
[--info-topic T] [--odom-topic T] [--goal-topic T] [--topic ROLE=T ...] [--topics-yaml FILE]
[--realtime] [--json FILE] [--ros-args ...]``

IN is anything ``msg_adapters.bags.open_bag`` reads: a rosbag2 directory (MCAP or sqlite3), a
bare ``.mcap``/``.db3``, a ROS 1 ``.bag`` (or a directory of split ``.bag`` files). Every
message of the bag is read (so damage anywhere is found), but only the topics that feed one of
the node's inputs are typed: a topic of a type nobody here has installed (``tf2_msgs``, a
custom message) is read as bytes and skipped. The role flags map a bag topic onto a node input
(``--rgb-topic /oakd/rgb/image_raw``; an RGB topic of type CompressedImage switches the node to
``rgb_compressed``); ``--topic ROLE=TOPIC`` and ``--topics-yaml`` are the same as for training
(``msg_adapters.bag_topics``). The used messages are converted to rclpy messages
(``ea_nav_ros.cdr``; ROS 1 messages to their Jazzy types first) and published under the node's
names through DDS, on the recording's clock (/clock, the node runs with ``use_sim_time``).
Before it starts, the replay says which of the node's inputs the bag lacks and which of its
topics look like camera topics under other names. The node runs in this process in its own
MultiThreadedExecutor thread; a second node publishes the bag and records the node's outputs
(cmd_vel, ~/plan, ~/markers, /diagnostics), which are written to OUT (rosbag2 MCAP) at the sim
time they were published. A summary (ticks, commands, stops, corrections, latency) is printed.

The node's look-around before each goal (``start_scan``) is off in a replay: a recording is
open loop, its robot never turns for the scan, so the scan would spin out its tick limits and
the commands after it would answer frames of a robot that did not turn. ``--ros-args -p
start_scan:=true`` turns it back on.

Deterministic mode (the default) makes every control tick happen at a defined sim time after its
data has arrived: the control timer fires on the grid k * P of its period P (anchored at sim
time 0, when it was created), so /clock is stepped to the midpoints t_k = (k + 1/2) P; between two
steps the messages whose log time lies in (t_(k-1), t_k] are published one at a time, each
waited for until the node has counted it, and after each step the replay waits until the
node has completed the tick and its outputs have arrived. The same bag and parameters therefore
give the same commands. ``--realtime`` publishes at the recording's pace instead, without waits.

Exit codes: 0 done; 1 the node could not start or the replay stalled; 2 the input is damaged
(corrupt or truncated: OUT holds the outputs for the part that could be read); 3 bad command
line, or IN is not a bag that can be opened (an empty directory, an unreadable file; the reason
is printed), or OUT cannot be created (checked before anything runs); 4 the replay ran to the
end but the bag lacks a required input of the node (RGB, depth or odometry), so every command
was zero (OUT holds them).

``python -m ea_nav_ros.replay --make-golden`` replays every bag under ``bags/`` and writes
``tests/golden/<bag>.json``, which ``tests/test_replay_golden.py`` compares against.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rclpy
from rclpy.context import Context
from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from ea_nav_ros.cdr import CdrError, cdr_to_rclpy, rclpy_message_class
from ea_nav_ros.node import EANavNode
from ea_nav_ros.qos import QUIET_PUB, QUIET_SUB
from ea_nav_ros.spinning import SpinThread, wait_until
from ea_nav_ros.startup import StartupError
from msg_adapters import bag_topics, ns_to_stamp, topics
from msg_adapters.bags import (
    METADATA_PREFIX,
    BagDamagedError,
    BagError,
    BagWriter,
    bag_metadata,
    open_bag,
)

__all__ = ['ReplayError', 'ReplayResult', 'golden_record', 'input_report', 'main', 'replay']

REPO_ROOT = Path(__file__).resolve().parents[1]
GOLDEN_DIR = REPO_ROOT / 'tests' / 'golden'
BAGS_DIR = REPO_ROOT / 'bags'
_ACK_TIMEOUT_S = 1.0  # per try; a best-effort message not counted by then is sent again
_ACK_TRIES = 3
_TICK_TIMEOUT_S = 20.0
_DISCOVERY_TIMEOUT_S = 10.0
_OUTPUT_TYPES = {
    'cmd_vel': None,  # Twist or TwistStamped, decided by the node's cmd_vel_stamped
    'plan': topics.MESSAGE_TYPES[topics.TOPIC_PLAN],
    'markers': topics.MESSAGE_TYPES[topics.TOPIC_MARKERS],
    'diagnostics': topics.MESSAGE_TYPES[topics.TOPIC_DIAGNOSTICS],
}


class ReplayError(RuntimeError):
    """The replay could not run (node did not start, did not tick, outputs did not arrive)."""


@dataclass
class ReplayResult:
    bag: str
    ticks: int = 0
    messages_in: int = 0
    commands: list[tuple[int, float, float]] = field(default_factory=list)  # (ns, v, w)
    states: list[str] = field(default_factory=list)
    corrections: list[str] = field(default_factory=list)  # per tick: 'none' or degrees
    tick_latencies_s: list[float] = field(default_factory=list)
    outputs: dict[str, int] = field(default_factory=dict)  # topic -> messages recorded
    damage: str | None = None  # why the input could not be read to its end
    checkpoint_sha256: str = ''
    messages_read: int = 0  # every message of the bag, used or not
    missing_inputs: list[str] = field(default_factory=list)  # required node inputs not in it
    notes: list[str] = field(default_factory=list)  # what the bag lacks / looks like, warnings

    @property
    def stops(self) -> int:
        return sum(1 for _, v, w in self.commands if v == 0.0 and w == 0.0)

    @property
    def moving(self) -> int:
        return len(self.commands) - self.stops

    @property
    def corrected(self) -> int:
        """Ticks whose command came from a corrected (rotated) plan."""
        return sum(1 for s in self.states if s == 'correcting')

    def summary(self) -> str:
        lat = np.asarray(self.tick_latencies_s, dtype=np.float64)
        latency = (
            f'tick latency median {np.median(lat) * 1e3:.1f} ms, '
            f'p99 {np.percentile(lat, 99) * 1e3:.1f} ms'
            if lat.size
            else 'no latency'
        )
        states: dict[str, int] = {}
        for s in self.states:
            states[s] = states.get(s, 0) + 1
        text = (
            f'{self.bag}: {self.messages_read} messages read, {self.messages_in} published to '
            f'the node, {self.ticks} ticks, '
            f'{len(self.commands)} commands ({self.moving} moving, {self.stops} stops), '
            f'{self.corrected} corrections, {latency}; states {states}; '
            f'outputs {self.outputs}'
        )
        if self.missing_inputs:
            text += f'; BAG LACKS INPUTS: {", ".join(self.missing_inputs)}'
        if self.damage:
            text += f'; INPUT DAMAGED: {self.damage}'
        return text


# node input (relative name) -> the role in msg_adapters.bag_topics; required ones stop the robot
_INPUT_ROLES = {
    topics.TOPIC_RGB: 'rgb',
    topics.TOPIC_RGB_COMPRESSED: 'rgb_compressed',
    topics.TOPIC_DEPTH: 'depth',
    topics.TOPIC_CAMERA_INFO: 'info',
    topics.TOPIC_ODOM: 'odom',
    topics.TOPIC_GOAL: 'goal',
}
_REQUIRED_ROLES = ('rgb', 'depth', 'odom')  # rgb: or rgb_compressed, whichever the node reads


def input_report(
    bag_topics_types: dict[str, str], overrides: dict[str, str], rgb_compressed: bool
) -> tuple[dict[str, str], list[str], list[str]]:
    """({bag topic: node input name}, [missing required inputs], [notes for the user]).

    Notes say which inputs are missing, which topics were given but do not fit, and which bag
    topics look like camera topics under other names (with the flag that would use them).
    """
    roles, problems = bag_topics.resolve_roles(bag_topics_types, overrides)
    rgb_role = 'rgb_compressed' if rgb_compressed else 'rgb'
    node_name = {role: name for name, role in _INPUT_ROLES.items()}
    mapping = {}
    for role, topic in roles.items():
        if role in ('rgb', 'rgb_compressed') and role != rgb_role:
            continue
        if role in node_name:
            mapping[topic] = node_name[role]
    missing = []
    for role in _REQUIRED_ROLES:
        role = rgb_role if role == 'rgb' else role
        if role not in roles:
            missing.append(f'{node_name[role]} ({" or ".join(bag_topics.ROLE_TYPES[role])})')
    notes = [f'topic map: {p}' for p in problems]
    if missing:
        notes.append(
            'the bag lacks these inputs of the node, so it will only publish zero commands: '
            + ', '.join(missing)
        )
        camera = bag_topics.camera_like_topics(bag_topics_types, used=mapping)
        if camera:
            notes.append(
                'topics that look like camera topics: '
                + ', '.join(camera)
                + ' (map them with --rgb-topic / --depth-topic / --info-topic)'
            )
        else:
            notes.append('no topic of the bag looks like a camera topic')
    return mapping, missing, notes


def _read_bag(
    path: Path, mapping: dict[str, str]
) -> tuple[list[tuple[str, str, int, object]], int, str | None]:
    """(messages for the node, messages read, damage note): every message of the bag is read
    as bytes; those of `mapping`'s topics become (node topic, msgtype, log ns, rclpy message).

    A used message that does not deserialise counts as damage at that point, like a broken
    chunk. Other topics are never typed, whatever their type.
    """
    messages: list[tuple[str, str, int, object]] = []
    damage = None
    read = 0
    try:
        with open_bag(path) as bag:
            for topic, msgtype, stamp_ns, data in bag.iter_raw():
                read += 1
                node_topic = mapping.get(topic)
                if node_topic is None:
                    continue
                try:
                    msg = cdr_to_rclpy(msgtype, bag.ros2_cdr(topic, data))
                except (CdrError, BagError) as exc:
                    raise BagDamagedError(
                        f'message {read} on {topic} at log time {stamp_ns} ns does not '
                        f'deserialise: {exc}'
                    ) from exc
                messages.append((node_topic, msgtype, stamp_ns, msg))
    except BagDamagedError as exc:
        damage = ' '.join(str(exc).split())
    return messages, read, damage


class _Driver:
    """The replay's own node: publishes the bag and /clock, records the ea_nav outputs."""

    def __init__(self, context: Context, ea_nav: EANavNode, bag_topics: dict[str, str]) -> None:
        self.node = Node('ea_nav_replay', context=context)
        self._lock = threading.Lock()
        self.sim_now_ns = 0
        self.recorded: list[tuple[int, int, str, str, bytes]] = []  # (ns, seq, topic, type, cdr)
        self.counts: dict[str, int] = {}
        # no QoS event handlers (see ea_nav_ros.qos: they make rclpy executors spin here)
        quiet = QUIET_PUB
        self.clock_pub = self.node.create_publisher(Clock, topics.TOPIC_CLOCK, 10, **quiet)
        self.publishers = {}
        for topic, msgtype in bag_topics.items():
            self.publishers[topic] = self.node.create_publisher(
                rclpy_message_class(msgtype), topic, 10, **quiet
            )
        reliable = QoSProfile(
            history=QoSHistoryPolicy.KEEP_LAST,
            depth=1000,
            reliability=QoSReliabilityPolicy.RELIABLE,
        )
        stamped = ea_nav.settings.cmd_vel_stamped
        self.output_topics: dict[str, str] = {}
        for key, publisher in ea_nav.output_publishers.items():
            msgtype = _OUTPUT_TYPES[key] or (
                'geometry_msgs/msg/TwistStamped' if stamped else 'geometry_msgs/msg/Twist'
            )
            name = publisher.topic_name
            self.output_topics[key] = name
            self.counts[name] = 0
            self.node.create_subscription(
                rclpy_message_class(msgtype),
                name,
                lambda data, n=name, t=msgtype: self._record(n, t, data),
                reliable,
                raw=True,
                **QUIET_SUB,
            )

    def _record(self, topic: str, msgtype: str, data: bytes) -> None:
        with self._lock:
            self.recorded.append((self.sim_now_ns, len(self.recorded), topic, msgtype, data))
            self.counts[topic] += 1

    def count(self, key: str) -> int:
        with self._lock:
            return self.counts[self.output_topics[key]]

    def set_clock(self, ns: int) -> None:
        with self._lock:
            self.sim_now_ns = ns
        self.clock_pub.publish(Clock(clock=ns_to_stamp(int(ns))))


def _checkpoint_sha256(path: str) -> str:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except OSError:
        return ''


def replay(
    bag_path: str | Path,
    out_path: str | Path | None,
    *,
    params_file: str | None = None,
    ros_args: list[str] | None = None,
    deterministic: bool = True,
    policy=None,
    topic_map: dict[str, str] | None = None,
) -> ReplayResult:
    """Replay ``bag_path`` through a fresh in-process ea_nav node; write outputs to ``out_path``.

    ``ros_args``: extra node arguments after ``--ros-args`` (``-p goal:=[2.0,0.0]``, ``-r``);
    they come after the replay's own ``-p start_scan:=false`` and so can turn it back on.
    ``topic_map``: {role: bag topic} (``msg_adapters.bag_topics``). ``policy``: optional
    stand-in for the checkpoint's policy (tests). Raises BagError when the bag cannot be
    opened at all, StartupError when the node cannot start and ReplayError when it stalls;
    input damage is reported in ``result.damage`` after the readable part was replayed and
    written, missing inputs in ``result.missing_inputs``.
    """
    bag_path = Path(bag_path)
    with open_bag(bag_path) as bag:  # the index: topics, types, span (BagError if no bag)
        types = dict(bag.topics)
        span = (bag.start_ns, bag.end_ns)
        warnings = list(bag.warnings)
    result = ReplayResult(bag=bag_path.name, notes=list(warnings))
    cli_args = ['--ros-args']
    if params_file:
        cli_args += ['--params-file', str(params_file)]
    # open loop: the recorded robot never turns for the look-around, so it is off unless the
    # caller's own -p start_scan:=true (after this one, so it wins) asks for it
    cli_args += ['-p', 'start_scan:=false']
    cli_args += list(ros_args or [])
    roles, _ = bag_topics.resolve_roles(types, topic_map)
    if topic_map and 'rgb' in topic_map and 'rgb_compressed' in roles:
        cli_args += ['-p', 'rgb_compressed:=true']  # the RGB topic given is compressed
    session = _Session()
    try:
        ea_nav = session.start_node(policy, cli_args)
        mapping, result.missing_inputs, notes = input_report(
            types, dict(topic_map or {}), ea_nav.settings.rgb_compressed
        )
        result.notes += notes
        resolved = {relative: name for name, relative in ea_nav.input_topics.items()}
        mapping = {bag: resolved.get(node, node) for bag, node in mapping.items()}
        for note in result.notes:
            print(f'ea-nav-replay: {note}', file=sys.stderr)
        messages, result.messages_read, result.damage = _read_bag(bag_path, mapping)
        result.messages_in = len(messages)
        session.start_driver(messages)
        result.checkpoint_sha256 = _checkpoint_sha256(ea_nav.settings.checkpoint)
        driver = session.driver
        if deterministic:
            _run_deterministic(ea_nav, driver, messages, span)
        else:
            _run_realtime(driver, messages)
        commands_published = ea_nav.commands_published
        if not wait_until(lambda: driver.count('cmd_vel') >= commands_published, 5.0):
            raise ReplayError(
                f'only {driver.count("cmd_vel")} of {commands_published} '
                'commands arrived at the recorder'
            )
        result.ticks = ea_nav.tick_count
    finally:
        recorded = session.close()
    _collect(result, recorded, session.driver)
    if out_path is not None:
        _write_outputs(Path(out_path), recorded, bag_path)
    return result


class _Session:
    """One rclpy context with the ea_nav node and the replay's driver, each spinning on an
    executor of its own in a thread."""

    def __init__(self) -> None:
        self.context = Context()
        # No rclpy signal handler: Ctrl-C raises KeyboardInterrupt and close() cleans up.
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.ea_nav: EANavNode | None = None
        self.driver: _Driver | None = None
        self._spinners: list[SpinThread] = []

    def start_node(self, policy, cli_args: list[str]) -> EANavNode:
        """Create the ea_nav node (not spinning yet: its timer waits for /clock anyway)."""
        self.ea_nav = EANavNode(
            policy=policy,
            context=self.context,
            cli_args=cli_args,
            parameter_overrides=[
                Parameter('use_sim_time', value=True),
                Parameter('diagnostic_period', value=0.0),  # a status per tick, recorded
            ],
            watchdog_clock='node',  # the replay steps /clock tick by tick (issue 13)
        )
        return self.ea_nav

    def start_driver(self, messages) -> None:
        """Create the driver for `messages`' topics, spin both nodes, wait for discovery."""
        bag_topics = {}
        for topic, msgtype, _, _ in messages:
            bag_topics.setdefault(topic, msgtype)
        self.driver = _Driver(self.context, self.ea_nav, bag_topics)
        node_executor = MultiThreadedExecutor(num_threads=3, context=self.context)
        node_executor.add_node(self.ea_nav)
        driver_executor = SingleThreadedExecutor(context=self.context)
        driver_executor.add_node(self.driver.node)
        self._spinners = [SpinThread(e).start() for e in (node_executor, driver_executor)]
        _wait_for_graph(self.ea_nav, self.driver)

    def close(self) -> list:
        """Stop the node, shut everything down; returns what the driver recorded."""
        if self.ea_nav is not None:
            self.ea_nav.stop()
        for spinner in self._spinners:
            spinner.stop()  # every spin loop ends before any executor is shut down
        for spinner in self._spinners:
            spinner.close()
        recorded = list(self.driver.recorded) if self.driver is not None else []
        if self.driver is not None:
            self.driver.node.destroy_node()
        if self.ea_nav is not None:
            self.ea_nav.destroy_node()
        rclpy.try_shutdown(context=self.context)
        return recorded


def _wait_for_graph(ea_nav: EANavNode, driver: _Driver) -> None:
    """Wait until DDS discovery matched every publisher with its subscriber."""
    inputs = _subscribed(ea_nav)
    needed = [
        (f'{pub.topic_name} -> ea_nav', pub)
        for pub in driver.publishers.values()
        if pub.topic_name in inputs
    ]
    needed.append(('/clock -> ea_nav', driver.clock_pub))
    needed += [
        (f'ea_nav -> recorder {p.topic_name}', p) for p in ea_nav.output_publishers.values()
    ]
    for what, publisher in needed:
        if not wait_until(
            lambda p=publisher: p.get_subscription_count() > 0, _DISCOVERY_TIMEOUT_S, poll_s=0.01
        ):
            raise ReplayError(
                f'DDS discovery did not match {what} within '
                f'{_DISCOVERY_TIMEOUT_S} s (ROS_DOMAIN_ID / loopback set-up?)'
            )


def _subscribed(ea_nav: EANavNode) -> dict[str, str]:
    """Resolved topic name -> the node's relative input name, for the topics it counts."""
    return dict(ea_nav.input_topics)


def _run_deterministic(ea_nav: EANavNode, driver: _Driver, messages, span=(None, None)) -> None:
    """Tick over the published messages' span; with none of the node's inputs in the bag, over
    the bag's own span `span` (start, end ns), so the node is seen answering with zeros."""
    if messages:
        start_ns, end_ns = messages[0][2], messages[-1][2]
    elif span[0] is not None:
        start_ns, end_ns = span
    else:
        return
    period = ea_nav.control_period_ns
    half = period // 2
    # First tick: the grid midpoint at or before the first message, and never before P + P/2
    # (the timer, created at sim time 0, first fires at P).
    first = max(((start_ns - half) // period) * period + half, period + half)
    counted = _subscribed(ea_nav)
    index = 0
    tick_time = first
    ticks_done = ea_nav.tick_count
    while True:
        while index < len(messages) and messages[index][2] <= tick_time:
            _publish_acked(ea_nav, driver, counted, messages[index])
            index += 1
        driver.set_clock(tick_time)
        ticks_done += 1
        if not wait_until(lambda n=ticks_done: ea_nav.tick_count >= n, _TICK_TIMEOUT_S):
            raise ReplayError(
                f'the node did not tick at sim time {tick_time * 1e-9:.3f} s '
                f'within {_TICK_TIMEOUT_S} s'
            )
        published = ea_nav.commands_published
        if not wait_until(
            lambda n=published: driver.count('cmd_vel') >= n and driver.count('diagnostics') >= n,
            5.0,
        ):
            raise ReplayError(
                'the outputs of the tick at sim time '
                f'{tick_time * 1e-9:.3f} s did not reach the recorder'
            )
        if index >= len(messages) and tick_time >= end_ns:
            return
        tick_time += period


def _publish_acked(ea_nav: EANavNode, driver: _Driver, counted: dict[str, str], item) -> None:
    topic, _, _, msg = item
    publisher = driver.publishers[topic]
    resolved = publisher.topic_name
    if resolved not in counted:
        publisher.publish(msg)
        return
    relative = counted[resolved]
    before = ea_nav.received_count(relative)
    for _ in range(_ACK_TRIES):
        publisher.publish(msg)
        if wait_until(lambda: ea_nav.received_count(relative) > before, _ACK_TIMEOUT_S):
            return
    raise ReplayError(f'the node did not receive a message on {resolved} after {_ACK_TRIES} tries')


def _run_realtime(driver: _Driver, messages) -> None:
    if not messages:
        return
    start_ns = messages[0][2]
    wall_start = time.monotonic()
    for topic, _, stamp_ns, msg in messages:
        delay = (stamp_ns - start_ns) * 1e-9 - (time.monotonic() - wall_start)
        if delay > 0:
            time.sleep(delay)
        driver.set_clock(stamp_ns)
        driver.publishers[topic].publish(msg)
    time.sleep(0.2)


def _collect(result: ReplayResult, recorded, driver: _Driver | None) -> None:
    if driver is None:
        return
    from diagnostic_msgs.msg import DiagnosticArray

    cmd_topic = driver.output_topics['cmd_vel']
    diag_topic = driver.output_topics['diagnostics']
    for stamp_ns, _, topic, msgtype, data in sorted(recorded):
        result.outputs[topic] = result.outputs.get(topic, 0) + 1
        if topic == cmd_topic:
            msg = deserialize_message(data, rclpy_message_class(msgtype))
            twist = getattr(msg, 'twist', msg)
            result.commands.append((stamp_ns, float(twist.linear.x), float(twist.angular.z)))
        elif topic == diag_topic:
            for status in deserialize_message(data, DiagnosticArray).status:
                values = {kv.key: kv.value for kv in status.values}
                if 'tick_latency_s' not in values:
                    continue  # watchdog / shutdown notices are not ticks
                result.states.append(values.get('state', ''))
                result.corrections.append(values.get('correction_deg', 'n/a'))
                result.tick_latencies_s.append(float(values['tick_latency_s']))


def _write_outputs(out: Path, recorded, bag_path: Path) -> None:
    custom = bag_metadata('ea_nav_ros.replay', replay_of=bag_path)
    with BagWriter(out, custom_data=custom) as writer:
        for stamp_ns, _, topic, msgtype, data in sorted(recorded):
            writer.write_raw(topic, msgtype, int(stamp_ns), data)


# ---------------------------------------------------------------------- golden outputs
GOLDEN_TOLERANCE = 1e-3  # m/s and rad/s: float differences between CPUs, not behaviour


def golden_record(result: ReplayResult, params_file: str | None, ros_args: list[str]) -> dict:
    """The JSON-able record a golden file holds (everything but wall-clock latencies)."""
    return {
        'bag': result.bag,
        'params_file': params_file,
        'ros_args': list(ros_args),
        'checkpoint_sha256': result.checkpoint_sha256,
        'ticks': result.ticks,
        'commands': [[ns, round(v, 6), round(w, 6)] for ns, v, w in result.commands],
        'states': result.states,
        'corrections': result.corrections,
        'damage': result.damage,
    }


def dump_record(record: dict) -> str:
    """JSON with one top-level key per line and one command per line (reviewable diffs)."""
    lines = []
    for key, value in record.items():
        if key == 'commands':
            rows = ',\n'.join(f'  {json.dumps(row)}' for row in value)
            lines.append(f'{json.dumps(key)}: [\n{rows}\n ]')
        else:
            lines.append(f'{json.dumps(key)}: {json.dumps(value)}')
    return '{\n ' + ',\n '.join(lines) + '\n}\n'


def _bag_robot(bag_dir: Path) -> str | None:
    """The robot a recording was made with (metadata.yaml custom_data ``ea_nav.robot``)."""
    import yaml

    try:
        info = yaml.safe_load((bag_dir / 'metadata.yaml').read_text())
        custom = info['rosbag2_bagfile_information'].get('custom_data') or {}
    except (OSError, KeyError, TypeError, AttributeError, yaml.YAMLError):
        return None
    robot = custom.get(f'{METADATA_PREFIX}robot')
    return str(robot) if robot else None


def default_golden_args(bag_dir: Path) -> tuple[str | None, list[str]]:
    """Parameters a golden replay uses: ``tests/golden/<bag>.params.yaml`` if present, else
    ``config/<robot>.yaml`` for the robot named in the bag's metadata, else the TurtleBot 3
    config. The bags carry their goal on goal_pose."""
    own = GOLDEN_DIR / f'{bag_dir.name}.params.yaml'
    robot_config = REPO_ROOT / 'config' / f'{_bag_robot(bag_dir) or "turtlebot3_burger"}.yaml'
    if own.is_file():
        params = own
    elif robot_config.is_file():
        params = robot_config
    else:
        params = REPO_ROOT / 'config' / 'turtlebot3_burger.yaml'
    return str(params.relative_to(REPO_ROOT)), []


def bag_directories(root: Path = BAGS_DIR) -> list[Path]:
    return sorted(p.parent for p in root.glob('*/metadata.yaml'))


def make_golden(bags: list[Path] | None = None) -> list[Path]:
    written = []
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    for bag in bags or bag_directories():
        params_file, ros_args = default_golden_args(bag)
        result = replay(bag, None, params_file=str(REPO_ROOT / params_file), ros_args=ros_args)
        print(result.summary())
        path = GOLDEN_DIR / f'{bag.name}.json'
        record = golden_record(result, params_file, ros_args)
        path.write_text(dump_record(record))
        written.append(path)
        print(f'wrote {path}')
    return written


# ---------------------------------------------------------------------- command line
def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='ea-nav-replay',
        description='Replay a bag through the ea_nav node and record its '
        'outputs. Arguments after --ros-args go to the node.',
    )
    parser.add_argument('bag', nargs='?', help='rosbag2 directory or .mcap file')
    parser.add_argument('--out', help='output rosbag2 directory (must not exist)')
    parser.add_argument(
        '--params-file',
        '--params',
        dest='params',
        help='ROS 2 params YAML (ea_nav: ros__parameters); --params is the same flag',
    )
    roles = parser.add_argument_group(
        'topic map', "which bag topic feeds which node input (default: the node's own names)"
    )
    for role, what in (
        ('rgb', 'RGB Image or CompressedImage'),
        ('depth', 'depth Image'),
        ('info', 'CameraInfo'),
        ('odom', 'Odometry'),
        ('goal', 'goal PoseStamped'),
    ):
        roles.add_argument(f'--{role}-topic', metavar='TOPIC', help=f'bag topic of the {what}')
    roles.add_argument(
        '--topic',
        action='append',
        default=[],
        metavar='ROLE=TOPIC',
        help='same as the flags above, for any role of msg_adapters.bag_topics (repeatable)',
    )
    roles.add_argument('--topics-yaml', metavar='FILE', help='YAML "topics: {role: topic}"')
    parser.add_argument(
        '--realtime', action='store_true', help='publish at the recording pace (not deterministic)'
    )
    parser.add_argument(
        '--deterministic',
        action='store_true',
        default=True,
        help='step /clock tick by tick (default)',
    )
    parser.add_argument('--json', help='also write the golden-style record of the run here')
    parser.add_argument(
        '--make-golden',
        action='store_true',
        help='replay every bag under bags/ and write tests/golden/<bag>.json',
    )
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    ros_args: list[str] = []
    if '--ros-args' in argv:
        cut = argv.index('--ros-args')
        argv, ros_args = argv[:cut], [a for a in argv[cut + 1 :] if a != '--']
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:
        return 3 if exc.code else 0
    try:
        if args.make_golden:
            make_golden([Path(args.bag)] if args.bag else None)
            return 0
        if not args.bag or not args.out:
            print('ea-nav-replay: give IN and --out OUT (see --help)', file=sys.stderr)
            return 3
        problem = _out_problem(Path(args.out)) or _topic_map_problem(args)
        if problem:
            print(f'ea-nav-replay: {problem}', file=sys.stderr)
            return 3
        if not Path(args.bag).exists():
            print(f'ea-nav-replay: input {args.bag} does not exist', file=sys.stderr)
            return 3
        result = replay(
            args.bag,
            args.out,
            params_file=args.params,
            ros_args=ros_args,
            deterministic=not args.realtime,
            topic_map=args.topic_map,
        )
    except StartupError as exc:
        print(f'ea-nav-replay: the node could not start: {exc}', file=sys.stderr)
        return 1
    except BagDamagedError as exc:
        print(f'ea-nav-replay: input {args.bag} is damaged: {exc}', file=sys.stderr)
        return 2
    except BagError as exc:
        print(f'ea-nav-replay: input {args.bag} cannot be read as a bag: {exc}', file=sys.stderr)
        return 3
    except ReplayError as exc:
        print(f'ea-nav-replay: {exc}', file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        return 130
    print(result.summary())
    print(f'outputs written to {args.out}')
    if args.json:
        Path(args.json).write_text(dump_record(golden_record(result, args.params, ros_args)))
    if result.damage:
        print(
            f'ea-nav-replay: input {args.bag} is corrupt or truncated: {result.damage}; '
            f'the outputs for the {result.messages_in} messages read were written',
            file=sys.stderr,
        )
        return 2
    if result.missing_inputs:
        print(
            f'ea-nav-replay: {args.bag} lacks required inputs of the node '
            f'({", ".join(result.missing_inputs)}): all {len(result.commands)} commands were '
            "zero; map the bag's topics with --rgb-topic / --depth-topic / --odom-topic",
            file=sys.stderr,
        )
        return 4
    return 0


def _out_problem(out: Path) -> str | None:
    """Why OUT cannot be created, checked before the replay runs (None: it can)."""
    if out.exists() or out.is_symlink():
        return f'--out {out} exists already; not overwriting'
    partial = out.with_name(out.name + '.partial')
    if partial.exists():
        return f'{partial} exists (left by an interrupted run?); remove it first'
    parent = out.parent
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        return f'--out {out}: {parent} is not a directory'
    if not os.access(parent, os.W_OK | os.X_OK):
        return f'--out {out}: cannot write in {parent}'
    return None


def _topic_map_problem(args: argparse.Namespace) -> str | None:
    """Builds ``args.topic_map`` from the role flags and --topics-yaml; the problem if any."""
    try:
        table = bag_topics.load_topic_map(args.topics_yaml) if args.topics_yaml else {}
        table.update(bag_topics.parse_topic_flags(args.topic))
    except bag_topics.TopicMapError as exc:
        return str(exc)
    for role in ('rgb', 'depth', 'info', 'odom', 'goal'):
        value = getattr(args, f'{role}_topic')
        if value:
            table[role] = value
    args.topic_map = table
    return None


if __name__ == '__main__':
    sys.exit(main())
