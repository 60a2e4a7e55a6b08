<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>ea_nav</name>
  <version>0.1.0</version>
  <description>
    EA-Nav: embodiment-aware visual point-goal navigation. A learned policy over RGB history,
    depth, the goal and the robot's size [L, W, H, P_max], with Spatial Perception and
    Risk-Aware Correction, wrapped in a ROS 2 node for TurtleBot and Unitree Go2.
  </description>
  <maintainer email="ea-nav@example.com">ea_nav developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <!-- torch, timm, rosbags, mcap, mujoco, safetensors have no rosdep keys on Jazzy:
       install them with `pip install -r requirements-ml.txt` (see README). -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
