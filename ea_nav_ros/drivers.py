"""Which driver topics feed ea_nav's fixed input names: one remap table per robot driver.

The node keeps the names of docs/DESIGN.md (``camera/color/image_raw``, ...); a driver's own
names are mapped onto them by remapping, so tools written against the defaults keep working.
``ros2 launch ea_nav ea_nav.launch.py driver:=<name>`` applies the table (launch arguments
``rgb_topic``, ``depth_topic``, ``camera_info_topic``, ``odom_topic`` and ``cmd_vel_topic``
override single entries). Names are relative, so ``namespace:=robot1`` puts
them under ``/robot1`` as the drivers' own namespacing does. Pure Python: the launch file and
the tests import it.

Sources (checked against the drivers' code or docs, see the comments per entry):

- ``realsense``: realsense-ros 4.x (``ros2 launch realsense2_camera rs_launch.py
  align_depth.enable:=true``): camera name and namespace both ``camera``, so
  ``camera/camera/color/image_raw``, ``camera/camera/color/camera_info`` and, with
  ``align_depth.enable``, ``camera/camera/aligned_depth_to_color/image_raw`` (16UC1 mm,
  registered to colour, as the policy needs). Images are published reliable; the node's
  best-effort subscription matches them.
- ``turtlebot4``: the TurtleBot 4's OAK-D (depthai-ros in turtlebot4_bringup) publishes
  ``oakd/rgb/preview/image_raw`` and ``oakd/rgb/preview/camera_info``; the OAK-D Pro's
  stereo depth is ``oakd/stereo/image_raw`` (the TurtleBot 4 Gazebo sim publishes
  ``oakd/rgb/preview/depth`` instead: pass ``depth_topic:=oakd/rgb/preview/depth``). Odometry
  ``odom`` (Create 3). On Jazzy its cmd_vel takes TwistStamped: config/turtlebot4.yaml sets
  ``cmd_vel_stamped: true``.
- ``go2_ros2_sdk``: Go2 with a RealSense D435 (realsense-ros as above) and go2_ros2_sdk's
  ``odom``; cmd_vel goes to ``ea_nav/cmd_vel`` and ``ea_nav_go2_relay`` (started by the launch
  file) turns it into what stops the dog (``ea_nav_ros.go2_relay``).
- ``unitree_ros2``: same camera and relay (sport requests on ``/api/sport/request``);
  unitree_ros2 publishes no nav_msgs/Odometry, so ``odom_topic`` must name an odometry source
  (a LIO or a sportmodestate converter).
- ``sim``: ea_nav's own sim bridge, the default names.
"""

from __future__ import annotations

from msg_adapters.topics import (
    TOPIC_CAMERA_INFO,
    TOPIC_CMD_VEL,
    TOPIC_DEPTH,
    TOPIC_ODOM,
    TOPIC_RGB,
)

__all__ = ['DRIVERS', 'DRIVER_PARAMETERS', 'OVERRIDE_ARGUMENTS', 'RELAY_DRIVERS', 'remappings']

_REALSENSE = {
    TOPIC_RGB: 'camera/camera/color/image_raw',
    TOPIC_DEPTH: 'camera/camera/aligned_depth_to_color/image_raw',
    TOPIC_CAMERA_INFO: 'camera/camera/color/camera_info',
}
DRIVERS: dict[str, dict[str, str]] = {
    'sim': {},
    'realsense': dict(_REALSENSE),
    'turtlebot4': {
        TOPIC_RGB: 'oakd/rgb/preview/image_raw',
        TOPIC_DEPTH: 'oakd/stereo/image_raw',
        TOPIC_CAMERA_INFO: 'oakd/rgb/preview/camera_info',
    },
    'go2_ros2_sdk': {**_REALSENSE, TOPIC_CMD_VEL: 'ea_nav/cmd_vel'},
    'unitree_ros2': {**_REALSENSE, TOPIC_CMD_VEL: 'ea_nav/cmd_vel'},
}
RELAY_DRIVERS = ('go2_ros2_sdk', 'unitree_ros2')  # these start ea_nav_go2_relay
# node parameters a driver needs, over the params file (Nav2's enable_stamped_cmd_vel on Jazzy)
DRIVER_PARAMETERS: dict[str, dict] = {'turtlebot4': {'cmd_vel_stamped': True}}
# launch argument -> the node's topic it remaps
OVERRIDE_ARGUMENTS = {
    'rgb_topic': TOPIC_RGB,
    'depth_topic': TOPIC_DEPTH,
    'camera_info_topic': TOPIC_CAMERA_INFO,
    'odom_topic': TOPIC_ODOM,
    'cmd_vel_topic': TOPIC_CMD_VEL,
}


def remappings(driver: str, overrides: dict[str, str] | None = None) -> list[tuple[str, str]]:
    """(from, to) pairs for the node: the driver's table, then the non-empty ``overrides``
    (launch argument name -> topic). ValueError for an unknown driver or argument."""
    if driver not in DRIVERS:
        raise ValueError(f'driver {driver!r} is not one of {sorted(DRIVERS)}')
    table = dict(DRIVERS[driver])
    for argument, topic in (overrides or {}).items():
        if argument not in OVERRIDE_ARGUMENTS:
            raise ValueError(f'unknown remap argument {argument!r}')
        if topic:
            table[OVERRIDE_ARGUMENTS[argument]] = topic
    return [(name, topic) for name, topic in table.items() if topic != name]
