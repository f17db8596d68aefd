"""Any Gymnasium loop on an env node: random actions on the env node in ``--namespace``.

    scripts/ros_env.sh python examples/gym_random_agent.py --namespace /lab1 --num-envs 8
"""
import argparse

import gymnasium as gym
import numpy as np

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0

p = argparse.ArgumentParser()
p.add_argument('--namespace', default='/lab1')
p.add_argument('--num-envs', type=int, default=1)
p.add_argument('--steps', type=int, default=1000)
args = p.parse_args()

envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=args.num_envs, namespace=args.namespace)
print(f'{envs.description["env_id"]} x{envs.num_envs}: observations {envs.single_observation_space}'
      f', actions {envs.single_action_space}')
obs, _ = envs.reset()
returns, ended, total = np.zeros(envs.num_envs), [], 0.0
for _ in range(args.steps):
    obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
    returns += reward
    for i in np.flatnonzero(terminated | truncated):
        ended.append(returns[i])
        returns[i] = 0.0
envs.close()
print(f'{args.steps} steps of {args.num_envs} envs: {len(ended)} episodes ended, mean return '
      f'{np.mean(ended) if ended else float("nan"):.2f}')
