"""The analysis written to files: ``summary.txt``, ``episodes.csv`` and the figures of the
run's kind (learning curve and Q-table for FrozenLake; cumulative regret, optimal pulls and
pulls per arm, plus ``pulls.csv``, for a bandit)."""
from __future__ import annotations

import os

from rl_core.files import write_csv
from rl_bag.bandit_stats import sorted_regret
from rl_bag.episodes import episode_table
from rl_bag.plots import (grid_shape, learning_curve_figure, optimal_figure, pulls_figure,
                          q_table_figure, regret_figure, save)
from rl_bag.run_data import Run
from rl_bag.run_kind import BANDIT, FROZEN_LAKE
from rl_bag.summary import summary, summary_text

EPISODE_COLUMNS = ('index', 'env_index', 'episode_id', 'mode', 'return', 'length', 'success',
                   'success_rate', 'running_success_rate', 'epsilon', 'time_s')
PULL_COLUMNS = ('env_index', 'episode_id', 'step_id', 'expected_regret', 'cumulative_regret',
                'optimal')


def _bandit_outputs(run: Run, stats: dict, out_dir: str, name: str) -> dict[str, str]:
    b = stats['bandit']
    every, rows = sorted_regret(run), b['rows']     # rows: those of the counted episodes
    paths = {}
    if rows is not None and b['episodes']:
        table = zip(*(every[c].tolist() for c in PULL_COLUMNS))
        paths['pulls_csv'] = write_csv(os.path.join(out_dir, 'pulls.csv'),
                                       (dict(zip(PULL_COLUMNS, r)) for r in table), PULL_COLUMNS)
        paths['regret'] = save(regret_figure(rows, b['episodes'], b['setting'],
                                             f'{name}: cumulative regret'),
                               os.path.join(out_dir, 'regret.png'))
        paths['optimal'] = save(optimal_figure(rows, b['episodes'],
                                               f'{name}: optimal pulls over time'),
                                os.path.join(out_dir, 'optimal_pulls.png'))
    if b['pulls_per_arm'] is not None:
        paths['pulls_per_arm'] = save(pulls_figure(b['pulls_per_arm'], b['episodes'],
                                                   f'{name}: pulls per arm'),
                                      os.path.join(out_dir, 'pulls_per_arm.png'))
    return paths


def write_report(run: Run, out_dir: str) -> tuple[dict[str, str], dict]:
    """Writes every output of the run's kind; returns ({output: path}, the summary)."""
    os.makedirs(out_dir, exist_ok=True)
    rows = episode_table(run)
    stats = summary(run, rows)
    name = os.path.basename(os.path.normpath(run.path))
    paths = {'csv': write_csv(os.path.join(out_dir, 'episodes.csv'), rows, EPISODE_COLUMNS)}
    if stats['kind_env'] == BANDIT:
        paths.update(_bandit_outputs(run, stats, out_dir, name))
    else:
        paths['learning_curve'] = save(
            learning_curve_figure(rows, f'{name}: {stats["kind"]} learning curve',
                                  success=stats['kind_env'] == FROZEN_LAKE),
            os.path.join(out_dir, 'learning_curve.png'))
        if run.q_table is not None and grid_shape(run.q_table, run.description):
            paths['q_table'] = save(
                q_table_figure(run.q_table, run.description,
                               f'{name}: Q-table and greedy policy'),
                os.path.join(out_dir, 'q_table.png'))
    paths['summary'] = os.path.join(out_dir, 'summary.txt')
    with open(paths['summary'], 'w', encoding='utf-8') as f:
        f.write(summary_text(stats))
    return paths, stats
