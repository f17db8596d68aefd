"""Trains the deep learners in one process to Gymnasium's reward thresholds, seed by seed.

    scripts/ros_env.sh python -m rl_experiments.deep_rl_study --env CartPole-v1 --algorithm dqn --seeds 0 1 2 3 4
    scripts/ros_env.sh python -m rl_experiments.deep_rl_study --env Pendulum-v1 --algorithm ppo --seeds 0 --set n_epochs=20

Each run uses this module's preset for (algorithm, env) -- its N envs, its budget of
transitions and its learner parameters -- with ``--set name=value`` changes on top, and stops
as soon as the mean return of the last 100 training episodes reaches the target (default: the
env spec's reward threshold, or ``TARGETS``). One row per seed: whether it got there, the
episodes and transitions (env steps over all N envs) it took, its wall-clock seconds, that
mean, the mean of 100 greedy evaluation episodes afterwards, and the machine's 1-minute load
average at the start and end of the run; then one summary row: the seeds that got there, and
the median and worst of their episodes, transitions and wall-clock seconds.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import os
import statistics
import sys

import gymnasium as gym

from rl_experiments.deep_in_process import LEARNERS, evaluate, train

# Reward targets where the env spec has no threshold (Pendulum's: -200, the usual solved mark).
TARGETS = {'Pendulum-v1': -200.0}

# (algorithm, env) -> N envs, transitions budget, learner parameters. Starting points: the RL
# Baselines3 Zoo's tuned hyperparameters for the same env, with smaller networks.
PRESETS = {
    # The Zoo's DQN cadence: 128 gradient steps every 256 transitions, the target copied
    # once per round (SB3's target_update_interval of 10 env steps), with Double DQN, a
    # smaller network, and the step size annealed to 0 so that the policy settles (the
    # training return of DQN on CartPole otherwise rises and collapses again); exploration
    # ends at 0, so the episodes after the annealing are the settled greedy policy's.
    ('dqn', 'CartPole-v1'): (1, 150_000, dict(
        learning_rate=2.3e-3, batch_size=64, buffer_size=100_000, learning_starts=1000,
        discount=0.99, target_update_every=128, target_tau=1.0, train_every=256,
        gradient_steps=128, exploration_steps=8000, epsilon_min=0.0, double_dqn=True,
        anneal_steps=100_000, hidden_units=64)),
    ('ppo', 'CartPole-v1'): (8, 200_000, dict(
        n_steps=32, batch_size=256, gae_lambda=0.8, discount=0.98, n_epochs=20,
        learning_rate=1e-3, anneal_steps=100_000, clip_range=0.2)),
    ('a2c', 'CartPole-v1'): (8, 500_000, dict(n_steps=5, learning_rate=7e-4,
                                              entropy_coef=0.0)),
    # A3C's roles: four workers of four envs each (ENVS_PER_WORKER), as four worker nodes on
    # env nodes of four envs; a worker's gradient from one env's segment alone was too noisy
    # to settle. Segments of 20 steps: through the nodes, 5-step ones send more gradients
    # than the learner applies, and the queued ones grow hundreds of versions stale. SB3's
    # A2C settings for the network and RMSProp (its eps is added outside the square root:
    # 1e-5 there is about 1e-10 inside).
    ('a3c', 'CartPole-v1'): (16, 500_000, dict(
        inputs='vector', hidden_units=64, hidden_layers=2, activation='tanh', n_steps=20,
        learning_rate=7e-4, rmsprop_eps=1e-10, entropy_coef=0.0, value_coef=0.5,
        max_grad_norm=0.5, discount=0.99)),
    ('dqn', 'Acrobot-v1'): (1, 150_000, dict(
        learning_rate=6.3e-4, batch_size=128, buffer_size=50_000, learning_starts=0,
        discount=0.99, target_update_every=250, train_every=4, gradient_steps=4,
        exploration_steps=12_000, epsilon_min=0.1, hidden_units=64)),
    ('ppo', 'Acrobot-v1'): (8, 500_000, dict(
        normalize_observations=True, n_steps=256, batch_size=256, gae_lambda=0.94,
        discount=0.99, n_epochs=4, entropy_coef=0.0)),
    ('ppo', 'Pendulum-v1'): (4, 1_000_000, dict(
        normalize_observations=True, n_steps=1024, gae_lambda=0.95, discount=0.9,
        n_epochs=10, entropy_coef=0.0, learning_rate=1e-3, clip_range=0.2,
        reward_scale=0.1)),
    ('td3', 'Pendulum-v1'): (1, 60_000, dict(
        discount=0.98, buffer_size=200_000, learning_starts=10_000, action_noise=0.1,
        learning_rate=1e-3, hidden_units=64)),
}

# (algorithm, env) -> the env rows each A3C worker serves (default 1), as a worker node serves
# the envs of its env node: the workers are N / this many.
ENVS_PER_WORKER = {('a3c', 'CartPole-v1'): 4}


def parse_value(text: str):
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def show_progress(run) -> None:
    mean = run.last_mean()
    print(f'  seed {run.seed}: {run.env_steps:,} transitions, {len(run.returns)} episodes, '
          f'last-100 mean {"-" if mean is None else f"{mean:.1f}"}, {run.seconds:.0f} s',
          file=sys.stderr, flush=True)


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split('\n\n')[0])
    parser.add_argument('--env', default='CartPole-v1')
    parser.add_argument('--algorithm', default='ppo', choices=sorted(LEARNERS))
    parser.add_argument('--seeds', type=int, nargs='+', default=[0])
    parser.add_argument('--envs', type=int, help='N envs (default: the preset\'s)')
    parser.add_argument('--envs-per-worker', type=int,
                        help='a3c: the env rows each worker serves (default: the preset\'s)')
    parser.add_argument('--max-steps', type=int, help='transitions budget (default: preset)')
    parser.add_argument('--target', type=float, help='default: the env\'s reward threshold')
    parser.add_argument('--progress', action='store_true',
                        help='a line on stderr every 10,000 transitions')
    parser.add_argument('--set', nargs='*', default=[], metavar='NAME=VALUE',
                        help='learner parameters over the preset')
    args = parser.parse_args(argv)
    n_envs, max_steps, preset = PRESETS.get((args.algorithm, args.env), (1, 100_000, {}))
    n_envs = args.envs or n_envs
    max_steps = args.max_steps or max_steps
    envs_per_worker = args.envs_per_worker or ENVS_PER_WORKER.get((args.algorithm, args.env), 1)
    if envs_per_worker != 1 and args.algorithm != 'a3c':
        parser.error('--envs-per-worker is for a3c only')
    if n_envs % envs_per_worker:
        parser.error(f'--envs-per-worker {envs_per_worker} does not divide the {n_envs} envs')
    changes = dict(preset)
    for item in args.set:
        name, _, value = item.partition('=')
        changes[name] = parse_value(value)
    config_cls = LEARNERS[args.algorithm][0]
    unknown = set(changes) - {f.name for f in dataclasses.fields(config_cls)}
    if unknown:
        parser.error(f'{args.algorithm} has no parameters {sorted(unknown)}')
    config = config_cls(**changes)
    target = args.target
    if target is None:
        target = TARGETS.get(args.env, gym.spec(args.env).reward_threshold)
    workers = (f' ({n_envs // envs_per_worker} workers of {envs_per_worker} envs)'
               if args.algorithm == 'a3c' else '')
    print(f'{args.algorithm} on {args.env}, N = {n_envs}{workers}, budget {max_steps:,} '
          f'transitions, target {target:g} (mean of the last 100 training episodes)')
    print(f'parameters: {json.dumps(changes, sort_keys=True)}')
    print('| seed | solved | episodes | env steps | wall s | last-100 mean | greedy mean '
          '(100) | load 1-min start/end |')
    print('|---|---|---|---|---|---|---|---|', flush=True)
    solved = []
    for seed in args.seeds:
        load_start = os.getloadavg()[0]
        run = train(args.env, args.algorithm, config, seed, n_envs, max_steps, target,
                    progress=show_progress if args.progress else None,
                    envs_per_worker=envs_per_worker)
        load_end = os.getloadavg()[0]
        greedy = evaluate(run.learner, args.env, 100, seed=10_000 + seed)
        mean = run.last_mean()
        print(f'| {seed} | {"yes" if run.solved else "no"} | {len(run.returns)} | '
              f'{run.env_steps:,} | {run.seconds:.1f} | '
              f'{"-" if mean is None else f"{mean:.1f}"} | {statistics.mean(greedy):.1f} | '
              f'{load_start:.2f} / {load_end:.2f} |', flush=True)
        if run.solved:
            solved.append(run)
    # The summary row of docs/deep_learners.md: median / worst of the seeds that got there.
    cells = [args.algorithm, args.env, f'{len(solved)} of {len(args.seeds)}']
    for key in (lambda r: len(r.returns), lambda r: r.env_steps, lambda r: r.seconds):
        values = [key(r) for r in solved]
        cells.append(f'{statistics.median(values):,.0f} / {max(values):,.0f}' if values
                     else '-')
    print('\n| learner | env | seeds solved | episodes median / worst | env steps median / '
          'worst | wall s median / worst |\n|---|---|---|---|---|---|')
    print('| ' + ' | '.join(cells) + ' |')


if __name__ == '__main__':
    main()
