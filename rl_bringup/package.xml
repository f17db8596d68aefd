<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_bringup</name>
  <version>0.1.0</version>
  <description>Bringup: the demos, their parameter files and launch files.</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rl_msgs_py</exec_depend>
  <exec_depend>rl_env_node</exec_depend>
  <exec_depend>rl_agent_node</exec_depend>
  <!-- Only for launch/frozenlake_demo.launch.py, on a full ROS 2 install. -->
  <exec_depend>launch</exec_depend>
  <exec_depend>launch_ros</exec_depend>
  <exec_depend>rl_bag</exec_depend>
  <exec_depend>rl_viz</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>

  <exec_depend>rl_core</exec_depend>
  <exec_depend>rl_runtime</exec_depend>
  <exec_depend>rl_experiments</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
