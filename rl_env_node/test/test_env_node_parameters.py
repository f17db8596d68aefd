"""Invalid env node parameters are refused at start-up naming the parameter: the checks of
the config layer the node runs (``rl_core.config.build_configs`` over the configs
``env_node.parameter_configs`` picks). tests/test_bad_parameters.py starts the node once to
check the exit status and message."""
import pytest

from rl_core.config import ConfigError, build_configs
from rl_env_node.env_node import parameter_configs


def start_up(values: dict) -> list:
    return build_configs(parameter_configs(values), values, 'env_node')


@pytest.mark.parametrize('values,name', [
    ({'is_slippery': 'maybe'}, 'is_slippery'),
    ({'map_name': '5x5'}, 'map_name'),
    ({'max_episode_steps': 0}, 'max_episode_steps'),
    ({'desc': ['SFX', 'FFG']}, 'desc'),
    ({'env_id': 'NoSuchEnv-v0'}, 'env_id'),
    ({'env_id': 'no_such_module:Env-v0'}, 'env_id'),
    ({'num_envs': 0}, 'num_envs'),
    ({'num_envs': 2, 'lanes': 3}, 'lanes'),    # more lanes than envs
    ({'map_nam': '4x4'}, 'map_nam'),          # a typo is refused, not ignored
    # The bandit env's own parameters.
    ({'env_id': 'Bandit-v0', 'probs': [0.2, 1.5], 'arms': 2}, 'probs'),
    ({'env_id': 'Bandit-v0', 'probs': [-0.5], 'arms': 1}, 'probs'),
    ({'env_id': 'Bandit-v0', 'arms': 0}, 'arms'),
    ({'env_id': 'Bandit-v0', 'probs': [0.2, 0.5]}, 'probs'),   # two values for ten arms
    ({'env_id': 'Bandit-v0', 'map_name': '4x4'}, 'map_name'),  # FrozenLake's, not the bandit's
])
def test_the_env_node_refuses(values, name):
    with pytest.raises(ConfigError) as err:
        start_up(values)
    assert err.value.name == name
    assert f"invalid parameter '{name}'" in str(err.value)


def test_good_values_and_the_middlewares_own_parameters_are_accepted():
    values = {'num_envs': 4, 'lanes': 2, 'map_name': '8x8', 'use_sim_time': True,
              'qos_overrides./state.depth': 5}
    config, env_config = build_configs(parameter_configs(values), values, 'env_node',
                                       also=('use_sim_time', 'qos_overrides.'))
    assert (config.num_envs, config.lanes, env_config.map_name) == (4, 2, '8x8')
    with pytest.raises(ConfigError, match="'use_sim_time'"):
        start_up({'use_sim_time': True})          # unknown unless the node says it has it
