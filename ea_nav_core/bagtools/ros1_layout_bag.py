"""A small ROS 1 ``.bag`` in a public dataset's layout (``layouts.LAYOUTS``), for tests and for
trying the fine-tuning path without downloading anything::

    python -m ea_nav_core.bagtools.ros1_layout_bag OUT.bag --layout realsense_ros1 --seconds 3

The synthetic corridor (``synthetic``) rendered as a ROS 1 recording: Noetic message
definitions (headers with ``seq``, CameraInfo ``K``), the layout's topic names, and a
``/tf_static`` base_link -> camera_color_optical_frame with the corridor camera's mount
(0.1 m forward, 0.3 m up, level).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
from rosbags.rosbag1 import Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from ea_nav_core.bagtools.layouts import layout
from ea_nav_core.bagtools.synthetic import Camera, Scene, _messages
from msg_adapters.bag_common import BAG_EPOCH_NS, jazzy_typestore
from msg_adapters.bag_ros1 import convert_message
from msg_adapters.topics import (
    BASE_FRAME,
    COLOR_FRAME,
    TOPIC_CAMERA_INFO,
    TOPIC_DEPTH,
    TOPIC_ODOM,
    TOPIC_RGB,
)

__all__ = ['CAMERA_MOUNT', 'write_layout_bag']

CAMERA_MOUNT = (0.1, 0.3, 0.0)  # forward m, up m, pitch rad: the corridor camera
_ROLE = {TOPIC_RGB: 'rgb', TOPIC_DEPTH: 'depth', TOPIC_CAMERA_INFO: 'info', TOPIC_ODOM: 'odom'}


def _tf_static(types, stamp_ns: int):
    t = types.types
    stamp = t['builtin_interfaces/msg/Time'](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)
    header = t['std_msgs/msg/Header'](seq=0, stamp=stamp, frame_id=BASE_FRAME)
    forward, up, _ = CAMERA_MOUNT
    transform = t['geometry_msgs/msg/Transform'](
        translation=t['geometry_msgs/msg/Vector3'](x=forward, y=0.0, z=up),
        # optical frame (z forward, x right, y down) in base_link (x forward, y left, z up)
        rotation=t['geometry_msgs/msg/Quaternion'](x=-0.5, y=0.5, z=-0.5, w=0.5),
    )
    item = t['geometry_msgs/msg/TransformStamped'](
        header=header, child_frame_id=COLOR_FRAME, transform=transform
    )
    return t['tf2_msgs/msg/TFMessage'](transforms=[item])


def write_layout_bag(out: Path | str, layout_name: str, seconds: float = 3.0) -> dict[str, int]:
    """Write the corridor as a ROS 1 bag in `layout_name`'s topics; returns counts per topic."""
    topics = layout(layout_name)['topics']
    jazzy, noetic = jazzy_typestore(), get_typestore(Stores.ROS1_NOETIC)
    # the Noetic store of rosbags lacks tf2_msgs; its ROS 1 definition is one line
    tf_def = 'geometry_msgs/TransformStamped[] transforms'
    noetic.register(get_types_from_msg(tf_def, 'tf2_msgs/msg/TFMessage'))
    camera, scene = Camera(), Scene()
    events = [
        (BAG_EPOCH_NS + round(k * 1e9 / 30), 1, TOPIC_ODOM) for k in range(round(seconds * 30))
    ]
    events += [
        (BAG_EPOCH_NS + round(k * 1e9 / 15), 2, 'camera') for k in range(round(seconds * 15))
    ]
    counts: dict[str, int] = {}
    with Writer(Path(out)) as writer:
        conns = {}

        def put(topic, stamp_ns, msg):
            if topic not in conns:
                conns[topic] = writer.add_connection(topic, msg.__msgtype__, typestore=noetic)
            writer.write(conns[topic], stamp_ns, noetic.serialize_ros1(msg, msg.__msgtype__))
            counts[topic] = counts.get(topic, 0) + 1

        if 'tf_static' in topics:
            put(topics['tf_static'], BAG_EPOCH_NS, _tf_static(noetic, BAG_EPOCH_NS))
        for stamp_ns, _, kind in sorted(events):
            x_m = 0.2 * (stamp_ns - BAG_EPOCH_NS) * 1e-9
            for topic, msg in _messages(
                kind, stamp_ns, x_m, 0.2, (5.0, 0.0), camera, scene, jazzy
            ):
                ros1 = convert_message(msg, noetic)
                ros1.header.seq = counts.get(topics[_ROLE[topic]], 0)
                put(topics[_ROLE[topic]], stamp_ns, ros1)
    return counts


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog='python -m ea_nav_core.bagtools.ros1_layout_bag')
    parser.add_argument('out', type=Path, help='output .bag file (must not exist)')
    parser.add_argument('--layout', default='realsense_ros1')
    parser.add_argument('--seconds', type=float, default=3.0)
    args = parser.parse_args(argv)
    counts = write_layout_bag(args.out, args.layout, args.seconds)
    print(f'wrote {args.out}: {counts}')
    return 0


if __name__ == '__main__':
    np.seterr(all='ignore')
    sys.exit(main())
