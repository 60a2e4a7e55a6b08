# Only what ea_nav_go2_relay sends (go2_ros2_sdk's go2_interfaces/msg/WebRtcReq), built by
# scripts/build_interfaces.py where no workspace on AMENT_PREFIX_PATH provides go2_interfaces.
cmake_minimum_required(VERSION 3.16)
project(go2_interfaces)
find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
rosidl_generate_interfaces(${PROJECT_NAME} "msg/WebRtcReq.msg")
ament_export_dependencies(rosidl_default_runtime)
ament_package()
