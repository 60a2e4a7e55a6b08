# Only what ea_nav_go2_relay sends (unitree_ros2's unitree_api/msg/Request), built by
# scripts/build_interfaces.py where no workspace on AMENT_PREFIX_PATH provides unitree_api.
cmake_minimum_required(VERSION 3.16)
project(unitree_api)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "msg/Request.msg" "msg/RequestHeader.msg" "msg/RequestIdentity.msg" "msg/RequestLease.msg" "msg/RequestPolicy.msg")
ament_export_dependencies(rosidl_default_runtime)
ament_package()
