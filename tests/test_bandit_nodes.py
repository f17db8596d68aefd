"""Bandits through real node processes: the same run as in-process, and bad parameters."""
from __future__ import annotations

import subprocess

import numpy as np
import pytest
import rclpy

from rl_bringup.bandit_nodes import BanditNodes, bandit_monitor, bandit_parameters
from rl_experiments.bandit_runs import run_bandits
from rl_runtime.launching import node_command
from rl_env_node.envs.bandit import BanditConfig

THETA = (0.30, 0.55, 0.20, 0.80, 0.45, 0.60, 0.10, 0.70, 0.35, 0.50)


@pytest.fixture
def ros(ros_domain):
    rclpy.init()
    try:
        yield ros_domain
    finally:
        rclpy.try_shutdown()


def through_nodes(tmp_path, env_config, algorithm, parameters, env_seed, agent_seed,
                  record_actions):
    env_params, agent_params = bandit_parameters(env_config, env_seed, algorithm, parameters,
                                                 agent_seed)
    monitor = bandit_monitor(namespace='/bandit_test', record_actions=record_actions)
    try:
        with BanditNodes(monitor, str(tmp_path), namespace='/bandit_test',
                         env_parameters=env_params, agent_parameters=agent_params) as nodes:
            nodes.start()
            return nodes.wait_episode(timeout=120.0)
    finally:
        monitor.destroy_node()


@pytest.mark.parametrize('algorithm,parameters,horizon,record_actions', [
    ('ucb1', {}, 2000, False),
    ('epsilon_greedy', {'epsilon': 0.2}, 500, True),
    ('thompson', {}, 500, False),
])
def test_a_node_run_is_the_in_process_run_with_the_same_seeds(ros, tmp_path, algorithm,
                                                              parameters, horizon,
                                                              record_actions):
    config = BanditConfig(arms=len(THETA), probs=THETA, horizon=horizon)
    node = through_nodes(tmp_path, config, algorithm, parameters, env_seed=5, agent_seed=77,
                         record_actions=record_actions)
    local = run_bandits(config, algorithm, parameters, [5], agent_seeds=[77], record=True)
    assert node.missing_regret == 0, 'the monitor missed regret rows'
    assert np.allclose(node.cumulative_regret, local.regret[0])
    # The arms' values are distinct, so each pull's expected regret names the arm pulled:
    # the node run pulled exactly the in-process run's arms.
    gaps = max(THETA) - np.array(THETA)
    assert len(set(gaps)) == len(gaps)
    arms = np.abs(node.expected_regret[:, None] - gaps[None, :]).argmin(axis=1)
    assert np.array_equal(arms, local.actions[0])
    if record_actions:
        # The agent's action stream says the same wherever the monitor heard it (it joins a
        # few pulls late: discovery races the first pulls).
        seen = node.actions >= 0
        assert seen.sum() > horizon // 2
        assert np.array_equal(node.actions[seen], local.actions[0][seen])
    assert np.array_equal(node.counts, local.counts[0])
    assert np.allclose(node.q, local.q[0])


def test_integer_probabilities_are_accepted_as_a_double_array(ros_domain, tmp_path):
    # [0, 1] is an integer array to ROS; the config takes it as probabilities 0.0 and 1.0.
    cmd = node_command('rl_env_node', 'env_node', parameters=dict(
        env_id='Bandit-v0', arms=2, probs=[0, 1]))
    proc = subprocess.Popen(cmd, env=ros_domain, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True, start_new_session=True)
    try:
        line = proc.stdout.readline()
        assert 'serving Bandit-v0' in line, line
    finally:
        proc.terminate()
        proc.wait(10)
