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
                    eval_every: int = 1000, target: float | None = 0.70) -> A2CRun:
    """A run that stops at the first score >= ``target`` (None: runs the whole budget)."""
    return train_a2c(make_lake, workers, config, seed, max_env_steps, eval_every,
                     frozen_lake_success, stop_at=target)


def _spread(values, form: str = ',.0f') -> str:
    if not values:
        return '-'
    return (f'{statistics.median(values):{form}} '
            f'[{min(values):{form}}, {max(values):{form}}]')


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--workers', type=int, nargs='+', default=[1, 2, 4, 8])
    parser.add_argument('--seeds', type=int, default=5, help='seeds per setting')
    parser.add_argument('--first-seed', type=int, default=0)
    parser.add_argument('--max-steps', type=int, default=200_000)
    parser.add_argument('--eval-every', type=int, default=1000)
    parser.add_argument('--target', type=float, default=0.70)
    parser.add_argument('--keep-going', action='store_true',
                        help='train the whole budget and report how the score holds up')
    parser.add_argument('--config', default='{}',
                        help='JSON of ActorCriticConfig overrides, e.g. {"n_steps": 10}')
    parser.add_argument('--verbose', action='store_true', help='one line per run')
    args = parser.parse_args(argv)
    config = ActorCriticConfig(**json.loads(args.config))
    print(f'config: {json.dumps(config.as_dict())}')
    header = (f'| workers | reached {args.target} | env steps to it: median [min, max] | '
              f'episodes to it | wall s to it |')
    if args.keep_going:
        header += (f' final score: median [min, max] | last quarter of evaluations >= '
                   f'{args.target} |')
    print(header)
    print('|---' * (header.count('|') - 1) + '|')
    for workers in args.workers:
        steps, episodes, seconds, finals, held = [], [], [], [], []
        for seed in range(args.first_seed, args.first_seed + args.seeds):
            start = time.perf_counter()
            run = steps_to_target(workers, config, seed, args.max_steps, args.eval_every,
                                  None if args.keep_going else args.target)
            elapsed = time.perf_counter() - start
            first = next(((n, i) for i, (n, score) in enumerate(run.evaluations)
                          if score >= args.target), None)
            if args.verbose:
                print(f'  W={workers} seed={seed}: {first[0] if first else None} steps, '
                      f'{elapsed:.1f} s, last score {run.evaluations[-1][1]:.3f}', flush=True)
            if first:
                steps.append(first[0])
                seconds.append(elapsed * first[0] / run.env_steps)   # as if it stopped there
                episodes.append(run.episodes)
            last = run.evaluations[len(run.evaluations) * 3 // 4:]
            finals.append(run.evaluations[-1][1])
            held.append(sum(score >= args.target for _, score in last) / len(last))
        line = (f'| {workers} | {len(steps)}/{args.seeds} | {_spread(steps)} | '
                f'{_spread(episodes) if not args.keep_going else "-"} | '
                f'{_spread(seconds, ".1f")} |')
        if args.keep_going:
            line += f' {_spread(finals, ".3f")} | {_spread(held, ".0%")} |'
        print(line, flush=True)


if __name__ == '__main__':
    main()
