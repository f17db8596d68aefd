"""Env steps and wall time for the A2C twin to learn slippery FrozenLake 4x4, per worker count.

    scripts/ros_env.sh python rl_agent_node/test/a2c_scaling.py --workers 1 2 4 8 --seeds 5

Every ``--eval-every`` env steps the learner's greedy policy is scored exactly (the probability
of reaching the goal within the 100-step limit); a run stops at the first score >= --target.
Also the tests' helper: ``frozen_lake_success`` and ``steps_to_target``.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time

from rl_agent_node.a2c import A2CRun, train_a2c
from rl_agent_node.actor_critic import ActorCriticConfig
from rl_agent_node.finite_horizon import policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model

LAKE = FrozenLakeConfig()          # 4x4, slippery, truncated after 100 steps
MODEL = tabular_model(make_frozen_lake(LAKE))


def make_lake():
    return make_frozen_lake(LAKE)


def frozen_lake_success(policy) -> float:
    """The exact probability that ``policy`` reaches the goal within the step limit."""
    return policy_return(MODEL, policy, LAKE.max_episode_steps)


def steps_to_target(workers: int, config: ActorCriticConfig, seed: int, max_env_steps: int,
                    eval_every: int = 1000, target: float = 0.70) -> A2CRun:
    return train_a2c(make_lake, workers, config, seed, max_env_steps, eval_every,
                     frozen_lake_success, stop_at=target)


def _spread(values) -> str:
    if not values:
        return '-'
    return f'{statistics.median(values):,.0f} [{min(values):,.0f}, {max(values):,.0f}]'


def _spread_seconds(values) -> str:
    if not values:
        return '-'
    return f'{statistics.median(values):.1f} [{min(values):.1f}, {max(values):.1f}]'


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--workers', type=int, nargs='+', default=[1, 2, 4, 8])
    parser.add_argument('--seeds', type=int, default=5, help='seeds 0 .. N-1 per setting')
    parser.add_argument('--first-seed', type=int, default=0)
    parser.add_argument('--max-steps', type=int, default=200_000)
    parser.add_argument('--eval-every', type=int, default=1000)
    parser.add_argument('--target', type=float, default=0.70)
    parser.add_argument('--config', default='{}',
                        help='JSON of ActorCriticConfig overrides, e.g. {"n_steps": 10}')
    parser.add_argument('--verbose', action='store_true', help='one line per run')
    args = parser.parse_args(argv)
    config = ActorCriticConfig(**json.loads(args.config))
    print(f'config: {json.dumps(config.as_dict())}')
    print(f'| workers | reached {args.target} | env steps: median [min, max] | '
          f'episodes: median [min, max] | wall s: median [min, max] |')
    print('|---|---|---|---|---|')
    for workers in args.workers:
        steps, episodes, seconds = [], [], []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            start = time.perf_counter()
            run = steps_to_target(workers, config, seed, args.max_steps, args.eval_every,
                                  args.target)
            elapsed = time.perf_counter() - start
            if args.verbose:
                print(f'  W={workers} seed={seed}: {run.steps_to_target} steps, '
                      f'{elapsed:.1f} s, last score {run.evaluations[-1][1]:.3f}', flush=True)
            if run.steps_to_target is not None:
                steps.append(run.steps_to_target)
                episodes.append(run.episodes)
                seconds.append(elapsed)
        print(f'| {workers} | {len(steps)}/{args.seeds} | {_spread(steps)} | '
              f'{_spread(episodes)} | {_spread_seconds(seconds)} |', flush=True)


if __name__ == '__main__':
    main()
