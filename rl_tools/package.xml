<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_tools</name>
  <version>0.2.0</version>
  <description>Stand-ins for the ros2cli verbs this project needs on machines without ros2cli: run and topic (list, echo, hz, info).</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rl_core</exec_depend>
  <exec_depend>rl_runtime</exec_depend>
  <exec_depend>rl_msgs_py</exec_depend>
  <exec_depend>lifecycle_msgs</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
