"""The installed launch file starts what the demo starts, with the same parameter file and
namespace, and drives the nodes through their lifecycle as the demo does. launch_ros is not
installed here, so the file is read with ast, not run."""
from __future__ import annotations

import ast
import os

from ament_index_python.packages import get_package_share_directory

from rl_bringup import demo
from rl_runtime import run_launch
from rl_runtime.launching import resolve_executable

LAUNCH_FILE = os.path.join(get_package_share_directory('rl_bringup'), 'launch',
                           'frozenlake_demo.launch.py')


def keywords(call: ast.Call) -> dict:
    return {k.arg: k.value for k in call.keywords}


def calls(tree, name: str) -> list[ast.Call]:
    return [n for n in ast.walk(tree) if isinstance(n, ast.Call)
            and getattr(n.func, 'id', getattr(n.func, 'attr', None)) == name]


def demo_nodes() -> set[tuple[str, str]]:
    """The (package, executable) pairs the demo starts (through rl_runtime.run_launch)."""
    for package, executable in run_launch.RUN_NODES:
        resolve_executable(package, executable)    # they exist, as ros2 run finds them
    return set(run_launch.RUN_NODES)


def test_launch_file_starts_the_demos_nodes_with_its_parameters_and_namespace():
    with open(LAUNCH_FILE, encoding='utf-8') as f:
        tree = ast.parse(f.read())
    # managed_node(PACKAGE, EXECUTABLE, namespace, parameters), once per node of the demo.
    nodes = [c.args for c in calls(tree, 'managed_node')]
    launched = {(package.value, executable.value) for package, executable, *_ in nodes}
    assert launched == demo_nodes() == {('rl_env_node', 'env_node'),
                                        ('rl_agent_node', 'agent_node')}

    arguments = {keywords(c).get('name', c.args[0]).value: keywords(c)
                 for c in calls(tree, 'DeclareLaunchArgument')}
    assert arguments['namespace']['default_value'].value == demo.parse_args([]).namespace
    for _, _, namespace, parameters in nodes:  # in that namespace, with the params_file
        assert (ast.unparse(namespace), ast.unparse(parameters)) == ('namespace', 'parameters')
    assert "parameters = [LaunchConfiguration('params_file')]" in ast.unparse(tree)
    assert ast.unparse(arguments['params_file']['default_value']) == 'params_file'

    # params_file = os.path.join(get_package_share_directory(PKG), *PARTS): the demo's file.
    join = next(c for c in calls(tree, 'join')
                if calls(c, 'get_package_share_directory'))
    share = get_package_share_directory(join.args[0].args[0].value)
    path = os.path.join(share, *(a.value for a in join.args[1:]))
    assert path == demo.default_params_file() and os.path.isfile(path)


def test_launch_file_drives_each_node_through_its_lifecycle():
    """As the demo's launcher (rl_runtime.run_launch.ManagedRun): the node starts with
    autostart off, is configured, and activated once that configure ends in inactive."""
    with open(LAUNCH_FILE, encoding='utf-8') as f:
        tree = ast.parse(f.read())
    managed = next(n for n in ast.walk(tree)
                   if isinstance(n, ast.FunctionDef) and n.name == 'managed_node')
    node = keywords(calls(managed, 'LifecycleNode')[0])
    assert (ast.unparse(node['package']), ast.unparse(node['executable']),
            ast.unparse(node['name'])) == ('package', 'executable', 'executable')
    assert ast.unparse(node['parameters']) == "parameters + [{'autostart': False}]"
    handler = keywords(calls(managed, 'OnStateTransition')[0])
    assert (handler['start_state'].value, handler['goal_state'].value) == (
        'configuring', 'inactive')
    assert ast.unparse(handler['entities']) == '[transition(Transition.TRANSITION_ACTIVATE)]'
    returned = next(n for n in ast.walk(managed) if isinstance(n, ast.Return)
                    and isinstance(n.value, ast.List))
    assert ast.unparse(returned.value) == \
        '[node, activate, transition(Transition.TRANSITION_CONFIGURE)]'
