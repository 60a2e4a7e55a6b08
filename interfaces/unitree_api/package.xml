<?xml version="1.0"?>
<package format="3">
  <name>unitree_api</name>
  <version>0.0.1</version>
  <description>The part of unitree_api that ea_nav_go2_relay sends, for machines without the driver's workspace.</description>
  <maintainer email="ea-nav@example.com">ea_nav developers</maintainer>
  <license>BSD-3-Clause</license>
  <buildtool_depend>ament_cmake</buildtool_depend>
  <buildtool_depend>rosidl_default_generators</buildtool_depend>
  <exec_depend>rosidl_default_runtime</exec_depend>
  <member_of_group>rosidl_interface_packages</member_of_group>
  <export><build_type>ament_cmake</build_type></export>
</package>
