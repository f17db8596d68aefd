"""The analysis' figures (matplotlib, no display needed). Each ``*_figure`` returns the figure;
:func:`save` writes and closes it. Legends sit below the axes, never over the data.
"""
from __future__ import annotations

import math
import os

import numpy as np
from matplotlib import colormaps
from matplotlib.patches import Patch

from rl_agent_node.bandits.bounds import lai_robbins
from rl_bag.run_data import BANDIT, SUCCESS_WINDOW, Run, episode_table
from rl_bag.summary import (BanditEpisode, optimal_window, rolling_mean, sorted_regret, summary,
                            summary_text)
from rl_core.files import write_csv


# Lines (or bar groups) drawn per figure at most, one per env and episode.
MAX_LINES = 12
# Bars up to this many carry their count.
LABELLED_BARS = 40


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def legend_below(ax, handles=None, labels=None) -> None:
    """The legend under the axes (and under its x label), in as many columns as fit."""
    if handles is None:
        handles, labels = ax.get_legend_handles_labels()
    if handles:
        # Just under the lowest of the axes' tick labels and x label, as drawn.
        fig = ax.figure
        fig.canvas.draw()
        bottom = ax.get_tightbbox(fig.canvas.get_renderer(), bbox_extra_artists=[]).y0
        y = ax.transAxes.inverted().transform((0.0, bottom))[1]
        ax.legend(handles, labels, loc='upper center', bbox_to_anchor=(0.5, y - 0.02),
                  ncol=min(len(handles), 3), fontsize=8, frameon=False)


def save(fig, path: str) -> str:
    """Writes the figure (the legend outside the axes included) and closes it."""
    fig.savefig(path, bbox_inches='tight')
    _pyplot().close(fig)
    return path


def learning_curve_figure(rows: list[dict], title: str, success: bool = True,
                          threshold: float | None = None):
    """Episode returns (and, where the env has a goal, the running success rate of
    :func:`rl_bag.run_data.episode_table`;
    where its spec has one, the reward threshold) above episode lengths, by episode."""
    plt = _pyplot()
    fig, (ax, length_axis) = plt.subplots(2, 1, figsize=(9, 6.5), dpi=100, sharex=True,
                                          gridspec_kw={'height_ratios': (2, 1)})
    x = np.array([r['index'] for r in rows])
    returns = np.array([r['return'] for r in rows])
    lengths = np.array([r['length'] for r in rows])
    evaluation = np.array([r['mode'] == 'eval' for r in rows], dtype=bool)
    if len(rows):
        window = max(1, min(50, len(rows) // 10))
        for axis, values, what in ((ax, returns, 'return'), (length_axis, lengths, 'length')):
            axis.scatter(x[~evaluation], values[~evaluation], s=4, alpha=0.25,
                         color='tab:blue', label=f'episode {what} (train)')
            if evaluation.any():
                axis.scatter(x[evaluation], values[evaluation], s=4, alpha=0.25,
                             color='tab:green', label=f'episode {what} (eval)')
            smooth = np.convolve(values, np.ones(window) / window, mode='valid')
            axis.plot(x[window - 1:], smooth, color='tab:blue', lw=1.5,
                      label=f'{what}, mean of {window}')
    length_axis.set_xlabel('episode')
    ax.set_ylabel('return')
    length_axis.set_ylabel('length (steps)')
    low = min(-0.05, float(returns.min()) * 1.05) if len(rows) else -0.05
    ax.set_ylim(low, max(1.05, float(returns.max()) * 1.05 if len(rows) else 1.05))
    if threshold is not None:
        ax.axhline(threshold, color='tab:orange', ls=':', lw=1.5,
                   label=f'reward threshold {threshold:g} (env spec)')
        low, high = ax.get_ylim()
        margin = 0.05 * (max(high, threshold) - min(low, threshold))   # off the frame
        ax.set_ylim(min(low, threshold - margin), max(high, threshold + margin))
    more = ([], [])
    if success:
        rate_axis = ax.twinx()
        rate = np.array([r['running_success_rate'] for r in rows], dtype=np.float64)
        for mode, colour in ((~evaluation, 'tab:red'), (evaluation, 'darkgreen')):
            # Each mode's own rate over its own episodes, once its window is full (or holds
            # half of them): a rate over its first few episodes is mostly noise.
            count = int(mode.sum())
            start = min(SUCCESS_WINDOW, count // 2 + 1) - 1
            if count:
                rate_axis.plot(x[mode][start:], rate[mode][start:], color=colour, lw=1.5,
                               marker='o' if count - start < 20 else None, markersize=3,
                               label=f'success rate ({"eval" if mode is evaluation else "train"}'
                                     f'), last {SUCCESS_WINDOW} of its episodes')
        rate_axis.set_ylabel('success rate')
        rate_axis.set_ylim(-0.02, 1.02)
        more = rate_axis.get_legend_handles_labels()
    if evaluation.any():
        first_eval = int(x[evaluation][0])
        for axis in (ax, length_axis):
            axis.axvline(first_eval, color='gray', ls='--', lw=1, label='evaluation starts')
    handles, labels = ax.get_legend_handles_labels()
    legend_below(length_axis, handles + more[0], labels + more[1])
    ax.set_title(title)
    return fig


ARROWS = {'LEFT': (-1, 0), 'DOWN': (0, 1), 'RIGHT': (1, 0), 'UP': (0, -1)}


def grid_shape(q: np.ndarray, description: dict) -> tuple[int, int] | None:
    """(height, width) of the map the Q-table's states lie on; None when they lie on none
    (one state, as a bandit's, or a count that is no rectangle we know)."""
    rows = list(description.get('map') or [])
    n_states = q.shape[0]
    if rows and len(rows) * len(rows[0]) == n_states:
        return len(rows), len(rows[0])
    width = int(round(math.sqrt(n_states)))
    return (width, width) if n_states > 1 and width * width == n_states else None


TERMINAL_CELLS = ('H', 'G')   # holes and the goal: episodes end there, nothing is learned


def q_table_figure(q: np.ndarray, description: dict, title: str,
                   counts: np.ndarray | None = None):
    """Heatmap of max_a Q(s, a) laid out on the map, the greedy action drawn as an arrow.
    Terminal cells (holes, the goal) are grey, their letter only: their values are never
    learned (they keep the initial value), so the colour scale spans the other cells. So are
    the cells never learned from, where ``counts`` (the agent's ``action_counts``, the
    Q-table's shape) says so."""
    plt = _pyplot()
    height, width = grid_shape(q, description)
    rows = list(description.get('map') or [])
    if len(rows) != height:
        rows = []
    names = list(description.get('action_names') or [])
    cells = [[rows[r][c] if rows else '' for c in range(width)] for r in range(height)]
    grey = np.array([[cell in TERMINAL_CELLS for cell in line] for line in cells],
                        dtype=bool).reshape(height, width)
    if counts is not None and np.shape(counts) == q.shape:
        never = (np.asarray(counts).sum(axis=1) == 0).reshape(height, width)
        if not (grey | never).all():     # (nothing learned yet: a scale over the raw values)
            grey |= never
    value = np.ma.masked_array(q.max(axis=1).reshape(height, width), mask=grey)
    cmap = colormaps['viridis'].with_extremes(bad='lightgrey')
    fig, ax = plt.subplots(figsize=(1.0 * width + 2.5, 1.0 * height + 1.5), dpi=100,
                           layout='constrained')
    image = ax.imshow(value, cmap=cmap)
    fig.colorbar(image, ax=ax, label='max_a Q(s, a) (learned cells; grey: never learned)',
                 shrink=0.9)
    norm = image.norm
    for r in range(height):
        for c in range(width):
            s, cell = r * width + c, cells[r][c]
            if grey[r, c]:
                ax.text(c, r, cell, color='black', fontsize=12, fontweight='bold',
                        ha='center', va='center')
                continue
            # Dark marks on the bright end of viridis, white ones on the dark end.
            ink = 'black' if norm(value[r, c]) > 0.6 else 'white'
            ax.text(c - 0.42, r - 0.3, cell, color=ink, fontsize=9, fontweight='bold')
            ax.text(c + 0.42, r + 0.42, f'{value[r, c]:.2f}', color=ink, fontsize=7,
                    ha='right', va='bottom')
            if not np.any(q[s]):
                continue
            a = int(np.argmax(q[s]))
            dx, dy = ARROWS.get(names[a] if a < len(names) else '', (0, 0))
            if dx or dy:
                ax.annotate('', xy=(c + 0.28 * dx, r + 0.28 * dy),
                            xytext=(c - 0.28 * dx, r - 0.28 * dy),
                            arrowprops=dict(arrowstyle='->', color=ink, lw=2))
            else:
                ax.text(c, r, str(a), color=ink, ha='center', va='center')
    ax.set_xticks(range(width))
    ax.set_yticks(range(height))
    ax.set_xlabel('map column')
    ax.set_ylabel('map row')
    # Over the whole figure (axes and colour bar), on lines of its own.
    fig.suptitle(title.replace(': ', ':\n', 1))
    return fig


def regret_figure(rows: dict, episodes: list[BanditEpisode], setting: dict, title: str):
    """Cumulative regret over the pulls of each episode, the Lai-Robbins curve beside it."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    start = 0
    for i, episode in enumerate(episodes):
        stop = start + episode.pulls
        if i < MAX_LINES:
            label = (f'env {episode.env_index}, episode {episode.episode_id}'
                     if len(episodes) > 1 else 'cumulative regret')
            ax.plot(np.arange(1, episode.pulls + 1), rows['cumulative_regret'][start:stop],
                    lw=1.2, label=label if i < 6 else None)
        start = stop
    shown = set()
    for episode in episodes:
        if episode.theta is None or episode.env_index in shown:
            continue
        shown.add(episode.env_index)
        t = np.arange(1, episode.pulls + 1)
        ax.plot(t, lai_robbins(episode.theta, t, setting['distribution'],
                               setting['reward_std']),
                color='black', ls='--', lw=1,
                label='Lai-Robbins (asymptotic lower bound)' if len(shown) == 1 else None)
    ax.set_xlabel('pull')
    ax.set_ylabel('cumulative expected regret')
    ax.set_title(title if shown else
                 f'{title}\n(theta unknown: no arm_values topic, so no Lai-Robbins curve)')
    legend_below(ax)
    return fig


def optimal_figure(rows: dict, episodes: list[BanditEpisode], title: str):
    """The share of optimal pulls over the run, per env, in a moving window."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    envs = sorted({e.env_index for e in episodes})[:MAX_LINES]
    window = optimal_window(max((e.pulls for e in episodes), default=0))
    for env in envs:
        flags = rows['optimal'][rows['env_index'] == env]
        ax.plot(np.arange(1, len(flags) + 1), 100 * rolling_mean(flags, window), lw=1.2,
                label=f'env {env}' if len(envs) > 1 else f'optimal pulls, last {window}')
    ax.set_ylim(-2, 102)
    ax.set_xlabel('pull (over the run)')
    ax.set_ylabel(f'% optimal pulls (moving window of {window})')
    ax.set_title(title)
    legend_below(ax)
    return fig


def pulls_figure(table: np.ndarray, episodes: list[BanditEpisode], title: str):
    """Pulls per arm, one bar group per env; the best arm (when theta is known) marked."""
    plt = _pyplot()
    envs, arms = table.shape
    fig, ax = plt.subplots(figsize=(max(6.0, 0.5 * arms + 3), 4.5), dpi=100)
    shown = [env for env in range(envs) if table[env].sum()][:MAX_LINES]
    width = 0.8 / max(1, len(shown))
    best = {e.env_index: int(np.argmax(e.theta)) for e in episodes if e.theta is not None}
    for i, env in enumerate(shown):
        x = np.arange(arms) + (i - (len(shown) - 1) / 2) * width
        bars = ax.bar(x, table[env], width=width,
                      label=f'env {env}' if len(shown) > 1 else 'pulls')
        if arms * len(shown) <= LABELLED_BARS:
            ax.bar_label(bars, fontsize=7)
        if env in best:
            bars[best[env]].set_hatch('//')
            bars[best[env]].set_edgecolor('black')
    handles, labels = ax.get_legend_handles_labels()
    if best:
        handles.append(Patch(facecolor='white', edgecolor='black', hatch='//'))
        labels.append('best arm (from theta)')
    ax.set_xticks(range(arms))
    ax.set_xlabel('arm')
    ax.set_ylabel('pulls')
    ax.set_title(title)
    legend_below(ax, handles, labels)
    return fig


# ------------------------------------------------------------------------------------------------
# The analysis written to files: ``summary.txt``, ``episodes.csv`` and the figures of the
# run's kind (learning curve and Q-table for FrozenLake; cumulative regret, optimal pulls and
# pulls per arm, plus ``pulls.csv``, for a bandit).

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
                                  success=stats['goal'] is not None,
                                  threshold=stats['reward_threshold']),
            os.path.join(out_dir, 'learning_curve.png'))
        if run.q_table is not None and grid_shape(run.q_table, run.description):
            paths['q_table'] = save(
                q_table_figure(run.q_table, run.description,
                               f'{name}: Q-table and greedy policy', run.action_counts),
                os.path.join(out_dir, 'q_table.png'))
    paths['summary'] = os.path.join(out_dir, 'summary.txt')
    with open(paths['summary'], 'w', encoding='utf-8') as f:
        f.write(summary_text(stats))
    return paths, stats
