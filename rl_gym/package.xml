<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>rl_gym</name>
  <version>0.1.0</version>
  <description>The Gymnasium API over ROS: RosEnv and RosVectorEnv drive a running env node through the contract's topics (registered as rl_ros2/RosEnv-v0), and an adapter to Stable-Baselines3's VecEnv.</description>
  <maintainer email="maintainers@rl-ros2.invalid">rl_ros2 maintainers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>rl_core</exec_depend>
  <exec_depend>rl_msgs_py</exec_depend>
  <exec_depend>rl_runtime</exec_depend>
  <exec_depend>rl_agent_node</exec_depend>

  <test_depend>python3-pytest</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
