"""One row per episode of a run, with the success rate recomputed beside the agent's own."""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from rl_bag.run_data import Run

SUCCESS_WINDOW = 100


def episode_table(run: Run) -> list[dict]:
    """One row per episode, with our own running success rate beside the agent's."""
    window: dict[bool, deque] = {False: deque(maxlen=SUCCESS_WINDOW),
                                 True: deque(maxlen=SUCCESS_WINDOW)}
    start = min((e['log_time'] for e in run.episodes), default=0)
    rows = []
    for index, e in enumerate(run.episodes):
        evaluation = bool(e.get('evaluation', 0.0))
        success = float(e.get('return', 0.0)) > 0.0
        window[evaluation].append(success)
        rows.append({
            'index': index, 'env_index': int(e.get('env_index', 0)),
            'episode_id': int(e.get('episode_id', index)),
            'mode': 'eval' if evaluation else 'train',
            'return': float(e.get('return', 0.0)), 'length': int(e.get('length', 0)),
            'success': int(success),
            'success_rate': float(e.get('success_rate', float('nan'))),
            'running_success_rate': float(np.mean(window[evaluation])),
            'epsilon': float(e.get('epsilon', float('nan'))),
            'time_s': round((e['log_time'] - start) / 1e9, 6),
        })
    return rows


@dataclass(frozen=True)
class SuccessRate:
    """The fraction of episodes that reached the goal, with its binomial standard error."""
    successes: int
    episodes: int

    @property
    def rate(self) -> float:
        return self.successes / self.episodes

    @property
    def standard_error(self) -> float:
        return math.sqrt(self.rate * (1.0 - self.rate) / self.episodes)


def success_rate(rows: list[dict]) -> SuccessRate | None:
    """Over every row given (None when there is none)."""
    return SuccessRate(sum(r['success'] for r in rows), len(rows)) if rows else None
