"""Invalid parameters stop a node at start-up with a message naming the parameter."""
import subprocess

from rl_runtime.launching import node_command


def run_node(env, package, exe, params, extra=()):
    cmd = node_command(package, exe, parameters=params, extra_ros_args=tuple(extra))
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)


# The checks themselves are the config layer's, tested without a process in
# rl_env_node/test/test_env_node_parameters.py and
# rl_agent_node/test/test_agent_node_parameters.py; here each executable is started once, for
# the exit status and the one line naming the parameter.

def test_the_agent_node_exits_2_naming_an_unknown_parameter(ros_domain):
    result = run_node(ros_domain, 'rl_agent_node', 'agent_node', {'lerning_rate': 0.1})
    assert result.returncode == 2, result.stderr
    assert "invalid parameter 'lerning_rate': unknown parameter for node 'agent_node'" \
        in result.stderr
    assert 'Traceback' not in result.stderr


def test_params_file_errors_name_the_parameter(ros_domain, tmp_path):
    params = tmp_path / 'bad.yaml'
    params.write_text('/**/env_node:\n  ros__parameters:\n    is_slippery: maybe\n')
    cmd = node_command('rl_env_node', 'env_node', params_file=str(params))
    result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "invalid parameter 'is_slippery'" in result.stderr
    assert 'Traceback' not in result.stderr


def test_help_lists_every_parameter_with_its_description_for_the_chosen_algorithm(ros_domain):
    """``NODE --help [--ros-args -p ...]``: what ``ros2 param describe`` would show, exit 0."""
    exe = node_command('rl_agent_node', 'agent_node')[0]
    result = subprocess.run([exe, '--help', '--ros-args', '-p', 'algorithm:=ucb1'],
                            env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    lines = result.stdout.splitlines()
    assert lines[0].startswith('usage: agent_node [-h] [--ros-args')
    assert lines[2].startswith('agent_node parameters')
    assert "  algorithm (str) = 'ucb1'" in lines
    assert '  exploration (float) = 2.0' in lines             # ucb1's own parameter
    assert not any(line.startswith('  use_sim_time') for line in lines)
    assert '  stop_rule (str) = ' + repr('none') in lines
    described = lines[lines.index('  stop_rule (str) = ' + repr('none')) + 1]
    assert 'converged' in described
