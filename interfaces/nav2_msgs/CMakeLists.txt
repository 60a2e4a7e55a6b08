# Only what ea_nav needs of nav2_msgs (action/NavigateToPose), built from the Jazzy definition
# by scripts/build_interfaces.py where no ROS install provides nav2_msgs.
cmake_minimum_required(VERSION 3.16)
project(nav2_msgs)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(builtin_interfaces REQUIRED)
find_package(geometry_msgs REQUIRED)
find_package(action_msgs REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "action/NavigateToPose.action"
  DEPENDENCIES builtin_interfaces geometry_msgs action_msgs)
ament_export_dependencies(rosidl_default_runtime)
ament_package()
