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
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>std_msgs</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>nav_msgs</exec_depend>
  <exec_depend>visualization_msgs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>action_msgs</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>nav2_msgs</exec_depend>
  <!-- Python libraries the code imports that Ubuntu 24.04 / Jazzy ship as apt packages: taken
       from apt, never pinned over (the robot venv uses system site packages, README) -->
  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <exec_depend>python3-zstandard</exec_depend>
  <!-- torch, torchvision, timm, safetensors, mujoco, rosbags, mcap have no rosdep keys on
       Jazzy: `pip install -r requirements-robot.txt` into the venv (README, "Running on a
       robot"). go2_interfaces (go2_ros2_sdk) or unitree_api (unitree_ros2) are needed only by
       ea_nav_go2_relay and come with the Go2 driver's workspace. -->

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
