"""``ros2 launch rl_bringup frozenlake_demo.launch.py [namespace:=/demo]``: the FrozenLake demo's
two nodes, env_node and agent_node, with the demo's parameter file, in one namespace.

Both are managed nodes, started with ``autostart`` off and driven through their lifecycle by
launch, as ``make demo`` drives them (rl_runtime.run_launch.ManagedRun): each is configured
once it runs, and activated once its configure has ended in ``inactive``. From then on
``ros2 lifecycle set /demo/env_node deactivate`` pauses the run, ``activate`` resumes it.

For machines with a full ROS 2 install (launch_ros); elsewhere ``make demo`` starts the same
nodes with the same file. Watch it live with the Foxglove bridge or RViz (docs/live_view.md).
"""
import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, EmitEvent, RegisterEventHandler
from launch.events import matches_action
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import LifecycleNode
from launch_ros.event_handlers import OnStateTransition
from launch_ros.events.lifecycle import ChangeState
from lifecycle_msgs.msg import Transition


def managed_node(package, executable, namespace, parameters):
    """The node, started unconfigured; configure, then (only after that configure: not after
    a later deactivate) activate."""
    node = LifecycleNode(package=package, executable=executable, name=executable,
                         namespace=namespace, parameters=parameters + [{'autostart': False}],
                         output='screen')

    def transition(transition_id):
        return EmitEvent(event=ChangeState(lifecycle_node_matcher=matches_action(node),
                                           transition_id=transition_id))
    activate = RegisterEventHandler(OnStateTransition(
        target_lifecycle_node=node, start_state='configuring', goal_state='inactive',
        entities=[transition(Transition.TRANSITION_ACTIVATE)]))
    return [node, activate, transition(Transition.TRANSITION_CONFIGURE)]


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
        *managed_node('rl_env_node', 'env_node', namespace, parameters),
        *managed_node('rl_agent_node', 'agent_node', namespace, parameters),
    ])
