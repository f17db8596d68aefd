"""The bandit part of a run's summary: final regret beside Lai-Robbins, optimal and per-arm
pulls, over the finished episodes. An episode still under way when the recording stopped (the
next one a stopping demo had begun) is listed apart and counted nowhere, so a seeded run sums
up the same however late it was stopped; only when no episode finished is the unfinished one
what the summary is about (and it says so)."""
from __future__ import annotations

import numpy as np

from rl_bag.bandit_stats import (BanditEpisode, bandit_episodes, bandit_setting, episode_rows,
                                 sorted_regret)
from rl_bag.run_data import Run, pulls_per_arm

# Pulls per arm listed per env in the text (the most pulled first).
ARMS_LISTED = 5
# Episodes listed one by one (beyond: the first few and the last two).
EPISODES_LISTED = 6


def bandit_summary(run: Run) -> dict:
    """``episodes``: the counted ones (the finished, or if none finished the unfinished),
    ``rows`` their regret rows; ``apart``: unfinished episodes beside finished ones."""
    setting = bandit_setting(run)
    every = bandit_episodes(run)
    finished = [e for e in every if e.finished]
    episodes = finished or every
    rows = episode_rows(sorted_regret(run), episodes)
    optimal = rows['optimal'] if rows is not None else np.zeros(0, dtype=bool)
    last = optimal[-max(1, len(optimal) // 10):] if len(optimal) else optimal
    pairs = [(e.env_index, e.episode_id) for e in episodes]
    return {'setting': setting, 'episodes': episodes, 'rows': rows,
            'finished': bool(finished), 'apart': [e for e in every if not e.finished]
            if finished else [],
            'pulls_per_arm': pulls_per_arm(run, setting['arms'], pairs)
            if setting['arms'] else None,
            'optimal_overall': float(optimal.mean()) if len(optimal) else None,
            'optimal_last': float(last.mean()) if len(last) else None, 'last_pulls': len(last)}


def _theta_text(episodes: list[BanditEpisode]) -> str:
    known = [e for e in episodes if e.theta is not None]
    if not known:
        return ('unknown: the bag has no arm_values topic (recorded before the env node sent '
                'it), so no Lai-Robbins figure')
    theta = known[-1].theta
    return (f'{" ".join(f"{v:.3g}" for v in theta)} (from arm_values; best arm '
            f'{int(np.argmax(theta))})')


def _episode_line(e: BanditEpisode, lead: str, horizon) -> str:
    mode = f', {e.mode}' if e.mode else ''
    running = '' if e.finished else f', unfinished: horizon {horizon}'
    bound = '' if e.bound is None else f'; Lai-Robbins figure {e.bound:.2f}'
    return (f'{lead}{e.regret:.2f} after {e.pulls} pulls (env {e.env_index}, episode '
            f'{e.episode_id}{mode}{running}){bound}')


def _regret_text(episodes: list[BanditEpisode], drift: float, horizon) -> list[str]:
    if not episodes:
        return ['Final regret:         n/a (the bag has no regret rows)']
    note = ['Lai-Robbins:          the asymptotic lower bound for theta at the episode\'s pulls '
            '(at finite T a strategy may sit below it)'] \
        if any(e.bound is not None for e in episodes) else []
    if drift > 0 and note:
        note[0] += '; the arms drift: theta at the episode start, indicative only'
    if len(episodes) == 1:
        return [_episode_line(episodes[0], 'Final regret:         ', horizon)] + note
    finished = np.array([e.regret for e in episodes if e.finished])
    if len(finished) > 1:
        se = finished.std(ddof=1) / np.sqrt(len(finished))
        head = (f'mean {finished.mean():.2f} ± {se:.2f} over {len(finished)} finished '
                'episodes (± one standard error); per episode:')
    else:
        head = 'per episode:'
    lines = [f'Final regret:         {head}']
    shown = episodes if len(episodes) <= EPISODES_LISTED else \
        episodes[:EPISODES_LISTED - 2] + [None] + episodes[-2:]
    for e in shown:
        lines.append(f'  ... {len(episodes) - EPISODES_LISTED + 2} more' if e is None
                     else _episode_line(e, '  ', horizon))
    return lines + note


def _pulls_text(table, episodes) -> list[str]:
    if table is None:
        return ['Pulls per arm:        n/a (the bag has no action topic)']
    best = {e.env_index: int(np.argmax(e.theta)) for e in episodes if e.theta is not None}
    lines = []
    for env, row in enumerate(table):
        if not row.sum():
            continue
        order = np.argsort(-row, kind='stable')[:ARMS_LISTED]
        listed = ', '.join(f'arm {a}: {row[a]}' + (' (best)' if best.get(env) == a else '')
                           for a in order)
        rest = row.sum() - row[order].sum()
        lines.append(f'env {env}: {listed}' + (f', others {rest}' if rest else ''))
    return ['Pulls per arm:        ' + (lines[0] if lines else 'none')] + \
        ['                      ' + line for line in lines[1:]]


def bandit_text(s: dict) -> list[str]:
    b = s['bandit']
    setting, episodes = b['setting'], b['episodes']
    envs = len({e.env_index for e in episodes})
    pulls = sum(e.pulls for e in episodes)
    arms = (f'{setting["arms"]} arms, {setting["distribution"]} rewards, horizon '
            f'{setting["horizon"]}, ' + (f'drift {setting["drift"]:g}' if setting['drift']
                                         else 'stationary arms'))
    which = 'finished' if b['finished'] else 'unfinished'
    lines = [f'Run kind:             {s["kind"]} ({arms})',
             f'Pulls:                {pulls} in {len(episodes)} {which} episode(s) of {envs} '
             'env(s)' + ('' if b['finished'] or not episodes else ' (none finished)')]
    lines += [_episode_line(e, 'Not counted:          regret ', setting['horizon'])
              for e in b['apart']]
    lines += _regret_text(episodes, setting['drift'], setting['horizon'])
    lines.append(f'theta:                {_theta_text(episodes)}')
    if b['optimal_overall'] is not None:
        lines.append(f'Optimal pulls:        {100 * b["optimal_overall"]:.1f}% of the pulls of '
                     f'the {which} episodes, {100 * b["optimal_last"]:.1f}% of the last '
                     f'{b["last_pulls"]}')
    return lines + _pulls_text(b['pulls_per_arm'], episodes)
