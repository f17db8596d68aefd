import pytest
from gymnasium.utils.env_checker import check_env

from rl_env_node.envs.frozen_lake import FrozenLakeConfig, describe, make_frozen_lake
from rl_core.config import ConfigError


def test_step_limit_is_the_configured_one():
    env = make_frozen_lake(FrozenLakeConfig(map_name='8x8', max_episode_steps=200))
    assert env.spec.max_episode_steps == 200
    env.reset(seed=0)
    for t in range(200):
        _, _, terminated, truncated, _ = env.step(3)   # UP into the wall: never terminates
        if terminated:
            pytest.skip('slipped into a hole')
    assert truncated and not terminated


def test_custom_map_and_env_checker():
    cfg = FrozenLakeConfig(desc=('SFF', 'FHF', 'FFG'), is_slippery=False)
    env = make_frozen_lake(cfg)
    check_env(env.unwrapped, skip_render_check=True)
    assert env.observation_space.n == 9
    d = describe(cfg, env)
    assert d['map'] == ['SFF', 'FHF', 'FFG'] and d['action_space'] == {'type': 'Discrete', 'n': 4}


def test_seeded_resets_repeat():
    a, b = (make_frozen_lake(FrozenLakeConfig()) for _ in range(2))
    a.reset(seed=5), b.reset(seed=5)
    assert [a.step(1)[0] for _ in range(30)] == [b.step(1)[0] for _ in range(30)]


@pytest.mark.parametrize('kw,name', [
    ({'map_name': '5x5'}, 'map_name'), ({'desc': ('SF', 'F')}, 'desc'),
    ({'desc': ('SX', 'FG')}, 'desc'), ({'desc': ('FF', 'FG')}, 'desc'),
    ({'is_slippery': 'maybe'}, 'is_slippery'), ({'max_episode_steps': 0}, 'max_episode_steps'),
])
def test_invalid_config_names_the_parameter(kw, name):
    with pytest.raises(ConfigError) as err:
        FrozenLakeConfig(**kw)
    assert err.value.name == name
