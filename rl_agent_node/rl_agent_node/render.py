"""Text renderings of tabular results over a grid map (for terminals and logs)."""
from __future__ import annotations

import numpy as np

ARROWS = ('←', '↓', '→', '↑')  # FrozenLake's actions 0..3: LEFT, DOWN, RIGHT, UP


def render_policy(rows, policy) -> str:
    """The greedy action of every frozen cell as an arrow; holes H and goals G as they are."""
    lines = []
    for r, row in enumerate(rows):
        cells = []
        for c, cell in enumerate(row):
            s = r * len(row) + c
            cells.append(cell if cell in 'HG' else ARROWS[int(policy[s])])
        lines.append(' '.join(cells))
    return '\n'.join(lines)


def render_q_table(q: np.ndarray, action_names=('LEFT', 'DOWN', 'RIGHT', 'UP')) -> str:
    names = list(action_names)[:q.shape[1]] + [str(a) for a in range(len(action_names),
                                                                      q.shape[1])]
    header = 'state ' + ' '.join(f'{n:>8}' for n in names)
    body = [f'{s:>5} ' + ' '.join(f'{v:8.4f}' for v in row) for s, row in enumerate(q)]
    return '\n'.join([header] + body)
