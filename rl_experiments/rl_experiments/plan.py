"""Plan FrozenLake offline and print what the planning agents print, plus the exact figures.

Value iteration or policy iteration on the env's exact model; the utilities as a grid (the
survey's Figure 9), the greedy policy as arrows, the policy's exact success probability within
the step limit, the best any stationary policy reaches (exact, branch and bound) and the
time-dependent optimum above both. ``--episodes N`` also samples N episodes in the env.
"""
from __future__ import annotations

import argparse
import math
import sys
import time

import numpy as np

from rl_agent_node.finite_horizon import best_stationary_return, optimal_return, policy_return
from rl_agent_node.planning import PLANNERS, REWARD_CONVENTIONS
from rl_agent_node.render import render_policy, render_values
from rl_env_node.envs.frozen_lake import ACTION_NAMES, FrozenLakeConfig, make_frozen_lake, \
    tabular_model
from rl_core.config import ConfigError


def sample_success(env_config: FrozenLakeConfig, policy, episodes: int, seed: int) -> float:
    env = make_frozen_lake(env_config)
    wins = 0
    for i in range(episodes):
        obs, _ = env.reset(seed=seed if i == 0 else None)
        while True:
            obs, reward, terminated, truncated, _ = env.step(int(policy[int(obs)]))
            if terminated or truncated:
                wins += reward > 0
                break
    env.close()
    return wins / episodes


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='plan', description=__doc__)
    p.add_argument('--planner', choices=PLANNERS, default='value_iteration')
    p.add_argument('--map', default='4x4', choices=('4x4', '8x8'))
    p.add_argument('--deterministic', action='store_true')
    p.add_argument('--max-episode-steps', type=int, default=None,
                   help='step limit (default 100 for 4x4, 200 for 8x8)')
    p.add_argument('--discount', type=float, default=0.999)
    p.add_argument('--tolerance', type=float, default=1e-10)
    p.add_argument('--reward-convention', choices=REWARD_CONVENTIONS, default='env')
    p.add_argument('--best-stationary', action='store_true',
                   help='also search the best stationary policy (8x8: tens of seconds)')
    p.add_argument('--episodes', type=int, default=0)
    p.add_argument('--seed', type=int, default=0)
    args = p.parse_args(sys.argv[1:] if argv is None else argv)
    steps = args.max_episode_steps or (100 if args.map == '4x4' else 200)
    env_config = FrozenLakeConfig(map_name=args.map, is_slippery=not args.deterministic,
                                  max_episode_steps=steps)
    config_cls, planner_cls = PLANNERS[args.planner]
    values = dict(discount=args.discount, reward_convention=args.reward_convention)
    if args.planner == 'value_iteration':
        values['tolerance'] = args.tolerance
    try:
        config = config_cls(**values)
        model = tabular_model(make_frozen_lake(env_config))
        plan = planner_cls(config).plan(model)
    except ConfigError as exc:
        print(f'plan: {exc}', file=sys.stderr)
        return 2
    rows = env_config.rows
    print(f'{args.planner} on {args.map} {"deterministic" if args.deterministic else "slippery"}'
          f', gamma {args.discount}, {args.reward_convention} rewards: {plan.iterations} '
          f'iterations, {"converged" if plan.converged else "NOT converged"}')
    print('utilities:')
    print(render_values(rows, plan.values))
    print('greedy policy:')
    print(render_policy(rows, plan.policy, ACTION_NAMES))
    exact = policy_return(model, plan.policy, steps)
    print(f'success within {steps} steps, exact:          {exact:.4f}')
    if args.episodes:
        rate = sample_success(env_config, plan.policy, args.episodes, args.seed)
        print(f'success over {args.episodes} sampled episodes:  {rate:.4f} ± '
              f'{math.sqrt(rate * (1 - rate) / args.episodes):.4f}')
    if args.best_stationary:
        start = time.perf_counter()
        best, policy = best_stationary_return(model, steps, incumbent=plan.policy)
        print(f'best stationary policy, exact:       {best:.4f} '
              f'({time.perf_counter() - start:.1f} s of branch and bound)')
        if not np.array_equal(policy, plan.policy):
            print(render_policy(rows, policy, ACTION_NAMES))
    print(f'time-dependent optimum (upper bound): {optimal_return(model, steps):.4f}')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
