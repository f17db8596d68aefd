"""``bandit_experiments``: bandit strategies on the same instances, many seeds, beside the
theory.

For each strategy, ``--runs`` runs of ``--horizon`` pulls (run i: env seed first_seed + i, agent
seed that plus 1,000,000), in-process with the node's own classes, all runs side by side.
Strategies: ``--strategies a,b`` (presets or strategy names), ``--strategy NAME:PARAM=VALUE,..``
(parameters changed, e.g. ``ucb1:c=1.5``), ``--sweep NAME:PARAM=V1,V2,..`` (one run set per
value); none given runs every preset. Writes to ``--out``, rewritten as each strategy finishes:

- ``regret.csv``: per strategy and pull t, the mean cumulative regret, its standard error and
  95% band, and the share of runs pulling an optimal arm (in a window around t), beside the
  Lai-Robbins asymptotic lower bound and the UCB1 bound of Auer et al. (2002) at t;
- ``summary.csv``: per strategy, the regret at T (mean, standard error), optimal pulls over the
  last tenth, the share of runs stuck on a suboptimal arm, both bounds, run time;
- ``seeds.csv``: per strategy and seed, the final regret, the share of optimal pulls, the pulls
  per arm;
- ``regret.png``: the curves, the bands and the bounds (``--log-t``, ``--log-regret``);
- with ``--node-seeds N``, ``nodes.csv``: the first N seeds of every strategy run again through
  an env node and an agent node (separate processes, over ROS; needs ROS_DOMAIN_ID), with
  whether their pulls per arm and their regret, pull by pull, are the in-process run's.
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import time
import traceback

import numpy as np
from tqdm import tqdm

from rl_agent_node.bandits import RewardRangeError, range_text
from rl_core.config import ConfigError
from rl_env_node.envs.bandit import BanditConfig
from rl_core.files import write_csv
from rl_experiments.bandit_outputs import (bounds, markdown_table, summary_row, window_of,
                                           write_regret_csv, write_seeds_csv, write_summary_csv)
from rl_experiments.bandit_plot import regret_figure, save_figure
from rl_experiments.bandit_runs import (PRESETS, STATED_INSTANCE, BanditRuns, agent_seeds_for,
                                        reward_range, run_bandits, strategy_config)
from rl_experiments.bandit_specs import (SpecError, StrategySpec, known_names, parse_spec,
                                         parse_sweep)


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
    p.add_argument('--strategies', default=None,
                   help=f'comma-separated names, of: {known_names()} (default: every preset '
                        f'unless --strategy or --sweep is given)')
    p.add_argument('--strategy', action='append', default=[], metavar='NAME[:PARAM=VALUE,...]',
                   help='a strategy with parameters changed, e.g. ucb1:c=1.5 or '
                        'epsilon_greedy:epsilon=0.05; repeatable')
    p.add_argument('--sweep', action='append', default=[], metavar='NAME:PARAM=V1,V2,...',
                   help='one strategy per value, e.g. epsilon_greedy:epsilon=0.01,0.05,0.1; '
                        'repeatable')
    p.add_argument('--node-seeds', type=int, default=0,
                   help='also run the first N seeds of every strategy through the nodes')
    p.add_argument('--points', type=int, default=500, help='rows per strategy in regret.csv')
    p.add_argument('--log-t', action='store_true', help='plot against log t')
    p.add_argument('--log-regret', action='store_true', help='plot the regret on a log scale')
    p.add_argument('--quiet', action='store_true', help='no progress bars')
    p.add_argument('--out', default=os.path.join('results', 'bandits'))
    return p.parse_args(argv)


def env_config_from(args) -> BanditConfig:
    probs = tuple(float(v) for v in args.probs.split(',') if v.strip()) if args.probs else ()
    arms = args.arms if args.arms is not None else len(probs)
    return BanditConfig(arms=arms, probs=probs, distribution=args.distribution,
                        reward_std=args.reward_std, horizon=args.horizon, drift=args.drift)


def strategy_specs(args, config: BanditConfig) -> list[StrategySpec]:
    """The strategies to run, in order, each checked against the env: ``SpecError``,
    ``ConfigError`` (naming the parameter) or ``RewardRangeError``, labelled."""
    specs = []
    names = args.strategies.split(',') if args.strategies else []
    if not (names or args.strategy or args.sweep):
        names = list(PRESETS)
    specs += [parse_spec(n) for n in names if n.strip()]
    specs += [parse_spec(text) for text in args.strategy]
    for text in args.sweep:
        specs += parse_sweep(text)
    if not specs:
        raise SpecError('no strategy given')
    labels = [s.label for s in specs]
    repeated = sorted({x for x in labels if labels.count(x) > 1})
    if repeated:
        raise SpecError(f'strategies given twice: {", ".join(repeated)}')
    pays = range_text(reward_range(config))
    for spec in specs:
        try:
            strategy_config(config, spec.algorithm, spec.parameters)
        except RewardRangeError as exc:
            raise RewardRangeError(f'{spec.label}: {exc}; a {config.distribution} bandit '
                                   f'pays in {pays}') from None
    return specs


def plot_title(config: BanditConfig, result: BanditRuns) -> str:
    theta = result.theta0
    return (f'{config.arms}-armed {config.distribution} bandit'
            + (f', sigma {config.reward_std:g}' if config.distribution == 'gaussian' else '')
            + (f', drift {config.drift}' if config.drift else '')
            + f', {result.runs} runs per strategy'
            + (', theta drawn per seed' if len(np.unique(theta, axis=0)) > 1
               else ', theta = ' + ' '.join(f'{v:g}' for v in theta[0])))


def write_outputs(args, config, specs, results: dict[str, BanditRuns],
                  seconds: dict[str, float]) -> list[dict]:
    """Every output file for the strategies finished so far (each replaced atomically)."""
    by_label = {s.label: s for s in specs}
    summary = [summary_row(by_label[label], r, config, seconds[label])
               for label, r in results.items()]
    write_regret_csv(os.path.join(args.out, 'regret.csv'), config, results, args.points)
    write_summary_csv(os.path.join(args.out, 'summary.csv'), summary)
    write_seeds_csv(os.path.join(args.out, 'seeds.csv'), config, results)
    first = next(iter(results.values()))
    fig = regret_figure(results, [by_label[label] for label in results],
                        lambda t: bounds(first.theta0, t, config), plot_title(config, first),
                        window_of(config.horizon), log_t=args.log_t, log_regret=args.log_regret)
    save_figure(fig, os.path.join(args.out, 'regret.png'))
    return summary


def run_strategies(args, config, specs, seeds):
    """Runs every strategy, writing the outputs as each finishes; a strategy that fails is
    reported (with its traceback) and the others still run."""
    results, seconds, failed, summary = {}, {}, [], []
    bars = dict(disable=True if args.quiet else None, dynamic_ncols=True)
    width = max(15, *(len(s.label) for s in specs))
    with tqdm(total=len(specs), desc='strategies', unit='strategy', **bars) as overall:
        for spec in specs:
            start = time.monotonic()
            try:
                with tqdm(total=config.horizon, desc=spec.label, unit='pull', leave=False,
                          **bars) as pulls:
                    result = run_bandits(config, spec.algorithm, spec.parameters, seeds,
                                         label=spec.label, progress=pulls.update)
            except Exception:   # a bug: say which strategy, keep what the others measured
                failed.append(spec.label)
                tqdm.write(f'bandit_experiments: {spec.label} failed:\n'
                           f'{traceback.format_exc()}', file=sys.stderr)
                overall.update(1)
                continue
            results[spec.label] = result
            seconds[spec.label] = time.monotonic() - start
            summary = write_outputs(args, config, specs, results, seconds)
            overall.update(1)
            tqdm.write(f'  {spec.label:{width}s} regret at T {result.final_regret.mean():9.2f} ± '
                       f'{result.standard_error()[-1]:6.2f}   ({seconds[spec.label]:.1f} s)')
            sys.stdout.flush()
    return results, summary, failed


def run_nodes(args, config, specs: list[StrategySpec]) -> list[dict]:
    """The first ``--node-seeds`` seeds of every strategy again, through an env node serving
    all of them as rows and an agent node running them side by side: per seed, the final
    regret and the pulls per arm must equal the in-process run's."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions

    from rl_experiments.bandit_node_runs import run_seeds_through_nodes

    rows = []
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        for spec in tqdm(specs, desc='node runs', unit='strategy',
                         disable=True if args.quiet else None, dynamic_ncols=True):
            label, algorithm, parameters = spec.label, spec.algorithm, spec.parameters
            # ROS names take letters, digits and underscores only.
            name = re.sub(r'[^A-Za-z0-9_]', '_', label)
            seeds = np.arange(args.first_seed, args.first_seed + args.node_seeds)
            local = run_bandits(config, algorithm, parameters, seeds, label=label)
            offset = int(agent_seeds_for(seeds)[0] - seeds[0])
            run = run_seeds_through_nodes(
                config, algorithm, parameters, int(seeds[0]), len(seeds), offset,
                namespace=f'/bandit_experiments/{name}',
                log_dir=os.path.join(args.out, 'logs', name),
                timeout=120.0 + len(seeds) * config.horizon / 2000.0)
            same = np.isclose(run.final_regret, local.final_regret, rtol=0, atol=1e-9) \
                & (run.counts == local.counts).all(axis=1)
            for i, seed in enumerate(seeds):
                rows.append(dict(strategy=label, env_seed=int(seed),
                                 agent_seed=int(seed + offset), pulls=config.horizon,
                                 node_regret=float(run.final_regret[i]),
                                 in_process_regret=float(local.final_regret[i]),
                                 same_regret_and_counts=bool(same[i]),
                                 pulls_per_second=len(seeds) * config.horizon / run.seconds))
            tqdm.write(f'  nodes {label:15s} {len(seeds)} seeds x {config.horizon} pulls in '
                       f'{run.seconds:.1f} s ({len(seeds) * config.horizon / run.seconds:.0f} '
                       f'pulls/s): {int(same.sum())}/{len(seeds)} identical to in-process')
            sys.stdout.flush()
            write_csv(os.path.join(args.out, 'nodes.csv'), rows, list(rows[0]))
    finally:
        rclpy.try_shutdown()
    return rows


def main(argv=None) -> int:
    from rl_runtime.launching import exit_on_stop
    return exit_on_stop('bandit_experiments', run, argv)


def run(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        config = env_config_from(args)
        specs = strategy_specs(args, config)
    except (ConfigError, SpecError, RewardRangeError) as exc:
        print(f'bandit_experiments: {exc}', file=sys.stderr)
        return 2
    if args.runs < 1 or args.node_seeds < 0 or args.node_seeds > args.runs:
        print('bandit_experiments: need --runs >= 1 and 0 <= --node-seeds <= --runs',
              file=sys.stderr)
        return 2
    os.makedirs(args.out, exist_ok=True)
    seeds = np.arange(args.first_seed, args.first_seed + args.runs)
    print(f'{config.arms}-armed {config.distribution} bandit, {args.runs} runs x '
          f'{config.horizon} pulls per strategy; theta '
          f'{"drawn per seed" if not config.probs else config.probs}', flush=True)
    results, summary, failed = run_strategies(args, config, specs, seeds)
    if summary:
        print()
        print(markdown_table(summary))
    if failed:
        print(f'bandit_experiments: {", ".join(failed)} failed; the outputs hold the others',
              file=sys.stderr)
        return 1
    if args.node_seeds:
        print(f'\nthrough the nodes, first {args.node_seeds} seed(s) of each strategy:')
        rows = run_nodes(args, config, specs)
        if not all(r['same_regret_and_counts'] for r in rows):
            print('bandit_experiments: node runs differ from the in-process runs',
                  file=sys.stderr)
            return 1
    print(f'\nwrote {", ".join(sorted(os.listdir(args.out)))} to {args.out}/')
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
