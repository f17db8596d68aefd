"""One row per episode of a run, with the success rate recomputed beside the agent's own, and
the evaluation sample every tool takes (:func:`first_started`)."""
from __future__ import annotations

import math
from collections import Counter, deque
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


def per_env(episodes: int, envs: int) -> int:
    """Episodes each of ``envs`` envs runs for a sample of at least ``episodes``."""
    return -(-int(episodes) // max(int(envs), 1))


def fewest(rows: list[dict], envs) -> int:
    """The fewest episodes any of ``envs`` has among ``rows``."""
    counts = Counter(int(r['env_index']) for r in rows)
    return min((counts.get(int(e), 0) for e in envs), default=0)


def first_started(rows: list[dict], count: int, envs) -> list[dict] | None:
    """The first ``count`` episodes each of ``envs`` started (its lowest episode ids), env by
    env; None while an env has finished fewer. With a fixed policy these are independent
    draws of its episodes: which ones are taken does not depend on how long any of them
    lasts. (Taking the first to end across envs over-samples short episodes, the more so the
    more envs run side by side.)"""
    by_env: dict[int, list[dict]] = {int(e): [] for e in envs}
    for r in rows:
        taken = by_env.get(int(r['env_index']))
        if taken is not None:
            taken.append(r)
    sample = []
    for env in sorted(by_env):
        started = sorted(by_env[env], key=lambda r: r['episode_id'])
        if len(started) < count:
            return None
        sample += started[:count]
    return sample
