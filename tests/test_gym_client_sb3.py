"""Stable-Baselines3 through the nodes: PPO learns non-slippery FrozenLake served by an env
node, through RosVectorEnv and rl_gym.sb3's VecEnv adapter. Stable-Baselines3 and PyTorch are
the optional extra (requirements-sb3.txt); without them this test is skipped, saying so."""
import gymnasium as gym
import numpy as np
import pytest

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0

pytest.importorskip('stable_baselines3', reason='the optional extra is not installed: '
                    'scripts/ros_env.sh pip install -r requirements-sb3.txt -c constraints.txt')

from stable_baselines3 import PPO  # noqa: E402

from rl_gym.sb3 import Sb3VecEnv  # noqa: E402

# The shortest path from start to goal on the 4x4 map: every greedy episode takes it.
SHORTEST = 6


def greedy_episodes(model, envs, num_envs: int):
    """(returns, lengths) of the first episode of every env under the greedy policy."""
    obs = envs.reset()
    returns, lengths = np.zeros(num_envs), np.zeros(num_envs, dtype=int)
    done_once = np.zeros(num_envs, dtype=bool)
    for _ in range(100):
        action, _ = model.predict(obs, deterministic=True)
        obs, reward, dones, _ = envs.step(action)
        returns[~done_once] += reward[~done_once]
        lengths[~done_once] += 1
        done_once |= dones
        if done_once.all():
            break
    return returns, lengths


def test_sb3_ppo_learns_frozenlake_through_the_env_node(run_harness):
    """PPO trains through the nodes, 1024 steps at a time, until its greedy policy takes every
    env to the goal on the shortest path (the optimum), within 8192 steps."""
    import torch
    torch.set_num_threads(1)   # a small MLP: more threads only contend for the two cores
    ns, num_envs = '/gym_sb3', 8
    run_harness.start_env(namespace=ns, parameters={'seed': 0, 'num_envs': num_envs,
                                                    'is_slippery': False})
    envs = Sb3VecEnv(gym.make_vec('rl_ros2/RosEnv-v0', num_envs=num_envs, namespace=ns,
                                  timeout=30.0))
    try:
        model = PPO('MlpPolicy', envs, n_steps=32, batch_size=64, n_epochs=4,
                    learning_rate=1e-2, ent_coef=0.0, gamma=0.9, seed=0, device='cpu')
        while model.num_timesteps < 8192:
            model.learn(total_timesteps=1024, reset_num_timesteps=False)
            returns, lengths = greedy_episodes(model, envs, num_envs)
            if (returns == 1).all() and (lengths == SHORTEST).all():
                break
    finally:
        envs.close()
    print(f'PPO through the env node: optimal after {model.num_timesteps} steps')
    np.testing.assert_array_equal(returns, np.ones(num_envs))
    np.testing.assert_array_equal(lengths, np.full(num_envs, SHORTEST))
