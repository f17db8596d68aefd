"""Invalid parameters stop a node at start-up with a message naming the parameter."""
import subprocess

import pytest

from rl_runtime.launching import node_command


def run_node(env, package, exe, params, extra=()):
    cmd = node_command(package, exe, parameters=params, extra_ros_args=tuple(extra))
    return subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize('params,name', [
    ({'is_slippery': 'maybe'}, 'is_slippery'),
    ({'map_name': '5x5'}, 'map_name'),
    ({'max_episode_steps': 0}, 'max_episode_steps'),
    ({'desc': ['SFX', 'FFG']}, 'desc'),
    ({'env_id': 'NoSuchEnv-v0'}, 'env_id'),
    ({'env_id': 'no_such_module:Env-v0'}, 'env_id'),
    ({'env_id': 'CliffWalking-v1', 'env_kwargs': 'no_such_kwarg: 1'}, 'env_kwargs'),
    ({'num_envs': 0}, 'num_envs'),
    ({'num_envs': 2, 'lanes': 3}, 'lanes'),    # more lanes than envs
    ({'map_nam': '4x4'}, 'map_nam'),          # a typo is refused, not ignored
])
def test_env_node_refuses(ros_domain, params, name):
    result = run_node(ros_domain, 'rl_env_node', 'env_node', params)
    assert result.returncode == 2, result.stderr
    assert f"invalid parameter '{name}'" in result.stderr
    assert 'Traceback' not in result.stderr


@pytest.mark.parametrize('params,name', [
    ({'learning_rate': -0.1}, 'learning_rate'),
    ({'discount': 1.5}, 'discount'),
    ({'epsilon': 2.0}, 'epsilon'),
    ({'mode': 'explore'}, 'mode'),
    ({'algorithm': 'sarsa_lambda'}, 'algorithm'),
    ({'load_path': '/nonexistent/q.npz'}, 'load_path'),
    ({'resume': True}, 'resume'),                                  # the shared checkpoint block
    ({'algorithm': 'value_iteration', 'stop_rule': 'converged'}, 'stop_rule'),
    ({'algorithm': 'a3c_worker', 'stop_rule': 'converged'}, 'stop_rule'),
])
def test_agent_node_refuses(ros_domain, params, name):
    result = run_node(ros_domain, 'rl_agent_node', 'agent_node', params)
    assert result.returncode == 2, result.stderr
    assert f"invalid parameter '{name}'" in result.stderr
    assert 'Traceback' not in result.stderr


def test_params_file_errors_name_the_parameter(ros_domain, tmp_path):
    params = tmp_path / 'bad.yaml'
    params.write_text('/**/env_node:\n  ros__parameters:\n    is_slippery: maybe\n')
    cmd = node_command('rl_env_node', 'env_node', params_file=str(params))
    result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2
    assert "invalid parameter 'is_slippery'" in result.stderr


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
