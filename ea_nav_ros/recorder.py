"""Record simulated episodes as rosbag2 MCAP bags, the way a real robot's recording looks.

``python -m ea_nav_ros.recorder OUT --world gap --robot turtlebot4 --seed 0 --seconds 8``

No DDS: the privileged expert (``ea_nav_core.sim.Expert``) drives the body in-process at
``--control-rate`` (10 Hz, a typical local controller) with the command held between ticks,
and every message is built with ``msg_adapters.builders`` on the rosbags Jazzy typestore and
written by ``msg_adapters.bags.BagWriter`` (zstd-chunked MCAP, definitions embedded).

Topics (relative names, docs/DESIGN.md, ``msg_adapters.topics``; log time = header stamp =
sim time + ``--epoch``):
``camera/color/image_raw`` Image rgb8, ``camera/depth/image_rect_raw`` Image 16UC1 mm
(0 = no return), ``camera/color/camera_info`` CameraInfo, ``odom`` Odometry odom -> base_link,
``goal_pose`` PoseStamped in odom (once, first message), ``cmd_vel`` Twist (what the expert
commanded; ``ea-nav-replay`` never feeds it back to the node), and, as the sim bridge publishes
them with ``publish_tf`` (default on; ``--no-tf`` leaves them out), ``/tf`` TFMessage odom ->
base_link with each odometry message and ``/tf_static`` base_link -> camera_link -> the two
optical frames (the simulated camera mount; once, at the start).

The bag is written as rosbag2 Jazzy writes it (``msg_adapters.bag_jazzy``): names stored
absolute (``/odom``), and each topic's offered QoS is the profile the sim bridge publishes it
with (``RECORDED_QOS``: sensor data for the camera and odometry, latched goal, tf2's profiles).

Rates per robot (``RECORDING_RATES``, overridable): a TurtleBot 4's Create 3 base publishes
odometry at 20 Hz and its camera runs at 15 fps; a Go2's sport-mode state gives odometry at
50 Hz (downsampled from its 500 Hz state stream), with a RealSense at 30 fps.
"""

from __future__ import annotations

import argparse
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from rclpy.qos import QoSProfile, qos_profile_sensor_data

from ea_nav_core.sim import Expert
from ea_nav_core.sim.worlds import route_taken
from ea_nav_ros.cdr import bag_qos, rclpy_to_cdr
from ea_nav_ros.qos import LATCHED
from ea_nav_ros.sim_rig import (
    DEFAULT_RIG,
    RigConfig,
    SimRig,
    episode_metadata,
    goal_message,
    sensor_messages,
)
from ea_nav_ros.tf import (
    TF_QOS,
    TF_STATIC_QOS,
    TOPIC_TF,
    TOPIC_TF_STATIC,
    simulator_mount_transforms,
    transform_stamped,
)
from msg_adapters import builders
from msg_adapters.bags import BAG_EPOCH_NS, BagWriter, jazzy_typestore
from msg_adapters.stamps import NS_PER_S
from msg_adapters.topics import (
    BASE_FRAME,
    COLOR_FRAME,
    DEPTH_FRAME,
    TOPIC_CAMERA_INFO,
    TOPIC_CMD_VEL,
    TOPIC_DEPTH,
    TOPIC_GOAL,
    TOPIC_ODOM,
    TOPIC_RGB,
)

__all__ = ['RECORDED_QOS', 'RECORDING_RATES', 'Recording', 'record_episode', 'main']

# topic -> the QoS the sim bridge publishes it with: what a recording of the bridge shows
RECORDED_QOS = {
    topic: bag_qos(profile)
    for topic, profile in (
        (TOPIC_RGB, qos_profile_sensor_data),
        (TOPIC_DEPTH, qos_profile_sensor_data),
        (TOPIC_CAMERA_INFO, qos_profile_sensor_data),
        (TOPIC_ODOM, qos_profile_sensor_data),
        (TOPIC_GOAL, LATCHED),
        (TOPIC_CMD_VEL, QoSProfile(depth=10)),  # a controller's default publisher
        (TOPIC_TF, TF_QOS),
        (TOPIC_TF_STATIC, TF_STATIC_QOS),
    )
}

# robot -> (camera_rate_hz, odom_rate_hz)
RECORDING_RATES = {'turtlebot4': (15, 20), 'go2': (30, 50), 'turtlebot3_burger': (15, 30)}


@dataclass
class Recording:
    """What :func:`record_episode` wrote."""

    path: Path
    counts: dict[str, int] = field(default_factory=dict)
    seconds: float = 0.0  # recorded sim time span [s]
    arrived: bool = False
    collisions: int = 0
    route: str | None = None
    size_bytes: int = 0


def record_episode(
    out: Path | str,
    config: RigConfig,
    seconds: float = 8.0,
    *,
    start_after_s: float = 0.0,
    control_rate_hz: int = 10,
    epoch_ns: int = BAG_EPOCH_NS,
    stop_after_arrival_s: float = 0.5,
    publish_tf: bool = True,
) -> Recording:
    """Drive ``config``'s body with the expert and write ``seconds`` of it to the bag ``out``.

    ``start_after_s`` of sim time are driven first without recording (to start the bag near
    the interesting part); recording stops ``stop_after_arrival_s`` after the goal is reached.
    ``publish_tf`` records ``/tf`` and ``/tf_static`` as the bridge's parameter of that name
    publishes them.
    """
    if seconds <= 0.0 or start_after_s < 0.0:
        raise ValueError(
            f'seconds must be > 0 and start_after_s >= 0, got {seconds}, {start_after_s}'
        )
    if control_rate_hz <= 0 or config.base_rate_hz % control_rate_hz:
        raise ValueError(
            f'control_rate_hz {control_rate_hz} must divide the physics rate '
            f'{config.base_rate_hz} Hz (lcm of the camera and odometry rates)'
        )
    rig = SimRig(config)
    expert = Expert(rig.world, rig.profile, dt_s=1.0 / control_rate_hz)
    if expert.path is None:
        raise ValueError(
            f'the expert finds no path for {rig.profile.name} in {config.world} seed '
            f'{config.seed}; pick another seed or a smaller body'
        )
    start_ns = round(start_after_s * NS_PER_S)
    window = _Window(
        start_ns=start_ns,
        end_ns=start_ns + round(seconds * NS_PER_S),
        epoch_ns=epoch_ns,
        stop_after_arrival_ns=stop_after_arrival_s * NS_PER_S,
    )
    typestore = jazzy_typestore()
    custom = _metadata(config, rig, start_after_s)
    recording = Recording(Path(out))
    with BagWriter(out, typestore=typestore, custom_data=custom, qos=RECORDED_QOS) as writer:
        first_ns, last_ns = _drive(
            rig, expert, writer, typestore, window, control_rate_hz, publish_tf
        )
        recording.counts = dict(writer.message_counts)
    recording.seconds = 0.0 if first_ns is None else (last_ns - first_ns) / NS_PER_S
    recording.arrived = rig.arrival_ns is not None
    recording.collisions = rig.collision_events
    recording.route = route_taken(rig.world, np.array(rig.trajectory)[:, :2])
    recording.size_bytes = sum(f.stat().st_size for f in Path(out).iterdir())
    return recording


@dataclass(frozen=True)
class _Window:
    """What part of an episode is recorded, in sim time [ns], and its log-time offset."""

    start_ns: int
    end_ns: int
    epoch_ns: int
    stop_after_arrival_ns: float


def _metadata(config: RigConfig, rig: SimRig, start_after_s: float) -> dict[str, str]:
    """The bag's custom_data: how it was made (``ea_nav.robot`` selects the replay config)."""
    return episode_metadata(
        'ea_nav_ros.recorder',
        config.world,
        config.seed,
        config.robot,
        rig.profile.embodiment,
        camera_rate_hz=config.camera_rate_hz,
        odom_rate_hz=config.odom_rate_hz,
        start_after_s=f'{start_after_s:g}',
    )


def _mount_message(rig: SimRig, stamp_ns: int):
    """/tf_static as the sim bridge publishes it: base_link -> camera_link -> the optical
    frames, where the simulator put the camera (half a body length ahead, the profile's
    height and pitch)."""
    from tf2_msgs.msg import TFMessage  # generated by scripts/build_interfaces.py or apt

    profile = rig.profile
    return TFMessage(
        transforms=simulator_mount_transforms(
            profile, BASE_FRAME, (COLOR_FRAME, DEPTH_FRAME), stamp_ns
        )
    )


def _odom_tf_message(odom):
    """/tf odom -> base_link from a (rosbags) odometry message, as the bridge publishes it."""
    from tf2_msgs.msg import TFMessage

    p, q = odom.pose.pose.position, odom.pose.pose.orientation
    stamp_ns = odom.header.stamp.sec * NS_PER_S + odom.header.stamp.nanosec
    transform = transform_stamped(
        odom.header.frame_id, odom.child_frame_id, stamp_ns, (p.x, p.y, p.z), (q.x, q.y, q.z, q.w)
    )
    return TFMessage(transforms=[transform])


def _drive(
    rig: SimRig,
    expert,
    writer,
    typestore,
    window: _Window,
    control_rate_hz: int,
    publish_tf: bool = True,
):
    """Step the rig under the expert, writing what falls in ``window``; returns the first and
    last log time written [ns] (None, 0 when nothing was)."""
    control_every = rig.config.base_rate_hz // control_rate_hz
    first_ns: int | None = None
    last_ns = 0

    def write(topic: str, stamp_ns: int, msg) -> None:
        nonlocal first_ns, last_ns
        if hasattr(msg, '__msgtype__'):
            writer.write(topic, stamp_ns, msg)
        else:  # an rclpy message (the tf ones, built as the bridge builds them)
            msgtype, data = rclpy_to_cdr(msg)
            writer.write_raw(topic, msgtype, stamp_ns, data)
        first_ns = stamp_ns if first_ns is None else first_ns
        last_ns = stamp_ns

    event = rig.initial_event()
    while True:
        now = rig.now_ns
        stamp_ns = now + window.epoch_ns
        recording = now >= window.start_ns
        if recording and first_ns is None:
            write(TOPIC_GOAL, stamp_ns, goal_message(rig, stamp_ns, typestore))
            if publish_tf:
                write(TOPIC_TF_STATIC, stamp_ns, _mount_message(rig, stamp_ns))
        if rig.step_index % control_every == 0:
            x, y, yaw = rig.sim.pose
            v, w = expert.act(x, y, yaw, rig.sim.v, rig.sim.w)
            rig.set_command(v, w)
            if recording:
                write(TOPIC_CMD_VEL, stamp_ns, builders.twist(v, w, typestore))
        if event is not None and recording:
            event.stamp_ns = stamp_ns
            for topic, msg in sensor_messages(rig, event, typestore):
                write(topic, event.stamp_ns, msg)
                if publish_tf and topic == TOPIC_ODOM:
                    write(TOPIC_TF, event.stamp_ns, _odom_tf_message(msg))
        if rig.arrival_ns is not None and now >= rig.arrival_ns + window.stop_after_arrival_ns:
            break
        if now + rig.sim.dt_s * NS_PER_S > window.end_ns + 1:
            break
        event = rig.advance()
    return first_ns, last_ns


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog='python -m ea_nav_ros.recorder',
        description='Record an expert-driven simulator episode as a rosbag2 MCAP directory.',
    )
    parser.add_argument('out', type=Path, help='output bag directory (must not exist)')
    parser.add_argument(
        '--world', default=DEFAULT_RIG.world, help='world kind (gap, curb, indoor, ...)'
    )
    parser.add_argument('--robot', default=DEFAULT_RIG.robot, help='robot profile')
    parser.add_argument('--seed', type=int, default=DEFAULT_RIG.seed, help='world seed')
    parser.add_argument('--seconds', type=float, default=8.0, help='recorded sim time [s]')
    parser.add_argument(
        '--start-after',
        type=float,
        default=0.0,
        help='sim time driven before recording starts [s]',
    )
    parser.add_argument(
        '--body-scale',
        type=float,
        default=1.0,
        help='length and width factor (Body+ 1.5, Body++ 2)',
    )
    parser.add_argument('--width', type=int, default=96, help='image width [px]')
    parser.add_argument('--height', type=int, default=72, help='image height [px]')
    parser.add_argument('--camera-rate', type=int, help='RGB-D rate [Hz] (default per robot)')
    parser.add_argument('--odom-rate', type=int, help='odometry rate [Hz] (default per robot)')
    parser.add_argument('--control-rate', type=int, default=10, help='expert cmd_vel rate [Hz]')
    parser.add_argument(
        '--depth-noise',
        type=float,
        default=0.003,
        help='depth noise sigma = this * z^2 [m] (D435-like 0.003)',
    )
    parser.add_argument(
        '--embodiment',
        help="the body as L,W,H,P_max metres instead of the robot's (the camera sits at "
        'half the length, at most 0.95 H high)',
    )
    parser.add_argument('--hfov', type=float, default=87.0, help='camera horizontal FOV [deg]')
    parser.add_argument(
        '--no-tf', action='store_true', help='leave out /tf and /tf_static (publish_tf off)'
    )
    return parser


def _rig_config(args) -> RigConfig:
    """The recording's RigConfig from the command line (ValueError names the bad flag)."""
    camera_rate, odom_rate = RECORDING_RATES.get(args.robot, (15, 30))
    body = None
    if args.embodiment:
        try:
            body = tuple(float(v) for v in args.embodiment.split(','))
        except ValueError:
            body = ()
        if len(body) != 4:
            raise ValueError(f'--embodiment {args.embodiment!r} is not L,W,H,P_max metres')
    return RigConfig(
        world=args.world,
        seed=args.seed,
        robot=args.robot,
        body_scale=args.body_scale,
        embodiment=body,
        hfov_deg=args.hfov,
        image_width=args.width,
        image_height=args.height,
        camera_rate_hz=args.camera_rate or camera_rate,
        odom_rate_hz=args.odom_rate or odom_rate,
        depth_noise_per_m=args.depth_noise,
    )


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        config = _rig_config(args)
        rec = record_episode(
            args.out,
            config,
            args.seconds,
            start_after_s=args.start_after,
            control_rate_hz=args.control_rate,
            publish_tf=not args.no_tf,
        )
    except ValueError as exc:
        print(f'recorder: {exc}', file=sys.stderr)
        return 2
    summary = ', '.join(f'{topic}: {n}' for topic, n in sorted(rec.counts.items()))
    print(
        f'wrote {rec.path} ({rec.size_bytes / 1e6:.2f} MB, {rec.seconds:.2f} s): {summary}; '
        f'arrived {rec.arrived}, collisions {rec.collisions}, route {rec.route}'
    )
    return 0


if __name__ == '__main__':
    sys.exit(main())
