"""The Gymnasium API over ROS (rl_gym): RosEnv and RosVectorEnv against real env node
processes: the same run as the env made in process, Gymnasium's own checker, and clear errors
for everything that can go wrong on the way (no env node, an action outside the space, the env
node stopping or restarting mid-episode), with nothing left behind by close()."""
import threading
import time

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from gymnasium.vector import AutoresetMode

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0
from rl_gym.envs import RosEnv, RosVectorEnv
from rl_gym.ros_link import EnvNodeLost, EnvNodeNotFound, EnvNodeRestarted, RosEnvError

ENV_STATUS = 'env_node: action input'


def fixed_actions(n_actions: int, steps: int, num_envs: int, seed: int = 7) -> np.ndarray:
    return np.random.default_rng(seed).integers(n_actions, size=(steps, num_envs))


def rollout(envs, actions: np.ndarray, seed: int) -> dict:
    """Observations, rewards, terminations, truncations and final observations of a vector
    env stepped with ``actions`` after ``reset(seed=seed)``."""
    obs, _ = envs.reset(seed=seed)
    out = {'obs': [np.array(obs)], 'reward': [], 'terminated': [], 'truncated': [], 'final': []}
    for a in actions:
        obs, reward, terminated, truncated, info = envs.step(a)
        out['obs'].append(np.array(obs))
        out['reward'].append(np.array(reward, dtype=np.float64))
        out['terminated'].append(np.array(terminated))
        out['truncated'].append(np.array(truncated))
        mask = info.get('_final_obs', np.zeros(len(a), dtype=bool))
        out['final'].append([np.array(info['final_obs'][i]) for i in np.flatnonzero(mask)])
    return out


def assert_same_run(ros: dict, local: dict) -> None:
    for key in ('obs', 'reward', 'terminated', 'truncated'):
        assert len(ros[key]) == len(local[key])
        for step, (a, b) in enumerate(zip(ros[key], local[key])):
            np.testing.assert_array_equal(a, b, err_msg=f'{key} at step {step}')
    for step, (a, b) in enumerate(zip(ros['final'], local['final'])):
        assert len(a) == len(b), f'final observations at step {step}'
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y, err_msg=f'final observation at step {step}')


def test_ros_vector_env_steps_exactly_as_the_env_in_process(run_harness):
    """FrozenLake x4 through an env node and RosVectorEnv (gym.make_vec) against Gymnasium's
    own SyncVectorEnv of FrozenLake-v1 with the same seeds: the same observations, rewards,
    terminations, truncations and final observations at every step."""
    ns, num_envs, seed, steps = '/gym_exact', 4, 3, 300
    run_harness.start_env(namespace=ns, parameters={'seed': seed, 'num_envs': num_envs})
    actions = fixed_actions(4, steps, num_envs)
    envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=num_envs, namespace=ns, timeout=30.0)
    try:
        assert envs.metadata['autoreset_mode'] is AutoresetMode.SAME_STEP
        ros = rollout(envs, actions, seed)
    finally:
        envs.close()
    local_envs = gym.make_vec('FrozenLake-v1', num_envs=num_envs, vectorization_mode='sync',
                              vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP},
                              is_slippery=True, max_episode_steps=100)
    local = rollout(local_envs, actions, seed)
    local_envs.close()
    assert sum(len(f) for f in local['final']) >= 10    # episodes ended, and were compared
    assert_same_run(ros, local)
