"""Gymnasium FrozenLake with a validated config and its exact transition model."""
from __future__ import annotations

from dataclasses import dataclass

import gymnasium as gym
from gymnasium.envs.toy_text.frozen_lake import MAPS

from rl_core.config import ConfigError, ValidatedConfig, param
from rl_core.tabular_model import TabularModel
from rl_env_node.envs import gym_env

ENV_ID = 'FrozenLake-v1'
# Gymnasium's FrozenLake with our vector entry point: gym.make_vec(VECTOR_ID, num_envs=N, ...)
# steps N envs with array operations (frozen_lake_vector.py); gym.make(VECTOR_ID) is the
# plain single env.
VECTOR_ID = 'rl_ros2/FrozenLake-v1'
ACTION_NAMES = ('LEFT', 'DOWN', 'RIGHT', 'UP')
ACTION_ARROWS = ('←', '↓', '→', '↑')


@dataclass(frozen=True)
class FrozenLakeConfig(ValidatedConfig):
    map_name: str = param('4x4', 'Built-in map; ignored when desc is given.',
                          choices=tuple(MAPS))
    desc: tuple[str, ...] = param(
        (), 'Custom map rows of S (start), F (frozen), H (hole), G (goal); empty uses map_name.')
    is_slippery: bool = param(True, 'Slippery ice: the intended move happens with '
                                    'probability 1/3, each perpendicular move with 1/3.')
    max_episode_steps: int = param(100, 'Steps after which an episode is truncated.',
                                   low=1, high=1_000_000)

    def validate(self) -> None:
        if not self.desc:
            return
        width = len(self.desc[0])
        if any(len(row) != width for row in self.desc) or width == 0:
            raise ConfigError('desc', 'rows must be non-empty and of equal length')
        cells = ''.join(self.desc)
        if set(cells) - set('SFHG'):
            raise ConfigError('desc', f'unknown cells {sorted(set(cells) - set("SFHG"))}')
        if cells.count('S') != 1 or 'G' not in cells:
            raise ConfigError('desc', 'needs exactly one S and at least one G')

    @property
    def rows(self) -> tuple[str, ...]:
        return self.desc or tuple(MAPS[self.map_name])


def make_frozen_lake(config: FrozenLakeConfig) -> gym.Env:
    """``gym.make`` with the config; the step limit is always explicit (see README traps)."""
    return gym.make(ENV_ID, desc=list(config.rows), is_slippery=config.is_slippery,
                    max_episode_steps=config.max_episode_steps)


def make_frozen_lake_vector(config: FrozenLakeConfig, num_envs: int):
    """The vector env the env node serves (any map, slippery or not, its step limit)."""
    return gym.make_vec(VECTOR_ID, num_envs=num_envs, desc=list(config.rows),
                        is_slippery=config.is_slippery,
                        max_episode_steps=config.max_episode_steps)


def tabular_model(env) -> TabularModel:
    """The exact MDP of a FrozenLake env (single or vector)."""
    return gym_env.tabular_model(getattr(env, 'base', None) or env.unwrapped)


def describe(config: FrozenLakeConfig, env) -> dict:
    """The env part of the latched description topic (single or vector env)."""
    obs = getattr(env, 'single_observation_space', env.observation_space)
    act = getattr(env, 'single_action_space', env.action_space)
    return {
        'env_id': ENV_ID,
        'observation_space': {'type': 'Discrete', 'n': int(obs.n)},
        'action_space': {'type': 'Discrete', 'n': int(act.n)},
        'action_names': list(ACTION_NAMES),
        'map': list(config.rows),
        'parameters': config.as_dict(),
    }


if VECTOR_ID not in gym.registry:
    gym.register(id=VECTOR_ID, entry_point='gymnasium.envs.toy_text.frozen_lake:FrozenLakeEnv',
                 vector_entry_point='rl_env_node.envs.frozen_lake_vector:FrozenLakeVectorEnv',
                 kwargs={'map_name': '4x4'}, max_episode_steps=100)
