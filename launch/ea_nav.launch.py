"""Launch the ea_nav node on a robot (ROS 2 Jazzy, launch_ros).

    ros2 launch ea_nav ea_nav.launch.py robot:=turtlebot4 driver:=turtlebot4 namespace:=robot1

Arguments (``ros2 launch ea_nav ea_nav.launch.py --show-args`` lists them):

- ``robot``: turtlebot3_burger | turtlebot4 | go2; picks ``config/<robot>.yaml``
- ``params_file``: a params file instead (``ea_nav: ros__parameters``)
- ``driver``: sim | realsense | turtlebot4 | go2_ros2_sdk | unitree_ros2: remaps the node's
  fixed input names onto that driver's topics (``ea_nav_ros/drivers.py`` has the tables and
  their sources); go2_ros2_sdk and unitree_ros2 also start ``ea_nav_go2_relay``, which turns
  a zero command into the driver's StopMove (a zero Twist does not stop a Go2 there)
- ``rgb_topic``, ``depth_topic``, ``camera_info_topic``, ``odom_topic``, ``cmd_vel_topic``:
  override one remap (empty: the driver's)
- ``namespace``: the robot namespace (TurtleBot 4 ``robot1``, ...); ``tf_in_namespace``
  (true) then reads ``<ns>/tf`` and ``<ns>/tf_static`` as namespaced robots publish them
- ``goal_topic``, ``action_name``: the node parameters (goal_pose, ~/navigate_to_pose); empty
  keeps the params file's, ``none`` switches the subscription / the action server off
- ``checkpoint``, ``use_sim_time``, ``log_level``
- ``managed``: true starts ``ea_nav_lifecycle_node`` instead, unconfigured until a lifecycle
  manager (nav2_lifecycle_manager with ``node_names: [ea_nav]``, ``bond_timeout: 0.0``) or
  ``ros2 lifecycle set`` configures and activates it
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from ea_nav_ros.drivers import (
    DRIVER_PARAMETERS,
    DRIVERS,
    OVERRIDE_ARGUMENTS,
    RELAY_DRIVERS,
    remappings,
)
from launch import LaunchDescription
from msg_adapters.topics import NODE_NAME  # the node name the config files are keyed by

LIFECYCLE_NODE = 'ea_nav_lifecycle_node'  # managed:=true (ea_nav_ros.lifecycle_node)

ARGUMENTS = {
    'robot': ('turtlebot3_burger', 'Robot profile; picks config/<robot>.yaml'),
    'params_file': ('', 'ea_nav params file; empty: config/<robot>.yaml'),
    'driver': ('sim', f'Driver whose topics feed the node: {" | ".join(DRIVERS)}'),
    **{
        name: ('', f"Remap {topic} to this topic (empty: the driver's)")
        for name, topic in OVERRIDE_ARGUMENTS.items()
    },
    'namespace': ('', 'Robot namespace (e.g. robot1); empty: none'),
    'tf_in_namespace': ('true', 'With a namespace, read <ns>/tf and <ns>/tf_static'),
    'goal_topic': ('', 'PoseStamped goal topic; none: off (beside Nav2); empty: params file'),
    'action_name': ('', 'NavigateToPose server; none: off; empty: params file (private)'),
    'checkpoint': ('', '.safetensors checkpoint; empty: the params file / shipped one'),
    'use_sim_time': ('false', 'Use /clock (simulation, bag replay)'),
    'log_level': ('info', 'debug | info | warn | error'),
    'managed': (
        'false',
        'true: the lifecycle node ea_nav_lifecycle_node (a manager activates it)',
    ),
}


def _nodes(context):
    def arg(name: str) -> str:
        return LaunchConfiguration(name).perform(context)

    share = get_package_share_directory('ea_nav')
    params_file = arg('params_file') or os.path.join(share, 'config', f'{arg("robot")}.yaml')
    driver = arg('driver')
    remaps = remappings(driver, {name: arg(name) for name in OVERRIDE_ARGUMENTS})
    namespace = arg('namespace').strip('/')
    if namespace and arg('tf_in_namespace').lower() == 'true':
        remaps += [('/tf', 'tf'), ('/tf_static', 'tf_static')]
    overrides = {
        **DRIVER_PARAMETERS.get(driver, {}),
        'use_sim_time': arg('use_sim_time').lower() == 'true',
    }
    for name in ('goal_topic', 'action_name'):
        if arg(name):
            overrides[name] = '' if arg(name) == 'none' else arg(name)
    if arg('checkpoint'):
        overrides['checkpoint'] = arg('checkpoint')
    log_args = ['--log-level', arg('log_level')]
    nodes = [
        Node(
            package='ea_nav',
            executable='ea_nav_node' if arg('managed').lower() != 'true' else LIFECYCLE_NODE,
            name=NODE_NAME,
            namespace=namespace,
            output='screen',
            emulate_tty=True,
            parameters=[params_file, overrides],
            remappings=remaps,
            ros_arguments=log_args,
        )
    ]
    if driver in RELAY_DRIVERS:
        nodes.append(
            Node(
                package='ea_nav',
                executable='ea_nav_go2_relay',
                namespace=namespace,
                output='screen',
                parameters=[
                    params_file,  # an ea_nav_go2_relay section there, if any
                    {'driver': driver, 'use_sim_time': overrides['use_sim_time']},
                ],
                ros_arguments=log_args,
            )
        )
    return nodes


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            *[
                DeclareLaunchArgument(name, default_value=default, description=text)
                for name, (default, text) in ARGUMENTS.items()
            ],
            OpaqueFunction(function=_nodes),
        ]
    )
