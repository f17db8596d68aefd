"""The analysis written to files: ``episodes.csv``, ``summary.txt`` and the figures."""
from __future__ import annotations

import csv
import os

from rl_bag.episodes import episode_table
from rl_bag.plots import plot_learning_curve, plot_q_table
from rl_bag.run_data import Run
from rl_bag.summary import summary, summary_text


def write_csv(rows: list[dict], path: str) -> None:
    columns = ['index', 'env_index', 'episode_id', 'mode', 'return', 'length', 'success',
               'success_rate', 'running_success_rate', 'epsilon', 'time_s']
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


def write_report(run: Run, out_dir: str) -> dict[str, str]:
    """Writes the four outputs; returns {kind: path}."""
    os.makedirs(out_dir, exist_ok=True)
    rows = episode_table(run)
    stats = summary(run, rows)
    paths = {'csv': os.path.join(out_dir, 'episodes.csv'),
             'summary': os.path.join(out_dir, 'summary.txt'),
             'learning_curve': os.path.join(out_dir, 'learning_curve.png'),
             'q_table': os.path.join(out_dir, 'q_table.png')}
    write_csv(rows, paths['csv'])
    with open(paths['summary'], 'w', encoding='utf-8') as f:
        f.write(summary_text(stats))
    name = os.path.basename(os.path.normpath(run.path))
    env = run.description.get('env_id', '')
    plot_learning_curve(rows, paths['learning_curve'], f'{name}: {env} learning curve')
    if run.q_table is not None:
        plot_q_table(run.q_table, run.description, paths['q_table'],
                     f'{name}: Q-table and greedy policy')
    else:
        paths.pop('q_table')
    return paths
