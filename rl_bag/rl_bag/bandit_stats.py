"""What a bandit run shows: regret per episode beside the Lai-Robbins figure, optimal pulls.

The env's ``regret`` topic carries, per pull, the truthful expected regret theta* - theta_a, its
running sum over the episode and whether the pulled arm was optimal. theta itself comes from the
latched ``arm_values`` topic (env x arm), sent at each episode start and, when the arms drift,
every ``contract.ARM_VALUES_EVERY`` pulls; a bag without it (older recordings) leaves theta
unknown, and then there is no Lai-Robbins figure.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.bounds import lai_robbins
from rl_bag.run_data import Run


@dataclass(frozen=True)
class BanditEpisode:
    env_index: int
    episode_id: int
    pulls: int
    regret: float                 # the cumulative regret after its last pull
    optimal: float                # fraction of its pulls that took an optimal arm
    theta: np.ndarray | None      # the arms' values at its start (None: unknown)
    bound: float | None           # Lai-Robbins at `pulls` for that theta
    finished: bool                # all its horizon pulls are in the bag
    mode: str                     # 'train' or 'eval' as the agent's statistics say ('' unknown)


def bandit_setting(run: Run) -> dict:
    """arms, distribution, reward_std, horizon and drift from the env's description."""
    params = dict(run.description.get('parameters') or {})
    arms = params.get('arms') or (run.description.get('action_space') or {}).get('n')
    if not arms and run.arm_values:
        arms = run.arm_values[-1][1].shape[1]
    return {'arms': int(arms or 0), 'distribution': str(params.get('distribution', 'bernoulli')),
            'reward_std': float(params.get('reward_std', 1.0)),
            'horizon': params.get('horizon'), 'drift': float(params.get('drift', 0.0) or 0.0)}


def sorted_regret(run: Run) -> dict[str, np.ndarray] | None:
    """The regret rows ordered by env, episode and step, one row per step."""
    if run.regret is None:
        return None
    r = run.regret
    order = np.lexsort((r['step_id'], r['episode_id'], r['env_index']))
    keys = np.stack([r['env_index'][order], r['episode_id'][order], r['step_id'][order]])
    unique = np.ones(len(order), dtype=bool)
    unique[1:] = (np.diff(keys, axis=1) != 0).any(axis=0)   # a republished row counts once
    return {name: column[order][unique] for name, column in r.items()}


def theta_at(run: Run, env_index: int, log_time: int) -> np.ndarray | None:
    """The arms' values of one env as last sent at or before ``log_time`` (else the first
    sent after it: an episode's values may be logged just after its first pull)."""
    rows = [(t, theta[env_index]) for t, theta in run.arm_values if env_index < len(theta)]
    if not rows:
        return None
    before = [theta for t, theta in rows if t <= log_time]
    return before[-1] if before else rows[0][1]


def bandit_episodes(run: Run) -> list[BanditEpisode]:
    rows = sorted_regret(run)
    if rows is None or not len(rows['step_id']):
        return []
    setting = bandit_setting(run)
    modes = {(int(e['env_index']), int(e['episode_id'])): 'eval' if e['evaluation'] else 'train'
             for e in run.episodes}
    out = []
    keys = np.stack([rows['env_index'], rows['episode_id']], axis=1)
    starts = np.flatnonzero(np.r_[True, (np.diff(keys, axis=0) != 0).any(axis=1)])
    stops = np.r_[starts[1:], len(keys)]
    for start, stop in zip(starts, stops):
        env, episode = (int(v) for v in keys[start])
        theta = theta_at(run, env, int(rows['log_time'][start:stop].min()))
        pulls = int(stop - start)
        bound = None if theta is None else float(lai_robbins(
            theta, pulls, setting['distribution'], setting['reward_std']))
        last_of_env = stop == len(keys) or keys[stop][0] != env
        finished = (pulls >= setting['horizon'] if setting['horizon'] else not last_of_env) \
            or (env, episode) in modes
        out.append(BanditEpisode(env, episode, pulls, float(rows['cumulative_regret'][stop - 1]),
                                 float(rows['optimal'][start:stop].mean()), theta, bound,
                                 finished, modes.get((env, episode), '')))
    return out


def episode_rows(rows: dict[str, np.ndarray] | None,
                 episodes: list[BanditEpisode]) -> dict[str, np.ndarray] | None:
    """The rows (of :func:`sorted_regret`) of those episodes only, in the same order."""
    if rows is None:
        return None
    wanted = {(e.env_index, e.episode_id) for e in episodes}
    keep = np.array([(int(i), int(k)) in wanted for i, k in
                     zip(rows['env_index'], rows['episode_id'])], dtype=bool)
    return {name: column[keep] for name, column in rows.items()}


def rolling_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of each run of ``window`` values ending at each index (fewer at the start)."""
    values = np.asarray(values, dtype=np.float64)
    sums = np.cumsum(np.r_[0.0, values])
    index = np.arange(1, len(values) + 1)
    low = np.maximum(index - window, 0)
    return (sums[index] - sums[low]) / (index - low)


def optimal_window(pulls: int) -> int:
    """The window of the optimal-pull rate over time: a fiftieth of the pulls, at least 10."""
    return max(10, pulls // 50)
