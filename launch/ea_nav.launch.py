"""Launch the ea_nav node with a params file (ROS 2 Jazzy, launch_ros).

ros2 launch ea_nav ea_nav.launch.py params_file:=<yaml> checkpoint:=<file> use_sim_time:=false
Defaults: the package's config/turtlebot3_burger.yaml and the shipped tiny checkpoint.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch.actions import DeclareLaunchArgument
from launch.conditions import IfCondition, UnlessCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import Node

from launch import LaunchDescription
from msg_adapters.topics import NODE_NAME  # the node name the config files are keyed by


def generate_launch_description() -> LaunchDescription:
    share = get_package_share_directory('ea_nav')
    params_file = LaunchConfiguration('params_file')
    checkpoint = LaunchConfiguration('checkpoint')
    use_sim_time = LaunchConfiguration('use_sim_time')
    has_checkpoint = PythonExpression(["'", checkpoint, "' != ''"])

    def ea_nav_node(extra_parameters, condition):
        return Node(
            package='ea_nav',
            executable='ea_nav_node',
            name=NODE_NAME,
            output='screen',
            emulate_tty=True,
            parameters=[params_file, {'use_sim_time': use_sim_time}, *extra_parameters],
            condition=condition,
        )

    return LaunchDescription(
        [
            DeclareLaunchArgument(
                'params_file',
                default_value=os.path.join(share, 'config', 'turtlebot3_burger.yaml'),
                description='ea_nav parameters (ea_nav: ros__parameters), e.g. config/go2.yaml',
            ),
            DeclareLaunchArgument(
                'checkpoint',
                default_value='',
                description='.safetensors checkpoint; empty keeps the params file / shipped one',
            ),
            DeclareLaunchArgument(
                'use_sim_time',
                default_value='false',
                description='Use /clock (simulation, bag replay)',
            ),
            ea_nav_node([{'checkpoint': checkpoint}], IfCondition(has_checkpoint)),
            ea_nav_node([], UnlessCondition(has_checkpoint)),
        ]
    )
