"""Stable-Baselines3 PPO on CartPole-v1 served by an env node, beside the same script on an
in-process vector env.

Needs the optional extra (Stable-Baselines3 and PyTorch):

    scripts/ros_env.sh pip install -r requirements-sb3.txt -c constraints.txt
    scripts/ros_env.sh python examples/sb3_cartpole.py            # both runs, wall-clock each

By default it starts its own env node (CartPole-v1, --num-envs envs, in /sb3_cartpole); with
--namespace NS it trains on the env node already running there. Each run trains until the mean
return of its last 100 episodes reaches CartPole-v1's reward threshold (475), or --max-steps,
and prints its wall-clock time. --only ros / --only in-process runs one of the two.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
import time

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode

import rl_gym  # noqa: F401 - registers rl_ros2/RosEnv-v0
from rl_gym.sb3 import Sb3VecEnv

from stable_baselines3 import PPO  # noqa: E402 - after rl_gym.sb3 said how to install it
from stable_baselines3.common.callbacks import BaseCallback  # noqa: E402
from stable_baselines3.common.vec_env import VecMonitor  # noqa: E402

ENV_ID = 'CartPole-v1'
EPISODES = 100   # the threshold is a mean over this many episodes (Gymnasium's convention)


class UntilThreshold(BaseCallback):
    """Stops training once the last EPISODES episodes' mean return reaches ``threshold``."""

    def __init__(self, threshold: float):
        super().__init__()
        self.threshold = threshold
        self.reached_at: int | None = None

    def mean_return(self) -> float | None:
        episodes = self.model.ep_info_buffer
        if len(episodes) < EPISODES:
            return None
        return float(np.mean([e['r'] for e in list(episodes)[-EPISODES:]]))

    def _on_step(self) -> bool:
        mean = self.mean_return()
        if mean is not None and mean >= self.threshold:
            self.reached_at = self.num_timesteps
            return False
        return True


def train(envs, seed: int, max_steps: int, threshold: float) -> tuple[float, int | None, float]:
    """(seconds, steps when the threshold was reached or None, last mean return)."""
    envs = VecMonitor(Sb3VecEnv(envs))
    # RL Zoo's tuned PPO for CartPole-v1 (8 envs there), linear schedules as constants.
    model = PPO('MlpPolicy', envs, n_steps=32, batch_size=256, gae_lambda=0.8, gamma=0.98,
                n_epochs=20, ent_coef=0.0, learning_rate=1e-3, clip_range=0.2, seed=seed,
                device='cpu', verbose=0)
    until = UntilThreshold(threshold)
    start = time.perf_counter()
    try:
        model.learn(total_timesteps=max_steps, callback=until)
    finally:
        envs.close()
    return time.perf_counter() - start, until.reached_at, until.mean_return() or float('nan')


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--num-envs', type=int, default=8)
    p.add_argument('--seed', type=int, default=0)
    p.add_argument('--max-steps', type=int, default=300_000)
    p.add_argument('--namespace', help='train on the env node running in this namespace '
                                       '(default: start one in /sb3_cartpole)')
    p.add_argument('--only', choices=('ros', 'in-process'))
    p.add_argument('--torch-threads', type=int, default=1,
                   help='PyTorch threads (a small MLP: more only contend with the env node)')
    args = p.parse_args(argv)
    import torch
    torch.set_num_threads(args.torch_threads)
    threshold = gym.spec(ENV_ID).reward_threshold
    results = []
    print(f'SB3 PPO on {ENV_ID}, {args.num_envs} envs, seed {args.seed}, until the mean return '
          f'of {EPISODES} episodes reaches {threshold:g} (at most {args.max_steps} steps):',
          flush=True)

    def report(name: str, outcome: tuple) -> None:
        seconds, reached, mean = outcome
        said = f'reached after {reached} steps' if reached is not None else \
            f'NOT reached (last mean {mean:.1f})'
        print(f'  {name:34s} {seconds:8.1f} s wall-clock, {said}', flush=True)

    if args.only != 'in-process':
        launch = None
        ns = args.namespace
        if ns is None:
            from rl_runtime.launching import Launch
            ns = '/sb3_cartpole'
            launch = Launch(tempfile.mkdtemp(prefix='sb3_cartpole_'))
            launch.node('rl_env_node', 'env_node', namespace=ns,
                        parameters={'env_id': ENV_ID, 'num_envs': args.num_envs,
                                    'seed': args.seed})
        try:
            envs = gym.make_vec('rl_ros2/RosEnv-v0', num_envs=args.num_envs, namespace=ns,
                                timeout=60.0)
            results.append((f'env node in {ns} + RosVectorEnv',
                            train(envs, args.seed, args.max_steps, threshold)))
            report(*results[-1])
        finally:
            if launch is not None:
                launch.stop_all()
    if args.only != 'ros':
        envs = gym.make_vec(ENV_ID, num_envs=args.num_envs, vectorization_mode='sync',
                            vector_kwargs={'autoreset_mode': AutoresetMode.SAME_STEP})
        results.append(('in process, SyncVectorEnv', train(envs, args.seed, args.max_steps,
                                                            threshold)))
        report(*results[-1])
    return 0 if all(r[1][1] is not None for r in results) else 1


if __name__ == '__main__':
    sys.exit(main())
