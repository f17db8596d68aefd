"""What the bandit experiments write: per-t curves, a per-strategy summary, per-seed results,
each file replaced atomically (a crash leaves the previous version whole, never half a file).

- ``regret.csv``: per strategy and pull t, the mean cumulative regret, its standard error and
  95% band, the share of runs pulling an optimal arm (trailing window), both bounds at t;
- ``summary.csv``: per strategy, the regret at T, optimal pulls over the last tenth, the share
  of runs stuck on a suboptimal arm, both bounds at T, run time;
- ``seeds.csv``: per strategy and seed, the final regret, the share of optimal pulls and the
  pulls per arm.
"""
from __future__ import annotations

import numpy as np

from rl_agent_node.bandits.bounds import lai_robbins, ucb1_bound
from rl_core.files import write_csv
from rl_env_node.envs.bandit import BanditConfig
from rl_experiments.bandit_runs import BanditRuns, agent_seeds_for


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


def optimal_share(result: BanditRuns, window: int) -> np.ndarray:
    """Share of runs pulling an optimal arm, averaged over a trailing window of pulls."""
    share = result.optimal_pulls / result.runs
    c = np.concatenate([[0.0], np.cumsum(share)])
    t = np.arange(1, len(share) + 1)
    start = np.maximum(t - window, 0)
    return (c[t] - c[start]) / (t - start)


def stuck_share(result: BanditRuns) -> float:
    """Share of runs whose most-pulled arm is not an optimal one (stationary arms only)."""
    best = result.theta0 == result.theta0.max(axis=1, keepdims=True)
    return float(np.mean(~best[np.arange(result.runs), result.counts.argmax(axis=1)]))


def window_of(horizon: int) -> int:
    return max(1, horizon // 100)


REGRET_COLUMNS = ('strategy', 't', 'mean_cumulative_regret', 'standard_error', 'ci95_low',
                  'ci95_high', 'optimal_pull_pct', 'lai_robbins', 'ucb1_bound', 'runs')


def write_regret_csv(path: str, config: BanditConfig, results: dict[str, BanditRuns],
                     points: int) -> None:
    horizon = config.horizon
    idx = np.unique(np.linspace(1, horizon, min(points, horizon)).round().astype(int)) - 1
    window = window_of(horizon)
    # Every strategy ran on the same seeds, so on the same instances: the bounds are shared.
    lr, auer = bounds(next(iter(results.values())).theta0, idx + 1, config)
    rows = []
    for label, r in results.items():
        mean, se, opt = r.mean_regret(), r.standard_error(), optimal_share(r, window)
        for j, i in enumerate(idx):
            rows.append(dict(zip(REGRET_COLUMNS, [
                label, i + 1, f'{mean[i]:.4f}', f'{se[i]:.4f}', f'{mean[i] - 1.96 * se[i]:.4f}',
                f'{mean[i] + 1.96 * se[i]:.4f}', f'{100 * opt[i]:.2f}', f'{lr[j]:.4f}',
                f'{auer[j]:.4f}', r.runs])))
    write_csv(path, rows, REGRET_COLUMNS)


def summary_row(spec, result: BanditRuns, config: BanditConfig, seconds: float) -> dict:
    horizon = config.horizon
    last = max(1, horizon // 10)
    lr_t, auer_t = (float(b[-1]) for b in bounds(result.theta0, np.array([horizon]), config))
    return dict(
        strategy=spec.label, algorithm=spec.algorithm, parameters=spec.parameters_text(),
        runs=result.runs, horizon=horizon, mean_regret=float(result.final_regret.mean()),
        standard_error=float(result.standard_error()[-1]),
        optimal_pull_pct_last_tenth=float(100 * result.optimal_pulls[-last:].sum()
                                          / (last * result.runs)),
        stuck_share=stuck_share(result) if config.drift == 0 else float('nan'),
        lai_robbins=lr_t, ucb1_bound=auer_t, seconds=seconds)


def write_summary_csv(path: str, summary: list[dict]) -> None:
    write_csv(path, ({k: f'{v:.4f}' if isinstance(v, float) else v for k, v in row.items()}
                     for row in summary), list(summary[0]))


def write_seeds_csv(path: str, config: BanditConfig, results: dict[str, BanditRuns]) -> None:
    """One row per strategy and seed: final regret, optimal-pull share, pulls per arm."""
    rows = []
    columns = ['strategy', 'env_seed', 'agent_seed', 'final_regret', 'optimal_pull_share',
               *(f'pulls_arm_{a}' for a in range(config.arms))]
    for label, r in results.items():
        share = r.optimal_counts / config.horizon
        for i, (env_seed, agent_seed) in enumerate(zip(r.env_seeds,
                                                       agent_seeds_for(r.env_seeds))):
            rows.append(dict(zip(columns, [label, int(env_seed), int(agent_seed),
                                           f'{r.final_regret[i]:.4f}', f'{share[i]:.6f}',
                                           *map(int, r.counts[i])])))
    write_csv(path, rows, columns)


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
