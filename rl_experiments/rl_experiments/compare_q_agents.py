"""Q-table vs Q-network on FrozenLake over many seeds and a grid of hyperparameters.

The survey (section 2.4) says both approaches are unstable: with one set of hyperparameters the
Q-values sometimes converge and sometimes do not. This measures it. Every run trains for
``--episodes`` episodes; every ``--checkpoint-every`` episodes the greedy policy of its Q-values
is evaluated exactly (dynamic programming over the step limit, no sampling noise). Per run:
the final greedy success probability, the episodes until it first reached ``--threshold``, and
whether it ever did. Per grid point: their distribution over the seeds and the share of runs
that never converged.

Runs happen in process (the same env, algorithm and call order as the nodes; see
``rl_experiments.in_process``) for scale; ``--nodes-seeds K`` also runs the first K seeds of every
agent at the first grid point through real env_node / agent_node processes and checks that
both paths produced the same episodes and the same Q-values (exit 1 otherwise). Writes
``runs.csv``, ``summary.csv``, ``summary.md`` and ``compare.png`` to ``--out``.
"""
from __future__ import annotations

import argparse
import itertools
import multiprocessing
import os
import sys
import time

import numpy as np

from rl_agent_node.q_learning import QLearningConfig
from rl_agent_node.q_network import QNetworkConfig
from rl_agent_node.finite_horizon import greedy_value
from rl_core.files import write_csv
from rl_experiments.in_process import run_in_process
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model

# name -> (agent node algorithm, config class, fixed settings)
AGENTS = {
    'q_table': ('q_learning', QLearningConfig, {}),
    # The survey's network: one-hot state -> linear layer -> Q-values, no bias.
    'q_network': ('q_network', QNetworkConfig, {}),
    # One hidden layer, biases, experience replay and a target network.
    'q_network_mlp': ('q_network', QNetworkConfig,
                      dict(hidden_units=32, use_bias=True, replay_capacity=5000, batch_size=8,
                           target_update_every=200)),
}
RUN_FIELDS = ('agent', 'learning_rate', 'discount', 'epsilon', 'seed', 'path',
              'final_success', 'best_success', 'episodes_to_threshold', 'reached',
              'final_above', 'steps', 'seconds')


def parse_args(argv):
    p = argparse.ArgumentParser(prog='compare_q_agents', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--agents', nargs='+', default=['q_table', 'q_network'], choices=AGENTS)
    p.add_argument('--seeds', type=int, default=20, help='seeds 0..N-1 per grid point')
    p.add_argument('--learning-rates', type=float, nargs='+', default=[0.1, 0.5])
    p.add_argument('--discounts', type=float, nargs='+', default=[0.9, 0.99])
    p.add_argument('--epsilons', type=float, nargs='+', default=[0.1, 1.0],
                   help='starting exploration rates (decayed by --epsilon-decay per episode)')
    p.add_argument('--epsilon-decay', type=float, default=0.998)
    p.add_argument('--epsilon-min', type=float, default=0.01)
    p.add_argument('--episodes', type=int, default=2000, help='training episodes per run')
    p.add_argument('--checkpoint-every', type=int, default=50)
    p.add_argument('--threshold', type=float, default=0.70)
    p.add_argument('--map', default='4x4', choices=('4x4', '8x8'))
    p.add_argument('--deterministic', action='store_true', help='non-slippery ice')
    p.add_argument('--max-episode-steps', type=int, default=100)
    p.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument('--nodes-seeds', type=int, default=0,
                   help='also run this many seeds per agent through node processes')
    p.add_argument('--out', default=os.path.join('results', 'compare'))
    args = p.parse_args(argv)
    for name in ('seeds', 'episodes', 'checkpoint_every', 'jobs'):
        if getattr(args, name) < 1:
            p.error(f'--{name.replace("_", "-")} must be at least 1')
    if args.checkpoint_every > args.episodes:
        p.error('--checkpoint-every must not exceed --episodes')
    if not 0.0 <= args.threshold <= 1.0:
        p.error('--threshold must lie in [0, 1]')
    return args


def agent_config(agent: str, learning_rate: float, discount: float, epsilon: float, args):
    algorithm, config_cls, fixed = AGENTS[agent]
    return algorithm, config_cls(learning_rate=learning_rate, discount=discount,
                                 epsilon=epsilon, epsilon_decay=args.epsilon_decay,
                                 epsilon_min=args.epsilon_min, **fixed)


def env_config(args) -> FrozenLakeConfig:
    return FrozenLakeConfig(map_name=args.map, is_slippery=not args.deterministic,
                            max_episode_steps=args.max_episode_steps)


def summarize_run(checkpoints, threshold: float) -> dict:
    values = [v for _, v in checkpoints]
    first = next((e for e, v in checkpoints if v >= threshold), None)
    return {'final_success': values[-1], 'best_success': max(values),
            'episodes_to_threshold': '' if first is None else first,
            'reached': first is not None, 'final_above': values[-1] >= threshold}


def _run(task):
    agent, lr, gamma, eps, seed, args = task
    algorithm, config = agent_config(agent, lr, gamma, eps, args)
    start = time.perf_counter()
    result = run_in_process(env_config(args), seed, algorithm, config, seed, args.episodes,
                            checkpoint_every=args.checkpoint_every)
    row = dict(agent=agent, learning_rate=lr, discount=gamma, epsilon=eps, seed=seed,
               path='in_process', steps=sum(result.lengths),
               seconds=round(time.perf_counter() - start, 3),
               **summarize_run(result.checkpoints, args.threshold))
    return row, [v for _, v in result.checkpoints]


def grid(args):
    return list(itertools.product(args.agents, args.learning_rates, args.discounts,
                                  args.epsilons))


def run_grid(args):
    tasks = [(a, lr, g, e, seed, args) for (a, lr, g, e) in grid(args)
             for seed in range(args.seeds)]
    rows, curves = [], {}
    done, start = 0, time.monotonic()
    # Spawned workers, not forked ones: a fork of a process whose DDS threads hold locks (any
    # caller that has used rclpy) can hang forever.
    pool = multiprocessing.get_context('spawn').Pool(args.jobs) if args.jobs > 1 else None
    results = pool.imap_unordered(_run, tasks, chunksize=2) if pool else map(_run, tasks)
    try:
        for row, curve in results:
            rows.append(row)
            curves[(row['agent'], row['learning_rate'], row['discount'], row['epsilon'],
                    row['seed'])] = curve
            done += 1
            if done % 20 == 0 or done == len(tasks):
                print(f'  {done}/{len(tasks)} runs, {time.monotonic() - start:.0f} s',
                      flush=True)
    finally:
        if pool:
            pool.terminate()
            pool.join()
    rows.sort(key=lambda r: (r['agent'], r['learning_rate'], r['discount'], r['epsilon'],
                             r['seed']))
    return rows, curves


# --- through the nodes ---------------------------------------------------------------------

def run_nodes(args) -> tuple[list[dict], bool]:
    """The first seeds of every agent at the first grid point, through node processes."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rl_experiments.node_run import (agent_parameters, env_parameters, matches_snapshots,
                                     run_through_nodes)
    if 'ROS_DOMAIN_ID' not in os.environ:
        print('compare_q_agents: --nodes-seeds needs ROS_DOMAIN_ID (and '
              'ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) set', file=sys.stderr)
        return [], False
    rows, agree = [], True
    _, lr, gamma, eps = grid(args)[0]
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        for agent in args.agents:
            algorithm, config = agent_config(agent, lr, gamma, eps, args)
            for seed in range(min(args.nodes_seeds, args.seeds)):
                reference = run_in_process(env_config(args), seed, algorithm, config, seed,
                                           args.episodes, checkpoint_every=args.checkpoint_every)
                start = time.perf_counter()
                result = run_through_nodes(
                    env_parameters(env_config(args), seed),
                    agent_parameters(algorithm, config, seed, args.episodes,
                                     q_table_every=args.checkpoint_every),
                    args.episodes, namespace=f'/compare/{agent}_{seed}',
                    log_dir=os.path.join(args.out, 'logs', f'{agent}_{seed}'))
                model = tabular_model(make_frozen_lake(env_config(args)))
                # What the agent published: a snapshot per checkpoint, one at the switch.
                published = reference.q_snapshots + [np.array(reference.algo.q)]
                received = result.q_tables
                lost = len(published) - len(received)
                checkpoints = [(e, greedy_value(model, q, args.max_episode_steps))
                               for (e, _), q in zip(reference.checkpoints[max(0, lost):],
                                                    received)]
                same = (result.returns == reference.returns
                        and result.lengths == reference.lengths
                        and matches_snapshots(received, published))
                agree &= same
                print(f'  nodes {agent} seed {seed}: {len(result.returns)} episodes in '
                      f'{result.seconds:.0f} s, {"same" if same else "DIFFERENT"} episodes '
                      f'and Q-values as in process ({len(received)}/{len(published)} '
                      'snapshots received)', flush=True)
                rows.append(dict(agent=agent, learning_rate=lr, discount=gamma, epsilon=eps,
                                 seed=seed, path='nodes', steps=sum(result.lengths),
                                 seconds=round(time.perf_counter() - start, 3),
                                 **summarize_run(checkpoints, args.threshold)))
    finally:
        rclpy.try_shutdown()
    return rows, agree


# --- summaries ----------------------------------------------------------------------------

def summarize(rows, args) -> list[dict]:
    out = []
    for key in grid(args):
        runs = [r for r in rows if r['path'] == 'in_process'
                and (r['agent'], r['learning_rate'], r['discount'], r['epsilon']) == key]
        final = np.array([r['final_success'] for r in runs])
        reached = [r['episodes_to_threshold'] for r in runs if r['reached']]
        out.append(dict(
            agent=key[0], learning_rate=key[1], discount=key[2], epsilon=key[3],
            runs=len(runs), final_median=round(float(np.median(final)), 3),
            final_q10=round(float(np.quantile(final, 0.1)), 3),
            final_q90=round(float(np.quantile(final, 0.9)), 3),
            episodes_median=int(np.median(reached)) if reached else '',
            never_converged=round(1.0 - len(reached) / len(runs), 3),
            final_below=round(float(np.mean(final < args.threshold)), 3)))
    return out


def markdown(summary, args) -> str:
    head = ('| agent | α / η | γ | ε₀ | final greedy success: median [10%, 90%] | '
            f'episodes to {args.threshold:.2f} (median of runs reaching it) | never reached '
            f'{args.threshold:.2f} '
            f'| ended below {args.threshold:.2f} |')
    lines = [head, '|' + '---|' * 8]
    for s in summary:
        lines.append(f"| {s['agent']} | {s['learning_rate']:g} | {s['discount']:g} | "
                     f"{s['epsilon']:g} | {s['final_median']:.3f} [{s['final_q10']:.3f}, "
                     f"{s['final_q90']:.3f}] | {s['episodes_median'] or '—'} | "
                     f"{100 * s['never_converged']:.0f}% | {100 * s['final_below']:.0f}% |")
    return '\n'.join(lines)


def plot(path, rows, curves, summary, args) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    keys = grid(args)
    labels = [f'{a}\nα{lr:g} γ{g:g} ε{e:g}' for a, lr, g, e in keys]
    colors = {a: f'C{i}' for i, a in enumerate(args.agents)}
    fig, axes = plt.subplots(3, 1, figsize=(max(8, 0.9 * len(keys)), 12))
    finals = [[r['final_success'] for r in rows if r['path'] == 'in_process' and
               (r['agent'], r['learning_rate'], r['discount'], r['epsilon']) == k] for k in keys]
    box = axes[0].boxplot(finals, patch_artist=True)
    for patch, k in zip(box['boxes'], keys):
        patch.set_facecolor(colors[k[0]])
        patch.set_alpha(0.5)
    axes[0].axhline(args.threshold, color='k', ls='--', lw=0.8)
    axes[0].set_ylabel('final greedy success (exact)')
    axes[0].set_title(f'FrozenLake {args.map} {"deterministic" if args.deterministic else "slippery"}'
                      f', {args.seeds} seeds, {args.episodes} training episodes')
    axes[0].set_xticks(range(1, len(keys) + 1), labels, fontsize=7)
    axes[1].bar(range(len(keys)), [100 * s['never_converged'] for s in summary],
                color=[colors[k[0]] for k in keys])
    axes[1].set_ylabel(f'% runs never reaching {args.threshold:.2f}')
    axes[1].set_xticks(range(len(keys)), labels, fontsize=7)
    for (a, lr, g, e, seed), curve in curves.items():
        x = args.checkpoint_every * (1 + np.arange(len(curve)))
        axes[2].plot(x, curve, color=colors[a], alpha=0.08, lw=0.8)
    for a in args.agents:
        stack = np.array([c for k, c in curves.items() if k[0] == a])
        x = args.checkpoint_every * (1 + np.arange(stack.shape[1]))
        axes[2].plot(x, np.median(stack, axis=0), color=colors[a], lw=2,
                     label=f'{a} (median over every grid point and seed)')
    axes[2].axhline(args.threshold, color='k', ls='--', lw=0.8)
    axes[2].set_xlabel('training episodes')
    axes[2].set_ylabel('greedy success (exact)')
    axes[2].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    os.makedirs(args.out, exist_ok=True)
    n = len(grid(args)) * args.seeds
    print(f'{n} runs in process ({len(grid(args))} grid points x {args.seeds} seeds, '
          f'{args.episodes} episodes each, {args.jobs} jobs)', flush=True)
    rows, curves = run_grid(args)
    agree = True
    if args.nodes_seeds:
        node_rows, agree = run_nodes(args)
        rows += node_rows
    summary = summarize(rows, args)
    write_csv(os.path.join(args.out, 'runs.csv'), rows, RUN_FIELDS)
    write_csv(os.path.join(args.out, 'summary.csv'), summary, list(summary[0]))
    table = markdown(summary, args)
    with open(os.path.join(args.out, 'summary.md'), 'w') as f:
        f.write(table + '\n')
    plot(os.path.join(args.out, 'compare.png'), rows, curves, summary, args)
    print(table)
    print(f'wrote runs.csv, summary.csv, summary.md, compare.png to {args.out}/')
    if not agree:
        print('compare_q_agents: node runs differ from in-process runs', file=sys.stderr)
        return 1
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
