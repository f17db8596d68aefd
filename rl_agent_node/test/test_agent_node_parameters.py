"""Invalid agent and learner parameters are refused at start-up naming the parameter: the
checks of the config layer the nodes run (``rl_core.config.build_configs`` over the configs
their ``parameter_configs`` pick, then the agent's ``check_configs``). tests/ starts each
executable once to check the exit status and message (tests/test_bad_parameters.py,
tests/test_a3c_nodes.py)."""
import pytest

from rl_agent_node import a3c_learner, checkpoints
from rl_agent_node.algorithms import ALGORITHMS, EnvSpec
from rl_agent_node.agent_node import check_configs, parameter_configs
from rl_core.config import ConfigError, build_configs


def agent_start_up(values: dict):
    config, _, stop_config = build_configs(parameter_configs(values), values, 'agent_node')
    return check_configs(config, stop_config)


@pytest.mark.parametrize('values,name', [
    ({'learning_rate': -0.1}, 'learning_rate'),
    ({'discount': 1.5}, 'discount'),
    ({'epsilon': 2.0}, 'epsilon'),
    ({'mode': 'explore'}, 'mode'),
    ({'algorithm': 'sarsa_lambda'}, 'algorithm'),
    ({'load_path': '/nonexistent/q.npz'}, 'load_path'),
    ({'resume': True}, 'resume'),                                  # the shared checkpoint block
    ({'algorithm': 'value_iteration', 'stop_rule': 'converged'}, 'stop_rule'),
    ({'algorithm': 'a3c_worker', 'stop_rule': 'converged'}, 'stop_rule'),
    ({'stop_rule': 'converged', 'train_episodes': 10, 'min_train_episodes': 100},
     'train_episodes'),
    ({'lerning_rate': 0.1}, 'lerning_rate'),                       # a typo is refused
    # The planners.
    ({'algorithm': 'value_iteration', 'tolerance': 0.0}, 'tolerance'),
    ({'algorithm': 'value_iteration', 'tolerance': -1e-6}, 'tolerance'),
    ({'algorithm': 'policy_iteration', 'discount': 1.5}, 'discount'),
    ({'algorithm': 'value_iteration', 'discount': -0.1}, 'discount'),
    ({'algorithm': 'q_network', 'discount': 2.0}, 'discount'),
    ({'algorithm': 'value_iter'}, 'algorithm'),
    ({'algorithm': 'value_iteration', 'reward_convention': 'mine'}, 'reward_convention'),
    # The bandit strategies.
    ({'algorithm': 'epsilon_greedy', 'epsilon': -0.1}, 'epsilon'),
    ({'algorithm': 'ucb_hoeffding', 'p': 1.0}, 'p'),
    ({'algorithm': 'ucb_hoeffding', 'p': 0.0}, 'p'),
    ({'algorithm': 'ucb1', 'epsilon': 0.1}, 'epsilon'),   # not a parameter of UCB1
    # The learners over observation vectors.
    ({'algorithm': 'dqn', 'epsilon': 0.1, 'epsilon_min': 0.5}, 'epsilon_min'),
    ({'algorithm': 'dqn', 'buffer_size': 0}, 'buffer_size'),
    ({'algorithm': 'dqn', 'n_steps': 64}, 'n_steps'),      # PPO's, not DQN's
    ({'algorithm': 'ppo', 'clip_range': 0.0}, 'clip_range'),
    ({'algorithm': 'ppo', 'activation': 'gelu'}, 'activation'),
    ({'algorithm': 'a2c', 'n_epochs': 4}, 'n_epochs'),
    ({'algorithm': 'td3', 'policy_delay': 0}, 'policy_delay'),
    ({'algorithm': 'ppo', 'stop_rule': 'converged'}, 'stop_rule'),
    ({'algorithm': 'ppo', 'train_until_solved': True, 'solved_return': 1e13},
     'solved_return'),
])
def test_the_agent_node_refuses(values, name):
    with pytest.raises(ConfigError) as err:
        agent_start_up(values)
    assert err.value.name == name
    assert f"invalid parameter '{name}'" in str(err.value)


def test_a_checkpoint_of_another_algorithm_is_refused_naming_load_path(tmp_path):
    entry = ALGORITHMS['expected_sarsa']
    algorithm = entry.build(entry.config_cls(), EnvSpec('FrozenLake-v1', 16, 4), 0, 1, None)
    path = str(tmp_path / 'sarsa.npz')
    checkpoints.save(path, checkpoints.AgentState('expected_sarsa', 5, 5, 'train'), algorithm)
    with pytest.raises(ConfigError, match='is a expected_sarsa checkpoint') as err:
        agent_start_up({'load_path': path})
    assert err.value.name == 'load_path'
    assert agent_start_up({'algorithm': 'expected_sarsa', 'load_path': path})[0] == path


@pytest.mark.parametrize('values,name', [
    ({'resume': True}, 'resume'),
    ({'max_gradient_norm_accepted': 0.5}, 'max_gradient_norm_accepted'),
    ({'n_states': 0}, 'n_states'),
    ({'publish_evry': 2}, 'publish_evry'),          # a typo is refused, not ignored
])
def test_the_a3c_learner_refuses(values, name):
    with pytest.raises(ConfigError) as err:
        build_configs(a3c_learner.parameter_configs(values), values, 'a3c_learner')
    assert err.value.name == name
