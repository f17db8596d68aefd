"""``ros2 launch rl_bringup frozenlake_demo.launch.py [namespace:=/demo]``: the FrozenLake demo's
two nodes, env_node and agent_node, with the demo's parameter file, in one namespace.

For machines with a full ROS 2 install (launch_ros); elsewhere ``make demo`` starts the same
nodes with the same file. Watch it live with the Foxglove bridge or RViz (docs/live_view.md).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node


def generate_launch_description():
    params_file = os.path.join(get_package_share_directory('rl_bringup'), 'config',
                               'frozenlake_demo.yaml')
    namespace = LaunchConfiguration('namespace')
    parameters = [LaunchConfiguration('params_file')]
    return LaunchDescription([
        DeclareLaunchArgument('namespace', default_value='/demo',
                              description='Namespace of the whole run.'),
        DeclareLaunchArgument('params_file', default_value=params_file,
                              description='ROS parameters of both nodes.'),
        Node(package='rl_env_node', executable='env_node', namespace=namespace,
             parameters=parameters, output='screen'),
        Node(package='rl_agent_node', executable='agent_node', namespace=namespace,
             parameters=parameters, output='screen'),
    ])
