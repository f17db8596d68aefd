<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_core</name>
  <version>0.2.0</version>
  <description>Pure building blocks shared by environments, algorithms and tools, with no ROS: validated configs, random streams, exact models, batches, checkpoints and the one rollout loop.</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>python3-numpy</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
