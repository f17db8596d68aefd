<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_experiments</name>
  <version>0.2.0</version>
  <description>Research command lines over the env and agent: Q-table vs Q-network comparison, the bandit testbed, planning.</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rl_core</exec_depend>
  <exec_depend>rl_env_node</exec_depend>
  <exec_depend>rl_agent_node</exec_depend>
  <exec_depend>rl_runtime</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
