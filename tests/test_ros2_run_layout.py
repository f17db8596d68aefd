"""The workspace is laid out so that `ros2 run PKG EXE` finds every executable, and the nodes
honour `--ros-args` parameters and a namespace remap."""
import os
import xml.etree.ElementTree as ET

import pytest
from ament_index_python.packages import get_package_prefix, get_package_share_directory

from rl_runtime.launching import resolve_executable

EXECUTABLES = [('rl_env_node', 'env_node'), ('rl_agent_node', 'agent_node'),
               ('rl_bringup', 'demo'), ('rl_tools', 'run'), ('rl_tools', 'topic'),
               ('rl_viz', 'foxglove_bridge'), ('rl_viz', 'foxglove_layout'),
               ('rl_viz', 'rviz_config')]
PACKAGES = sorted({p for p, _ in EXECUTABLES} | {'rl_msgs_py'})


@pytest.mark.parametrize('package', PACKAGES)
def test_package_is_in_the_ament_index(package):
    prefix = get_package_prefix(package)
    assert prefix in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep)
    marker = os.path.join(prefix, 'share', 'ament_index', 'resource_index', 'packages', package)
    assert os.path.isfile(marker)
    manifest = ET.parse(os.path.join(get_package_share_directory(package), 'package.xml'))
    assert manifest.getroot().get('format') == '3'
    assert manifest.find('export/build_type').text == 'ament_python'


@pytest.mark.parametrize('package,exe', EXECUTABLES)
def test_executable_resolves_like_ros2_run(package, exe):
    # ros2 run: <package prefix from the ament index>/lib/<package>/<executable>
    path = resolve_executable(package, exe)
    assert path == os.path.join(get_package_prefix(package), 'lib', package, exe)
    assert os.access(path, os.X_OK)


def test_nodes_start_with_ros_args_and_a_namespace_remap(run_harness):
    run_harness.start_env(namespace='/lab1', parameters={'seed': 3, 'map_name': '8x8',
                                                          'max_episode_steps': 200})
    run_harness.start_agent(namespace='/lab1', parameters={'epsilon': 0.5})
    monitor = run_harness.monitor('/lab1')
    assert monitor.spin_until(lambda: monitor.description is not None, 30)
    assert monitor.description['node'] == '/lab1/env_node'
    assert monitor.description['seed'] == 3
    assert len(monitor.description['map']) == 8
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 3, 60)
    topics = dict(monitor.get_topic_names_and_types())
    for name, kind in [('state', 'std_msgs/msg/Float64MultiArray'),
                       ('reward', 'std_msgs/msg/Float64MultiArray'),
                       ('action', 'std_msgs/msg/Int64MultiArray'),
                       ('description', 'std_msgs/msg/String'),
                       ('episode_stats', 'std_msgs/msg/Float64MultiArray'),
                       ('q_table', 'std_msgs/msg/Float64MultiArray'),
                       ('diagnostics', 'diagnostic_msgs/msg/DiagnosticArray')]:
        assert topics.get(f'/lab1/{name}') == [kind], name
    assert not any(t in topics for t in ('/state', '/action', '/reward'))
    # Node names are discovered after the endpoints (up to seconds later under load).
    wanted = {'/lab1/env_node', '/lab1/agent_node'}
    assert monitor.spin_until(
        lambda: wanted <= set(monitor.get_fully_qualified_node_names()), 30), \
        monitor.get_fully_qualified_node_names()
    assert monitor.training_episodes()[0]['epsilon'] <= 0.5


def test_run_tool_execs_the_resolved_executable(ros_domain):
    import subprocess
    cmd = [resolve_executable('rl_tools', 'run'), 'rl_env_node', 'env_node',
           '--ros-args', '-p', 'map_name:=5x5']
    result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "'map_name'" in result.stderr
    missing = subprocess.run([resolve_executable('rl_tools', 'run'), 'rl_env_node', 'nope'],
                             env=ros_domain, capture_output=True, text=True, timeout=60)
    assert missing.returncode == 1 and "no executable 'nope'" in missing.stderr
