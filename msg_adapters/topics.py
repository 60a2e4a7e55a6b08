"""The names of the ea_nav interface: topics, frames, node names, and the names inside messages
that other tools read back. One definition each (docs/DESIGN.md, "Topics and frames").

They live in the lowest layer because every layer needs them: the synthetic bag here, the bag
dataset in ``ea_nav_core.train`` and the nodes, replay, recorder and demo in ``ea_nav_ros``.
Topic names are relative (remappable); ``~/`` names are private to the node that owns them.
Plain strings, no ROS import.
"""

from __future__ import annotations

__all__ = [
    'BASE_FRAME',
    'BASE_FRAMES',
    'COLOR_FRAME',
    'DEPTH_FRAME',
    'DIAGNOSTIC_NAME',
    'MESSAGE_TYPES',
    'NODE_NAME',
    'ODOM_FRAME',
    'PLAN_MARKER_NS',
    'RAW_PLAN_MARKER_NS',
    'SIM_BRIDGE_NODE_NAME',
    'TOPIC_CAMERA_INFO',
    'TOPIC_CLOCK',
    'TOPIC_CMD_VEL',
    'TOPIC_DEPTH',
    'TOPIC_DIAGNOSTICS',
    'TOPIC_GOAL',
    'TOPIC_MARKERS',
    'TOPIC_ODOM',
    'TOPIC_PLAN',
    'TOPIC_RGB',
    'TOPIC_RGB_COMPRESSED',
    'TOPIC_SIM_STATUS',
    'bag_name',
    'resolved',
]

# ---------------------------------------------------------------- nodes
NODE_NAME = 'ea_nav'  # the navigation node (config/*.yaml key, launch file)
SIM_BRIDGE_NODE_NAME = 'ea_nav_sim_bridge'

# ---------------------------------------------------------------- topics
# what a robot driver (or the sim bridge) publishes and the node reads
TOPIC_RGB = 'camera/color/image_raw'
TOPIC_RGB_COMPRESSED = 'camera/color/image_raw/compressed'
TOPIC_DEPTH = 'camera/depth/image_rect_raw'
TOPIC_CAMERA_INFO = 'camera/color/camera_info'
TOPIC_ODOM = 'odom'
TOPIC_GOAL = 'goal_pose'
# what the node publishes
TOPIC_CMD_VEL = 'cmd_vel'
TOPIC_PLAN = '~/plan'
TOPIC_MARKERS = '~/markers'
TOPIC_DIAGNOSTICS = '/diagnostics'
# simulation and replay
TOPIC_CLOCK = '/clock'
TOPIC_SIM_STATUS = '~/status'  # the sim bridge's JSON status

# topic -> message type; cmd_vel is TwistStamped instead when cmd_vel_stamped is set
MESSAGE_TYPES = {
    TOPIC_RGB: 'sensor_msgs/msg/Image',
    TOPIC_RGB_COMPRESSED: 'sensor_msgs/msg/CompressedImage',
    TOPIC_DEPTH: 'sensor_msgs/msg/Image',
    TOPIC_CAMERA_INFO: 'sensor_msgs/msg/CameraInfo',
    TOPIC_ODOM: 'nav_msgs/msg/Odometry',
    TOPIC_GOAL: 'geometry_msgs/msg/PoseStamped',
    TOPIC_CMD_VEL: 'geometry_msgs/msg/Twist',
    TOPIC_PLAN: 'nav_msgs/msg/Path',
    TOPIC_MARKERS: 'visualization_msgs/msg/MarkerArray',
    TOPIC_DIAGNOSTICS: 'diagnostic_msgs/msg/DiagnosticArray',
    TOPIC_CLOCK: 'rosgraph_msgs/msg/Clock',
    TOPIC_SIM_STATUS: 'std_msgs/msg/String',
}

# ---------------------------------------------------------------- frames (REP-105 names)
ODOM_FRAME = 'odom'  # world frame of the odometry
BASE_FRAME = 'base_link'  # x forward, y left, on the robot
BASE_FRAMES = ('base_link', 'base_footprint')  # goal frames the node takes as the base frame
COLOR_FRAME = 'camera_color_optical_frame'  # z forward, x right, y down
DEPTH_FRAME = 'camera_depth_optical_frame'  # registered to the colour image (same K)

# ---------------------------------------------------------------- names inside messages
DIAGNOSTIC_NAME = 'ea_nav: navigation'  # DiagnosticStatus.name of the node's status (~1 Hz)
PLAN_MARKER_NS = 'ea_nav_plan'  # spheres at the plan's waypoints, coloured by clearance
RAW_PLAN_MARKER_NS = 'ea_nav_raw_plan'  # the uncorrected plan, a grey line from the robot


def resolved(topic: str, node_name: str = NODE_NAME) -> str:
    """``topic`` as it resolves for a node called ``node_name`` in the root namespace, without
    remapping: ``'~/plan'`` -> ``'/ea_nav/plan'``, ``'odom'`` -> ``'/odom'``; absolute names
    stay as they are."""
    if topic.startswith('~/'):
        return f'/{node_name}/{topic[2:]}'
    return topic if topic.startswith('/') else f'/{topic}'


def bag_name(topic: str, node_name: str = NODE_NAME) -> str:
    """The name a recording made by this package stores ``topic`` under: the resolved name
    without its leading '/' (``'~/plan'`` -> ``'ea_nav/plan'``, ``'/diagnostics'`` ->
    ``'diagnostics'``)."""
    return resolved(topic, node_name)[1:]
