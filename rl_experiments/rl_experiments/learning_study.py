"""Which tabular learner settles at the optimum of slippery FrozenLake, measured.

Every run trains one configuration (algorithm, step-size schedule, discount, epsilon schedule)
on one map for a fixed number of episodes, with ``--num-envs`` envs side by side (the nodes'
batching), in process: the env node's and the agent node's own servers, the same code and
seeds as a run through the nodes (``rl_experiments.in_process``). Every ``--evaluate-every``
training episodes the greedy policy is evaluated exactly (backward induction over the step
limit) and compared with the best any stationary policy reaches
(``planning.best_stationary``). Per run: the final value, the env steps until the
value first reached ``--target`` x best and until it stayed there, and what the stopping rule
(``rl_agent_node.convergence``, replayed over the evaluations: it changes nothing before it
says stop) would have done: when it stops, why, and the value of the best policy it keeps.

Writes ``runs.csv`` (one row per run), ``curves.csv`` (every evaluation), ``summary.csv``,
``summary.md`` and ``learning.png`` to ``--out``.
"""
from __future__ import annotations

import argparse
import csv
import multiprocessing
import os
import sys
import time
from dataclasses import dataclass

import numpy as np
from gymnasium.envs.toy_text.frozen_lake import generate_random_map

from rl_agent_node.algorithms import ALGORITHMS
from rl_agent_node.convergence import ConvergenceConfig, stop_point
from rl_agent_node import planning
from rl_core.files import write_csv
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_experiments.in_process import run_in_process

# The survey's exploration: epsilon 1 -> 0.01, times 0.9997 after every training episode.
EPSILON = dict(epsilon=1.0, epsilon_decay=0.9997, epsilon_min=0.01)
# alpha 0.1, times 0.9999 per training episode, down to 0.001 (0.022 when epsilon reaches
# its floor after 15,350 episodes, 0.014 after 20,000).
DECAY = dict(learning_rate=0.1, learning_rate_schedule='decay', learning_rate_decay=0.9999,
             learning_rate_min=0.001)

# name -> (agent node algorithm, its parameters besides EPSILON)
CONFIGS = {
    'q_constant_g0.99': ('q_learning', dict(learning_rate=0.1, discount=0.99)),
    'q_constant': ('q_learning', dict(learning_rate=0.1, discount=0.995)),
    'q_visits_w0.8': ('q_learning', dict(learning_rate_schedule='visits',
                                         learning_rate_exponent=0.8, learning_rate_min=0.01,
                                         discount=0.995)),
    'q_visits': ('q_learning', dict(learning_rate_schedule='visits',
                                    learning_rate_exponent=0.51, learning_rate_min=0.02,
                                    discount=0.995)),
    'q_visits_optimistic': ('q_learning', dict(learning_rate_schedule='visits',
                                               learning_rate_exponent=0.51,
                                               learning_rate_min=0.02, discount=0.995,
                                               initial_value=1.0)),
    'q_decay': ('q_learning', dict(DECAY, discount=0.995)),
    'q_decay_optimistic': ('q_learning', dict(DECAY, discount=0.995, initial_value=1.0)),
    'double_q_decay': ('double_q_learning', dict(DECAY, discount=0.995)),
    'double_q_visits': ('double_q_learning', dict(learning_rate_schedule='visits',
                                                  learning_rate_exponent=0.51,
                                                  learning_rate_min=0.02, discount=0.995)),
    'expected_sarsa_decay': ('expected_sarsa', dict(DECAY, discount=0.995)),
}
DEFAULT_CONFIGS = ('q_constant_g0.99', 'q_visits', 'q_decay', 'double_q_decay',
                   'expected_sarsa_decay')


@dataclass(frozen=True)
class MapSpec:
    env: FrozenLakeConfig
    episodes: int       # training episodes per run


def random_map(seed: int) -> tuple[str, ...]:
    return tuple(generate_random_map(size=8, p=0.8, seed=seed))


MAPS = {
    '8x8': MapSpec(FrozenLakeConfig(map_name='8x8', max_episode_steps=200), 20000),
    '4x4': MapSpec(FrozenLakeConfig(map_name='4x4', max_episode_steps=100), 15000),
    'random8_seed1': MapSpec(FrozenLakeConfig(desc=random_map(1), max_episode_steps=200), 20000),
    'random8_seed2': MapSpec(FrozenLakeConfig(desc=random_map(2), max_episode_steps=200), 20000),
}

RUN_FIELDS = ('map', 'config', 'algorithm', 'seed', 'episodes', 'env_steps', 'best_stationary',
              'final_value', 'final_ratio', 'reach_steps', 'settle_steps', 'stop_reason',
              'stop_episodes', 'stop_steps', 'kept_value', 'kept_ratio',
              'after_stop_within', 'seconds')
CURVE_FIELDS = ('map', 'config', 'seed', 'train_episodes', 'env_steps', 'value')


def best_stationary(env: FrozenLakeConfig) -> float:
    """The best stationary policy's exact value, searched from the planned policy (a good
    incumbent makes the branch and bound fast)."""
    return planning.best_stationary(tabular_model(make_frozen_lake(env)),
                                    env.max_episode_steps)[0]


def algo_config(name: str):
    algorithm, values = CONFIGS[name]
    return algorithm, ALGORITHMS[algorithm].config_cls(**{**EPSILON, **values})


def rule_config(args) -> ConvergenceConfig:
    return ConvergenceConfig(stop_rule='converged', evaluate_every=args.evaluate_every,
                             stop_tolerance=args.tolerance, stop_patience=args.patience,
                             plateau_patience=args.plateau_patience,
                             min_train_episodes=args.min_train_episodes)


def first_reach(values: np.ndarray, threshold: float) -> int | None:
    hits = np.flatnonzero(values >= threshold)
    return int(hits[0]) if hits.size else None


def settled_from(values: np.ndarray, threshold: float) -> int | None:
    """The first evaluation from which every later one stays at or above ``threshold``."""
    below = np.flatnonzero(values < threshold)
    if not below.size:
        return 0
    return None if below[-1] == values.size - 1 else int(below[-1]) + 1


def rule_columns(rule: ConvergenceConfig, best: float, checkpoints, steps) -> dict:
    """What the stopping rule would have done in a run with these evaluations: where it
    stops, why, the best policy it keeps, and how often the learner, had it gone on, was
    within tolerance after the stop."""
    values = np.array([v for _, v in checkpoints])
    stopped, index = stop_point(rule, best, checkpoints)
    after = values[index + 1:] if index is not None else values[:0]
    return dict(stop_reason=stopped.decision.reason or 'none',
                stop_episodes='' if index is None else checkpoints[index][0],
                stop_steps='' if index is None else int(steps[index]),
                kept_value=round(stopped.best_value, 6),
                kept_ratio=round(stopped.best_value / best, 6),
                after_stop_within=round(float((after >= (1 - rule.stop_tolerance) * best).mean()), 3)
                if after.size else '')


def replay_rule(rows: list[dict], curves: list[dict], rule: ConvergenceConfig) -> None:
    """Recomputes the rule's columns of ``rows`` from their curves (other rule settings
    without running anything again)."""
    by_run = {}
    for c in curves:
        by_run.setdefault((c['map'], c['config'], c['seed']), []).append(c)
    for row in rows:
        curve = sorted(by_run.get((row['map'], row['config'], row['seed']), []),
                       key=lambda c: c['train_episodes'])
        if curve:
            row.update(rule_columns(rule, row['best_stationary'],
                                    [(c['train_episodes'], c['value']) for c in curve],
                                    [c['env_steps'] for c in curve]))


def run_one(task) -> tuple[dict, list]:
    map_name, config_name, seed, episodes, num_envs, every, best, target, rule = task
    spec = MAPS[map_name]
    algorithm, config = algo_config(config_name)
    steps_at = []                       # env steps at each evaluation
    counted = {'episodes': 0, 'steps': 0}

    def on_stats(rows: np.ndarray) -> None:
        training = rows[:, 5] == 0
        counted['episodes'] += int(training.sum())
        counted['steps'] += int(rows[training, 3].sum())
        while (len(steps_at) + 1) * every <= min(counted['episodes'], episodes):
            steps_at.append(counted['steps'])

    start = time.perf_counter()
    result = run_in_process(spec.env, seed, algorithm, config, seed, episodes,
                            checkpoint_every=every, num_envs=num_envs, on_stats=on_stats)
    values = np.array([v for _, v in result.checkpoints])
    steps = np.array(steps_at[:values.size])
    threshold = target * best
    reach, settle = first_reach(values, threshold), settled_from(values, threshold)
    row = dict(map=map_name, config=config_name, algorithm=algorithm, seed=seed,
               episodes=episodes, env_steps=int(steps[-1]), best_stationary=round(best, 6),
               final_value=round(float(values[-1]), 6),
               final_ratio=round(float(values[-1]) / best, 6),
               reach_steps='' if reach is None else int(steps[reach]),
               settle_steps='' if settle is None else int(steps[settle]),
               **rule_columns(rule, best, result.checkpoints, steps),
               seconds=round(time.perf_counter() - start, 2))
    curve = [dict(map=map_name, config=config_name, seed=seed, train_episodes=e,
                  env_steps=int(s), value=round(v, 6))
             for (e, v), s in zip(result.checkpoints, steps)]
    return row, curve


def median_steps(values) -> str:
    """Median with the runs that never got there counted as infinitely late."""
    finite = sorted(v for v in values if v != '')
    n = len(values)
    if len(finite) * 2 <= n:
        return '—'
    padded = finite + [float('inf')] * (n - len(finite))
    return f'{np.median(padded) / 1e6:.2f} M'


def summarize(rows: list[dict], args) -> list[dict]:
    out = []
    for map_name in args.maps:
        for config_name in args.configs:
            runs = [r for r in rows if r['map'] == map_name and r['config'] == config_name]
            if not runs:
                continue
            final = np.array([r['final_ratio'] for r in runs])
            kept = np.array([r['kept_ratio'] for r in runs])
            reasons = [r['stop_reason'] for r in runs]
            out.append(dict(
                map=map_name, config=config_name, runs=len(runs),
                best_stationary=runs[0]['best_stationary'],
                final_median=round(float(np.median(final)), 4),
                final_q10=round(float(np.quantile(final, 0.1)), 4),
                final_min=round(float(final.min()), 4),
                reach_median=median_steps([r['reach_steps'] for r in runs]),
                settled=sum(r['settle_steps'] != '' for r in runs),
                settle_median=median_steps([r['settle_steps'] for r in runs]),
                converged=reasons.count('converged'),
                stop_median=median_steps([r['stop_steps'] if r['stop_reason'] != 'none'
                                          else '' for r in runs]),
                kept_median=round(float(np.median(kept)), 4),
                kept_min=round(float(kept.min()), 4)))
    return out


def markdown(summary: list[dict], args) -> str:
    t = args.target
    lines = [f'| map (best stationary) | configuration | final / best: median, 10%, min | '
             f'env steps to {t:g} x best (median) | stayed >= {t:g} x best to the end '
             f'(runs, median steps from) | rule: converged runs, median steps at the stop, '
             f'kept / best median, min |',
             '|---|---|---|---|---|---|']
    for s in summary:
        lines.append(
            f"| {s['map']} ({s['best_stationary']:.4f}) | {s['config']} | "
            f"{s['final_median']:.3f}, {s['final_q10']:.3f}, {s['final_min']:.3f} | "
            f"{s['reach_median']} | {s['settled']}/{s['runs']}, {s['settle_median']} | "
            f"{s['converged']}/{s['runs']}, {s['stop_median']}, {s['kept_median']:.3f}, "
            f"{s['kept_min']:.3f} |")
    return '\n'.join(lines)


def plot(path: str, curves: list, args, best: dict, seeds: int) -> None:
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    columns = min(2, len(args.maps))
    lines = -(-len(args.maps) // columns)
    fig, axes = plt.subplots(lines, columns, figsize=(6.5 * columns, 4.5 * lines),
                             squeeze=False)
    for ax in axes.flat[len(args.maps):]:
        ax.axis('off')
    for ax, map_name in zip(axes.flat, args.maps):
        for i, config_name in enumerate(args.configs):
            runs = {}
            for c in curves:
                if c['map'] == map_name and c['config'] == config_name:
                    runs.setdefault(c['seed'], []).append((c['env_steps'],
                                                           c['value'] / best[map_name]))
            if not runs:
                continue
            length = min(len(r) for r in runs.values())
            steps = np.median([[s for s, _ in r[:length]] for r in runs.values()], axis=0)
            values = np.array([[v for _, v in r[:length]] for r in runs.values()])
            ax.plot(steps / 1e6, np.median(values, axis=0), color=f'C{i}', lw=1.6,
                    label=config_name)
            ax.fill_between(steps / 1e6, np.quantile(values, 0.1, axis=0),
                            np.quantile(values, 0.9, axis=0), color=f'C{i}', alpha=0.12)
        ax.axhline(args.target, color='k', ls='--', lw=0.8)
        ax.set_ylim(0.5, 1.02)
        ax.set_title(f'{map_name} (best stationary {best[map_name]:.4f})')
        ax.set_xlabel('env steps (millions)')
        ax.set_ylabel('exact greedy value / best stationary')
    axes[0][0].legend(fontsize=7, loc='lower right')
    fig.suptitle(f'median and 10-90% band over {seeds} seeds')
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def progress(total: int):
    """A tqdm bar if tqdm is installed, else a line every ten runs."""
    try:
        from tqdm import tqdm
        return tqdm(total=total, unit='run', smoothing=0.05)
    except ImportError:
        class Lines:
            n, start = 0, time.monotonic()

            def update(self, k=1):
                self.n += k
                if self.n % 10 == 0 or self.n == total:
                    print(f'  {self.n}/{total} runs, {time.monotonic() - self.start:.0f} s',
                          flush=True)

            def close(self):
                pass
        return Lines()


def parse_args(argv):
    p = argparse.ArgumentParser(prog='learning_study', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('--maps', nargs='+', default=list(MAPS), choices=MAPS)
    p.add_argument('--configs', nargs='+', default=list(DEFAULT_CONFIGS), choices=CONFIGS)
    p.add_argument('--seeds', type=int, default=10, help='seeds 0..N-1 (env and agent)')
    p.add_argument('--episodes', type=int, default=0,
                   help='training episodes per run (default: 15,000 on 4x4, 20,000 on 8x8)')
    p.add_argument('--num-envs', type=int, default=64, help='envs per run, side by side')
    p.add_argument('--evaluate-every', type=int, default=100,
                   help='training episodes between exact evaluations')
    p.add_argument('--target', type=float, default=0.99,
                   help='the share of the best stationary value that counts as reached')
    rule = p.add_argument_group('the stopping rule replayed over every run')
    defaults = ConvergenceConfig()
    rule.add_argument('--tolerance', type=float, default=defaults.stop_tolerance)
    rule.add_argument('--patience', type=int, default=defaults.stop_patience)
    rule.add_argument('--plateau-patience', type=int, default=defaults.plateau_patience)
    rule.add_argument('--min-train-episodes', type=int, default=defaults.min_train_episodes)
    p.add_argument('--jobs', type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument('--out', default=os.path.join('results', 'learning'))
    p.add_argument('--append', action='store_true',
                   help='keep the runs of other maps and configurations already in --out '
                        '(and report them all)')
    p.add_argument('--summarize', action='store_true',
                   help='run nothing: report every run in --out/runs.csv and curves.csv (say '
                        'of an interrupted study), the stopping rule replayed with the '
                        'settings given here')
    args = p.parse_args(argv)
    for name in ('seeds', 'num_envs', 'evaluate_every', 'jobs'):
        if getattr(args, name) < 1:
            p.error(f'--{name.replace("_", "-")} must be at least 1')
    if args.episodes and args.episodes < args.evaluate_every:
        p.error('--episodes must be at least --evaluate-every')
    if not 0.0 < args.target <= 1.0:
        p.error('--target must lie in (0, 1]')
    return args


def read_csv(path: str) -> list[dict]:
    """A CSV this command wrote, numbers as numbers ('' stays '')."""
    def value(text: str):
        for kind in (int, float):
            try:
                return kind(text)
            except ValueError:
                pass
        return text
    with open(path, newline='') as f:
        return [{k: value(v) for k, v in row.items()} for row in csv.DictReader(f)]


def run_study(args) -> tuple[list[dict], list[dict]]:
    best = {m: best_stationary(MAPS[m].env) for m in args.maps}
    rule = rule_config(args)
    tasks = [(m, c, seed, args.episodes or MAPS[m].episodes, args.num_envs,
              args.evaluate_every, best[m], args.target, rule)
             for m in args.maps for c in args.configs for seed in range(args.seeds)]
    print(f'{len(tasks)} runs ({len(args.maps)} maps x {len(args.configs)} configurations x '
          f'{args.seeds} seeds, {args.num_envs} envs each, {args.jobs} jobs); best stationary: '
          + ', '.join(f'{m} {v:.4f}' for m, v in best.items()), flush=True)
    rows, curves = [], []
    runs_path, curves_path = (os.path.join(args.out, name) for name in ('runs.csv', 'curves.csv'))
    if args.append and os.path.exists(runs_path):
        done = {(m, c) for m, c, *_ in tasks}
        rows = [r for r in read_csv(runs_path) if (r['map'], r['config']) not in done]
        curves = [c for c in read_csv(curves_path) if (c['map'], c['config']) not in done] \
            if os.path.exists(curves_path) else []
    # Spawned workers, not forked ones: a fork of a process that has used rclpy can hang.
    pool = multiprocessing.get_context('spawn').Pool(args.jobs) if args.jobs > 1 else None
    bar = progress(len(tasks))
    # Each run is written as it ends (an interrupted study keeps what it measured, and
    # --summarize reports it); the files are rewritten in order at the end.
    live_runs = open(runs_path, 'w', newline='')
    live_curves = open(curves_path, 'w', newline='')
    run_writer = csv.DictWriter(live_runs, fieldnames=RUN_FIELDS)
    curve_writer = csv.DictWriter(live_curves, fieldnames=CURVE_FIELDS)
    run_writer.writeheader()
    curve_writer.writeheader()
    run_writer.writerows(rows)
    curve_writer.writerows(curves)
    try:
        results = pool.imap_unordered(run_one, tasks) if pool else map(run_one, tasks)
        for row, curve in results:
            rows.append(row)
            curves += curve
            run_writer.writerow(row)
            curve_writer.writerows(curve)
            live_runs.flush()
            live_curves.flush()
            bar.update(1)
    finally:
        live_runs.close()
        live_curves.close()
        bar.close()
        if pool:
            pool.terminate()
            pool.join()
    return rows, curves


def report(rows: list[dict], curves: list[dict], args) -> None:
    """Summary table, CSVs (in order) and plot of the runs of ``args.maps`` x
    ``args.configs``."""
    args.maps = [m for m in args.maps if any(r['map'] == m for r in rows)]
    args.configs = [c for c in args.configs if any(r['config'] == c for r in rows)]
    order = {(m, c): i for i, (m, c) in enumerate((m, c) for m in args.maps
                                                  for c in args.configs)}
    rows = sorted((r for r in rows if (r['map'], r['config']) in order),
                  key=lambda r: (order[(r['map'], r['config'])], r['seed']))
    curves = sorted((c for c in curves if (c['map'], c['config']) in order),
                    key=lambda c: (order[(c['map'], c['config'])], c['seed'],
                                   c['train_episodes']))
    summary = summarize(rows, args)
    write_csv(os.path.join(args.out, 'runs.csv'), rows, RUN_FIELDS)
    write_csv(os.path.join(args.out, 'curves.csv'), curves, CURVE_FIELDS)
    write_csv(os.path.join(args.out, 'summary.csv'), summary, list(summary[0]))
    table = markdown(summary, args)
    with open(os.path.join(args.out, 'summary.md'), 'w') as f:
        f.write(table + '\n')
    best = {r['map']: r['best_stationary'] for r in rows}
    plot(os.path.join(args.out, 'learning.png'), curves, args, best,
         len({r['seed'] for r in rows}))
    print(table)
    print(f'wrote runs.csv, curves.csv, summary.csv, summary.md, learning.png to {args.out}/')


def main(argv=None) -> int:
    args = parse_args(sys.argv[1:] if argv is None else argv)
    os.makedirs(args.out, exist_ok=True)
    if args.summarize:
        rows = read_csv(os.path.join(args.out, 'runs.csv'))
        path = os.path.join(args.out, 'curves.csv')
        curves = read_csv(path) if os.path.exists(path) else []
        replay_rule(rows, curves, rule_config(args))
    else:
        rows, curves = run_study(args)
    if not rows:
        print('learning_study: no runs to report', file=sys.stderr)
        return 1
    if args.append or args.summarize:      # every map and configuration in the files
        args.maps = list(dict.fromkeys(r['map'] for r in rows))
        args.configs = list(dict.fromkeys(r['config'] for r in rows))
    report(rows, curves, args)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
