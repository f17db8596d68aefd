"""The analysis' figures (matplotlib, no display needed)."""
from __future__ import annotations

import math

import numpy as np


def _pyplot():
    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt
    return plt


def plot_learning_curve(rows: list[dict], path: str, title: str) -> None:
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(9, 4.5), dpi=100)
    x = np.array([r['index'] for r in rows])
    returns = np.array([r['return'] for r in rows])
    evaluation = np.array([r['mode'] == 'eval' for r in rows], dtype=bool)
    if len(rows):
        ax.scatter(x[~evaluation], returns[~evaluation], s=4, alpha=0.25, color='tab:blue',
                   label='episode return (train)')
        if evaluation.any():
            ax.scatter(x[evaluation], returns[evaluation], s=4, alpha=0.25, color='tab:green',
                       label='episode return (eval)')
        window = max(1, min(50, len(rows) // 10))
        smooth = np.convolve(returns, np.ones(window) / window, mode='valid')
        ax.plot(x[window - 1:], smooth, color='tab:blue', lw=1.5,
                label=f'return, mean of {window}')
    ax.set_xlabel('episode')
    ax.set_ylabel('return')
    ax.set_ylim(-0.05, max(1.05, float(returns.max()) * 1.05 if len(rows) else 1.05))
    rate_axis = ax.twinx()
    rate_axis.plot(x, [r['success_rate'] for r in rows], color='tab:red', lw=1.5,
                   label='running success rate (agent)')
    rate_axis.set_ylabel('success rate')
    rate_axis.set_ylim(-0.02, 1.02)
    if evaluation.any():
        first_eval = int(x[evaluation][0])
        ax.axvline(first_eval, color='gray', ls='--', lw=1)
        ax.text(first_eval, 1.0, ' eval', color='gray', va='top')
    handles = ax.get_legend_handles_labels()[0] + rate_axis.get_legend_handles_labels()[0]
    labels = ax.get_legend_handles_labels()[1] + rate_axis.get_legend_handles_labels()[1]
    ax.legend(handles, labels, loc='center right', fontsize=8)
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


ARROWS = {'LEFT': (-1, 0), 'DOWN': (0, 1), 'RIGHT': (1, 0), 'UP': (0, -1)}


def plot_q_table(q: np.ndarray, description: dict, path: str, title: str) -> None:
    """Heatmap of max_a Q(s, a) laid out on the map, greedy action drawn as arrows."""
    plt = _pyplot()
    rows = list(description.get('map') or [])
    n_states, n_actions = q.shape
    if rows and len(rows) * len(rows[0]) == n_states:
        height, width = len(rows), len(rows[0])
    else:
        width = int(round(math.sqrt(n_states)))
        height, rows = (n_states // width, []) if width * width == n_states else (1, [])
        width = n_states // height
    names = list(description.get('action_names') or [])
    value = q.max(axis=1).reshape(height, width)
    fig, ax = plt.subplots(figsize=(1.2 * width + 2, 1.2 * height + 1), dpi=100)
    image = ax.imshow(value, cmap='viridis')
    fig.colorbar(image, ax=ax, label='max_a Q(s, a)')
    for s in range(n_states):
        r, c = divmod(s, width)
        cell = rows[r][c] if rows else ''
        ax.text(c - 0.42, r - 0.32, cell, color='white', fontsize=10, fontweight='bold')
        if cell in ('H', 'G') or not np.any(q[s]):
            continue
        a = int(np.argmax(q[s]))
        dx, dy = ARROWS.get(names[a] if a < len(names) else '', (0, 0))
        if dx or dy:
            ax.annotate('', xy=(c + 0.3 * dx, r + 0.3 * dy), xytext=(c - 0.3 * dx, r - 0.3 * dy),
                        arrowprops=dict(arrowstyle='->', color='white', lw=2))
        else:
            ax.text(c, r, str(a), color='white', ha='center', va='center')
    ax.set_xticks(range(width))
    ax.set_yticks(range(height))
    ax.set_title(title)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)
