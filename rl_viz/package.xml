<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_viz</name>
  <version>0.1.0</version>
  <description>Live view of a run: a Foxglove WebSocket bridge forwarding a namespace's topics as they are, and the Foxglove layout and RViz config of a run's view.</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rl_msgs_py</exec_depend>
  <exec_depend>python3-foxglove-sdk-pip</exec_depend>
  <exec_depend>python3-yaml</exec_depend>

  <exec_depend>rl_core</exec_depend>
  <exec_depend>rl_runtime</exec_depend>
  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
