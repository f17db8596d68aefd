"""Text renderings of tabular results over a grid map (for terminals and logs).

``rows`` are the map rows (``S``, ``F``, ``H``, ``G`` cells, as in the env description); state
``s`` is cell ``(s // width, s % width)``.
"""
from __future__ import annotations

import numpy as np

ARROWS = ('←', '↓', '→', '↑')  # FrozenLake's actions 0..3: LEFT, DOWN, RIGHT, UP
ARROW_OF = {'LEFT': '←', 'DOWN': '↓', 'RIGHT': '→', 'UP': '↑'}
# Cells where the episode ends: the policy grid shows the cell, not an action.
TERMINAL_CELLS = 'HG'


def _check_fits(rows, n: int) -> None:
    if len(rows) * len(rows[0]) != n:
        raise ValueError(f'{n} states do not fill a {len(rows)}x{len(rows[0])} map')


def render_policy(rows, policy, action_names=None) -> str:
    """The greedy action of every frozen cell as an arrow; holes H and goals G as they are.
    ``action_names`` (the env description's) picks arrows by name; default FrozenLake's."""
    policy = np.asarray(policy, dtype=np.int64).ravel()
    _check_fits(rows, policy.size)
    arrows = ARROWS if action_names is None else tuple(
        ARROW_OF.get(name, name[:1]) for name in action_names)
    lines = []
    for r, row in enumerate(rows):
        cells = []
        for c, cell in enumerate(row):
            s = r * len(row) + c
            cells.append(cell if cell in TERMINAL_CELLS else arrows[int(policy[s])])
        lines.append(' '.join(cells))
    return '\n'.join(lines)


def render_values(rows, values, decimals: int = 6) -> str:
    """The utilities, one line per map row, as the survey's Figure 9 prints them."""
    values = np.asarray(values, dtype=np.float64).ravel()
    _check_fits(rows, values.size)
    width = len(rows[0])
    cells = [f'{v:.{decimals}f}' for v in values]
    size = max(len(c) for c in cells)
    return '\n'.join(' '.join(c.rjust(size) for c in cells[r * width:(r + 1) * width])
                     for r in range(len(rows)))


def render_q_table(q: np.ndarray, action_names=('LEFT', 'DOWN', 'RIGHT', 'UP'),
                   terminal=None) -> str:
    """One line per state. ``terminal`` (a bool per state) marks the states no update ever
    touches (their rows keep the initial value, which would read as a real estimate)."""
    names = list(action_names)[:q.shape[1]] + [str(a) for a in range(len(action_names),
                                                                      q.shape[1])]
    header = 'state ' + ' '.join(f'{n:>8}' for n in names)
    body = [f'{s:>5} ' + ('  (terminal)' if terminal is not None and terminal[s] else
                          ' '.join(f'{v:8.4f}' for v in row)) for s, row in enumerate(q)]
    return '\n'.join([header] + body)
