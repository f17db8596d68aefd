"""``bandit_experiments``: every bandit strategy on the same instances, many seeds, beside the
theory.

For each strategy, ``--runs`` runs of ``--horizon`` pulls (run i: env seed first_seed + i, agent
seed that plus 1,000,000), in-process with the node's own classes, all runs side by side.
Writes to ``--out``:

- ``regret.csv``: per strategy and pull t, the mean cumulative regret, its standard error and
  95% band, and the share of runs pulling an optimal arm (in a window around t), beside the
  Lai-Robbins asymptotic lower bound and the UCB1 bound of Auer et al. (2002) at t;
- ``summary.csv``: per strategy, the regret at T (mean, standard error), optimal pulls over the
  last tenth, the share of runs stuck on a suboptimal arm, both bounds, run time;
- ``regret.png``: the curves, the bands and the bounds;
- with ``--node-seeds N``, ``nodes.csv``: the first N seeds of every strategy run again through
  an env node and an agent node (separate processes, over ROS; needs ROS_DOMAIN_ID), with
  whether their pulls per arm and their regret, pull by pull, are the in-process run's.
"""
from __future__ import annotations

import argparse
import csv
import os
import sys
import time

import numpy as np

from rl_agent_node.bandits.bounds import lai_robbins, ucb1_bound
from rl_experiments.bandit_runs import (PRESETS, STATED_INSTANCE, RunResult, agent_seeds_for,
                                    run_in_process)
from rl_env_node.envs.bandit import BanditConfig
from rl_core.config import ConfigError


def parse_args(argv):
    p = argparse.ArgumentParser(prog='bandit_experiments', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--probs', default=','.join(map(str, STATED_INSTANCE)),
                   help='the arms\' values theta, comma-separated (default: the 10-arm '
                        'instance of docs/bandits.md); "" draws theta from each env seed')
    p.add_argument('--arms', type=int, default=None,
                   help='number of arms (default: len(probs); required when probs is "")')
    p.add_argument('--distribution', default='bernoulli')
    p.add_argument('--reward-std', type=float, default=1.0)
    p.add_argument('--drift', type=float, default=0.0)
    p.add_argument('--horizon', type=int, default=10_000, help='pulls T per run')
    p.add_argument('--runs', type=int, default=2000, help='seeds per strategy')
    p.add_argument('--first-seed', type=int, default=0)
    p.add_argument('--strategies', default=','.join(PRESETS),
                   help=f'comma-separated, of: {", ".join(PRESETS)}')
    p.add_argument('--node-seeds', type=int, default=0,
                   help='also run the first N seeds of every strategy through the nodes')
    p.add_argument('--points', type=int, default=500, help='rows per strategy in regret.csv')
    p.add_argument('--out', default=os.path.join('results', 'bandits'))
    return p.parse_args(argv)


def env_config_from(args) -> BanditConfig:
    probs = tuple(float(v) for v in args.probs.split(',') if v.strip()) if args.probs else ()
    arms = args.arms if args.arms is not None else len(probs)
    return BanditConfig(arms=arms, probs=probs, distribution=args.distribution,
                        reward_std=args.reward_std, horizon=args.horizon, drift=args.drift)


def bounds(theta0: np.ndarray, t: np.ndarray, config: BanditConfig) -> tuple[np.ndarray, ...]:
    """Both bounds at t, averaged over the runs' instances (one instance: exactly it); NaN
    where they do not apply (drifting arms; Gaussian rewards for Auer et al.'s)."""
    if config.drift > 0:
        return np.full(len(t), np.nan), np.full(len(t), np.nan)
    instances = np.unique(theta0, axis=0)
    lr = np.mean([lai_robbins(th, t, config.distribution, config.reward_std)
                  for th in instances], axis=0)
    if config.distribution != 'bernoulli':
        return lr, np.full(len(t), np.nan)   # Auer et al.'s bound is for rewards in [0, 1]
    return lr, np.mean([ucb1_bound(th, t) for th in instances], axis=0)


def optimal_share(result: RunResult, window: int) -> np.ndarray:
    """Share of runs pulling an optimal arm, averaged over a trailing window of pulls."""
    share = result.optimal_pulls / result.runs
    c = np.concatenate([[0.0], np.cumsum(share)])
    t = np.arange(1, len(share) + 1)
    start = np.maximum(t - window, 0)
    return (c[t] - c[start]) / (t - start)


def stuck_share(result: RunResult) -> float:
    """Share of runs whose most-pulled arm is not an optimal one (stationary arms only)."""
    best = result.theta0 == result.theta0.max(axis=1, keepdims=True)
    return float(np.mean(~best[np.arange(result.runs), result.counts.argmax(axis=1)]))


def write_outputs(args, config, results: dict[str, RunResult], seconds: dict[str, float]):
    os.makedirs(args.out, exist_ok=True)
    horizon = config.horizon
    t_all = np.arange(1, horizon + 1)
    idx = np.unique(np.linspace(1, horizon, min(args.points, horizon)).round().astype(int)) - 1
    window = max(1, horizon // 100)
    any_result = next(iter(results.values()))
    lr, auer = bounds(any_result.theta0, t_all[idx], config)
    with open(os.path.join(args.out, 'regret.csv'), 'w', newline='') as f:
        w = csv.writer(f)
        w.writerow(['strategy', 't', 'mean_cumulative_regret', 'standard_error', 'ci95_low',
                    'ci95_high', 'optimal_pull_pct', 'lai_robbins', 'ucb1_bound', 'runs'])
        for label, r in results.items():
            mean, se, opt = r.mean_regret(), r.standard_error(), optimal_share(r, window)
            for j, i in enumerate(idx):
                w.writerow([label, i + 1, f'{mean[i]:.4f}', f'{se[i]:.4f}',
                            f'{mean[i] - 1.96 * se[i]:.4f}', f'{mean[i] + 1.96 * se[i]:.4f}',
                            f'{100 * opt[i]:.2f}', f'{lr[j]:.4f}', f'{auer[j]:.4f}', r.runs])
    lr_t, auer_t = (float(b[-1]) for b in bounds(any_result.theta0, np.array([horizon]),
                                                  config))
    summary = []
    for label, r in results.items():
        last = max(1, horizon // 10)
        summary.append(dict(
            strategy=label, algorithm=PRESETS[label][0],
            parameters=' '.join(f'{k}={v}' for k, v in PRESETS[label][1].items()),
            runs=r.runs, horizon=horizon, mean_regret=float(r.final_regret.mean()),
            standard_error=float(r.standard_error()[-1]),
            optimal_pull_pct_last_tenth=float(100 * r.optimal_pulls[-last:].sum()
                                              / (last * r.runs)),
            stuck_share=stuck_share(r) if config.drift == 0 else float('nan'),
            lai_robbins=lr_t, ucb1_bound=auer_t, seconds=seconds[label]))
    with open(os.path.join(args.out, 'summary.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(summary[0]))
        w.writeheader()
        for row in summary:
            w.writerow({k: (f'{v:.4f}' if isinstance(v, float) else v) for k, v in row.items()})
    plot(os.path.join(args.out, 'regret.png'), config, results, t_all, window)
    return summary


def plot(path, config, results, t_all, window) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    any_result = next(iter(results.values()))
    lr, auer = bounds(any_result.theta0, t_all, config)
    fig, (ax_r, ax_o) = plt.subplots(1, 2, figsize=(12, 4.6), dpi=90)
    stride = max(1, len(t_all) // 1000)
    t = t_all[::stride]
    top = 0.0
    for label, r in results.items():
        mean, se = r.mean_regret()[::stride], r.standard_error()[::stride]
        line, = ax_r.plot(t, mean, label=label, lw=1.4)
        ax_r.fill_between(t, mean - 1.96 * se, mean + 1.96 * se, color=line.get_color(),
                          alpha=0.25, lw=0)
        ax_o.plot(t, 100 * optimal_share(r, window)[::stride], color=line.get_color(), lw=1.2,
                  label=label)
        top = max(top, float(mean.max() + 1.96 * se.max()))
    if np.all(np.isfinite(lr)):
        ax_r.plot(t, lr[::stride], 'k--', lw=1.2, label='Lai-Robbins (asymptotic lower bound)')
    if np.all(np.isfinite(auer)):
        ax_r.plot(t, auer[::stride], 'k:', lw=1.4,
                  label=f'UCB1 bound, Auer et al. 2002 ({auer[-1]:.0f} at T)')
    ax_r.set_ylim(0, 1.15 * top)
    ax_r.set_xlim(0, t_all[-1])
    ax_r.set_xlabel('pull t')
    ax_r.set_ylabel('mean cumulative regret (95% band)')
    ax_r.legend(fontsize=7, loc='upper left')
    ax_o.set_xlabel('pull t')
    ax_o.set_ylabel(f'optimal pulls, % of runs (window {window})')
    ax_o.set_ylim(0, 100)
    ax_o.set_xlim(0, t_all[-1])
    ax_o.legend(fontsize=7, loc='lower right')
    theta = any_result.theta0
    title = (f'{config.arms}-armed {config.distribution} bandit'
             + (f', drift {config.drift}' if config.drift else '')
             + f', {any_result.runs} runs per strategy'
             + ('' if len(np.unique(theta, axis=0)) > 1
                else ', theta = ' + ' '.join(f'{v:g}' for v in theta[0])))
    fig.suptitle(title, fontsize=9)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def run_nodes(args, config, results: dict[str, RunResult]) -> list[dict]:
    """The first ``--node-seeds`` seeds of every strategy again, through two node processes."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rl_bringup.bandit_nodes import BanditMonitor, BanditNodes, bandit_parameters

    rows = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        for label in results:
            algorithm, parameters = PRESETS[label]
            seeds = np.arange(args.first_seed, args.first_seed + args.node_seeds)
            local = run_in_process(config, algorithm, parameters, seeds, label=label,
                                   record=True)
            for i, (env_seed, agent_seed) in enumerate(zip(seeds, agent_seeds_for(seeds))):
                env_p, agent_p = bandit_parameters(config, env_seed, algorithm, parameters,
                                                   agent_seed)
                # A namespace per run: nothing of the previous run's processes can match.
                namespace = f'/bandit_experiments/{label}_{i}'
                monitor = BanditMonitor(namespace=namespace)
                start = time.monotonic()
                try:
                    with BanditNodes(monitor, os.path.join(args.out, 'logs', f'{label}_{i}'),
                                     namespace=namespace, env_parameters=env_p,
                                     agent_parameters=agent_p) as nodes:
                        nodes.start()
                        run = nodes.wait_episode(timeout=60.0 + config.horizon / 20.0)
                finally:
                    monitor.destroy_node()
                seconds = time.monotonic() - start
                heard = np.isfinite(run.cumulative_regret)
                same_rows = bool(np.allclose(run.cumulative_regret[heard],
                                             local.regret[i][heard]))
                same_counts = bool(np.array_equal(run.counts, local.counts[i]))
                rows.append(dict(strategy=label, env_seed=int(env_seed),
                                 agent_seed=int(agent_seed), pulls=config.horizon,
                                 node_regret=float(run.cumulative_regret[-1]),
                                 in_process_regret=float(local.final_regret[i]),
                                 regret_rows_heard=int(heard.sum()),
                                 same_regret_on_rows_heard=same_rows,
                                 same_counts=same_counts,
                                 pulls_per_second=config.horizon / seconds))
                verdict = 'identical' if same_rows and same_counts else 'DIFFERENT'
                print(f'  nodes {label:15s} seed {env_seed}: regret '
                      f'{rows[-1]["node_regret"]:8.2f} (in-process '
                      f'{rows[-1]["in_process_regret"]:8.2f}), {verdict} counts and regret on '
                      f'{heard.sum()}/{config.horizon} rows heard, '
                      f'{rows[-1]["pulls_per_second"]:.0f} pulls/s', flush=True)
    finally:
        rclpy.try_shutdown()
    with open(os.path.join(args.out, 'nodes.csv'), 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    return rows


def _num(value: float, spec: str, suffix: str = '') -> str:
    return '-' if not np.isfinite(value) else f'{value:{spec}}{suffix}'


def markdown_table(summary: list[dict]) -> str:
    lines = ['| strategy | parameters | regret at T (mean ± s.e.) | optimal pulls, last 10% '
             '| runs stuck on a suboptimal arm | Lai-Robbins | UCB1 bound |',
             '|---|---|---:|---:|---:|---:|---:|']
    for s in summary:
        lines.append(f'| {s["strategy"]} | {s["parameters"] or "-"} | {s["mean_regret"]:.1f} ± '
                     f'{s["standard_error"]:.1f} | {s["optimal_pull_pct_last_tenth"]:.1f}% | '
                     f'{_num(100 * s["stuck_share"], ".1f", "%")} | '
                     f'{_num(s["lai_robbins"], ".1f")} | {_num(s["ucb1_bound"], ".0f")} |')
    return '\n'.join(lines)


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    labels = [s.strip() for s in args.strategies.split(',') if s.strip()]
    unknown = [s for s in labels if s not in PRESETS]
    if unknown or not labels:
        print(f'bandit_experiments: unknown strategies {unknown}; known: {", ".join(PRESETS)}',
              file=sys.stderr)
        return 2
    try:
        config = env_config_from(args)
    except ConfigError as exc:
        print(f'bandit_experiments: {exc}', file=sys.stderr)
        return 2
    if args.runs < 1 or args.node_seeds < 0 or args.node_seeds > args.runs:
        print('bandit_experiments: need --runs >= 1 and 0 <= --node-seeds <= --runs',
              file=sys.stderr)
        return 2
    seeds = np.arange(args.first_seed, args.first_seed + args.runs)
    print(f'{config.arms}-armed {config.distribution} bandit, {args.runs} runs x '
          f'{config.horizon} pulls per strategy; theta '
          f'{"drawn per seed" if not config.probs else config.probs}', flush=True)
    results, seconds = {}, {}
    for label in labels:
        algorithm, parameters = PRESETS[label]
        start = time.monotonic()
        results[label] = run_in_process(config, algorithm, parameters, seeds, label=label)
        seconds[label] = time.monotonic() - start
        r = results[label]
        print(f'  {label:15s} regret at T {r.final_regret.mean():9.2f} ± '
              f'{r.standard_error()[-1]:6.2f}   ({seconds[label]:.1f} s)', flush=True)
    summary = write_outputs(args, config, results, seconds)
    print()
    print(markdown_table(summary))
    if args.node_seeds:
        print(f'\nthrough the nodes, first {args.node_seeds} seed(s) of each strategy:')
        rows = run_nodes(args, config, results)
        if not all(r['same_regret_on_rows_heard'] and r['same_counts'] for r in rows):
            print('bandit_experiments: node runs differ from the in-process runs',
                  file=sys.stderr)
            return 1
    print(f'\nwrote {", ".join(sorted(os.listdir(args.out)))} to {args.out}/')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
