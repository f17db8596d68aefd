"""A recorded run summed up: what ``ros2 bag analyze`` prints, and for a bandit run its regret
per episode beside the Lai-Robbins figure and its optimal pulls.

The env's ``regret`` topic carries, per pull, the truthful expected regret theta* - theta_a, its
running sum over the episode and whether the pulled arm was optimal. theta itself comes from the
latched ``arm_values`` topic (env x arm), sent at each episode start and, when the arms drift,
every ``contract.ARM_VALUES_EVERY`` pulls; a bag without it (older recordings) leaves theta
unknown, and then there is no Lai-Robbins figure.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rl_agent_node.bandits.bounds import lai_robbins
from rl_bag.metadata import RUN_RECORD
from rl_bag.reader import EVENT_TYPES, GAP_FACTOR, GAP_SECONDS
from rl_bag.run_data import (BANDIT, FROZEN_LAKE, REWARD, Run, SUCCESS_WINDOW, detect,
                             episode_table, fewest, first_started, parameters, pulls_per_arm,
                             recorder_parameters, success_rate)
from rl_core.goals import goal_of, no_goal_reason

SOLVED_WINDOW = 100   # Gymnasium's "solved": the mean return of the last 100 episodes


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


# ------------------------------------------------------------------------------------------------
# The bandit part of a run's summary: final regret beside Lai-Robbins, optimal and per-arm
# pulls, over the finished episodes. An episode still under way when the recording stopped (the
# next one a stopping demo had begun) is listed apart and counted nowhere, so a seeded run sums
# up the same however late it was stopped; only when no episode finished is the unfinished one
# what the summary is about (and it says so).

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


# ------------------------------------------------------------------------------------------------
# The numbers that sum a run up, and the text of ``summary.txt``, for every kind of run.
#
# An env with a goal (FrozenLake, CliffWalking, Taxi, ...: :data:`rl_core.goals.GOALS`): the
# headline is the success rate over the evaluation episodes with its standard error (a planner acts greedily in every episode, so all of its
# episodes count), over the first K each env started (:func:`rl_bag.run_data.first_started`):
# K is the launcher's when its recorder kept it (``eval_per_env``, as the demo samples), else
# the most every env of the run has finished. On FrozenLake the agent's own running rate over
# its last episodes follows as a second line (its rule, return > 0, is FrozenLake's goal).
# An env without a goal: n/a, and why, from the env's definition.
# Bandits: see :mod:`rl_bag.summary`. Then what every recording has: throughput (env steps,
# the rows of the reward messages, per second of stepping), silences, lost messages, git commit,
# seeds, messages per topic.

def _recording(run: Run) -> dict:
    reward = run.topic(REWARD)
    info = next((d for n, d in run.metadata if n == RUN_RECORD), {})
    params = parameters(run)
    silences = {s.topic: s.silences() for s in run.topics.values()
                if s.type not in EVENT_TYPES}
    return {
        'step_messages': run.env_steps.messages,
        'env_steps': run.env_steps.steps,
        'throughput_steps_per_s': run.env_steps.per_second,
        'stream_seconds': run.env_steps.seconds,
        # The agent's own counts (its last diagnostics in the bag), None without them.
        'agent_stepping': {mode: run.agent_stepping(mode) for mode in ('train', 'eval')},
        'gaps': sorted(((topic, t, g) for topic, (_, gaps) in silences.items()
                        for t, g in gaps), key=lambda x: x[1]),
        'largest_silence': max(((largest, topic) for topic, (largest, _) in silences.items()
                                if topic == (reward.topic if reward else None)),
                               default=(0.0, '')),
        'sequence_missing': {s.topic: s.sequence_missing for s in run.topics.values()
                             if s.sequence_ok and s.sequence_missing},
        'git_commit': info.get('git_commit', ''), 'git_dirty': info.get('git_dirty', ''),
        'seeds': {node: p['seed'] for node, p in params.items() if 'seed' in p},
        'topics': {t: s.count for t, s in sorted(run.topics.items())},
    }


def summary(run: Run, rows: list[dict] | None = None) -> dict:
    rows = episode_table(run) if rows is None else rows
    kind = detect(run)
    train = [r for r in rows if r['mode'] == 'train']
    evaluation = [r for r in rows if r['mode'] == 'eval']
    greedy = rows if kind.planner else evaluation
    envs = sorted({r['env_index'] for r in rows})
    asked = int(recorder_parameters(run).get('eval_per_env', 0) or 0)
    per_env = min(asked, fewest(greedy, envs)) if asked else fewest(greedy, envs)
    sample = first_started(greedy, per_env, envs) if per_env else []
    goal = goal_of(kind.env_id) if kind.env != BANDIT else None
    out = {
        'bag': run.path, 'namespace': run.namespace, 'complete': run.complete,
        'recovery': run.recovery, 'notes': list(run.notes),
        'kind': kind.label, 'kind_env': kind.env, 'planner': kind.planner,
        'episodes': len(rows), 'train_episodes': len(train), 'eval_episodes': len(evaluation),
        'steps': sum(r['length'] for r in rows),
        # The headline: the first per_env evaluation episodes (any, for a planner) of each env.
        'goal': goal, 'no_goal': '' if goal else no_goal_reason(kind.env_id),
        'success': success_rate(sample),
        'sample': {'per_env': per_env, 'envs': len(envs), 'asked': asked,
                   'greedy': len(greedy),
                   # episodes of the sample whose end is not in the bag's reward rows
                   'unknown': sum(r['success'] is None for r in sample) if goal else 0},
        'train_success': success_rate(train),
        'final_success_rate_train': train[-1]['success_rate'] if train else None,
        'final_success_rate_eval': evaluation[-1]['success_rate'] if evaluation else None,
        'mean_return': float(np.mean([r['return'] for r in rows])) if rows else None,
        'mean_length': float(np.mean([r['length'] for r in rows])) if rows else None,
        # Gymnasium's "solved": the spec's threshold, against the last 100 training returns.
        'reward_threshold': (run.description.get('env_spec') or {}).get('reward_threshold'),
        'last_train_returns': [r['return'] for r in train[-SOLVED_WINDOW:]],
        **_recording(run),
    }
    if kind.env == BANDIT:
        out['bandit'] = bandit_summary(run)
    return out


def _threshold_text(s: dict) -> list[str]:
    threshold, last = s['reward_threshold'], s['last_train_returns']
    if threshold is None:
        return []
    mean = f'{np.mean(last):.2f}' if last else 'n/a'
    verdict = '' if not last else (' (reached)' if np.mean(last) >= threshold else
                                   ' (not reached)')
    return [f'Reward threshold:     {threshold:g} (the env spec\'s); mean return of the last '
            f'{len(last)} training episodes {mean}{verdict}']


def _fmt(value, spec='.3f') -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    return format(value, spec) if isinstance(value, float) else str(value)


def _success_text(s: dict) -> list[str]:
    success, train, sample = s['success'], s['train_success'], s['sample']
    which = 'episodes (a planner acts greedily in every one)' if s['planner'] else \
        'evaluation episodes'
    if success is not None:
        if success.episodes == sample['greedy'] and not sample['asked']:
            which = f'all {success.episodes} {which}'
        else:
            which = f'{success.episodes} {which}, the first ' + (
                f'{sample["per_env"]} each of {sample["envs"]} envs started'
                if sample['envs'] > 1 else 'the env started')
            if sample['asked']:
                which += (' (the launcher\'s sample)' if sample['per_env'] == sample['asked']
                          else f' (the launcher sampled {sample["asked"]} per env; the bag '
                               'has fewer)')
        head = (f'{success.rate:.3f} ± {success.standard_error:.3f} over {which} '
                f'({success.successes} {s["goal"].reached}; ± one standard error)')
    elif sample['unknown']:
        head = (f'n/a: the bag has no final reward row of {sample["unknown"]} of the '
                f'{sample["per_env"] * sample["envs"]} {which} sampled (its "terminated" '
                'tells reaching the goal from the step limit)')
    elif sample['greedy']:
        head = (f'n/a: an env of the {sample["envs"]} finished none of the {sample["greedy"]} '
                f'{which} (the sample takes the first ones each env started)')
    else:
        head = 'no evaluation episodes in the bag'
    lines = [f'Run kind:             {s["kind"]}',
             f'Success rate:         {head}']
    if s['kind_env'] == FROZEN_LAKE:    # the agent's rule (return > 0) is FrozenLake's goal
        lines.append(f'Agent\'s running rate: train {_fmt(s["final_success_rate_train"])}, '
                     f'eval {_fmt(s["final_success_rate_eval"])} (its own figure at its last '
                     f'episode of each mode: the rate over its last {SUCCESS_WINDOW} episodes '
                     'since it last changed mode, of either mode)')
    if train is not None and not s['planner']:
        lines.append(f'Training success:     {train.rate:.3f} over all {train.episodes} '
                     'training episodes')
    return lines


def _agent_stepping_text(stepping: dict) -> list[str]:
    if stepping['train'] is None or stepping['eval'] is None:
        return []
    return [f'Agent\'s env steps:    training {stepping["train"].text()}; evaluation '
            f'{stepping["eval"].text()} (its own count of the actions it chose, at its last '
            'diagnostics in the bag)']


def _recording_text(s: dict) -> list[str]:
    lines = [
        f'Throughput:           {_fmt(s["throughput_steps_per_s"], ".1f")} env steps/s over '
        f'{s["stream_seconds"]:.1f} s of stepping (first to last reward message)',
        *_agent_stepping_text(s['agent_stepping']),
        f'Step stream silence:  longest {s["largest_silence"][0]:.3f} s between two messages '
        f'on {s["largest_silence"][1] or "-"}',
        'Recording gaps:       ' + (
            f'{len(s["gaps"])} (silences over {GAP_SECONDS:g} s and {GAP_FACTOR:g}x a '
            'topic\'s usual spacing)' if s['gaps'] else
            f'none (no silence over {GAP_SECONDS:g} s and {GAP_FACTOR:g}x a topic\'s usual '
            'spacing)'),
    ]
    lines += [f'  {topic}: {seconds:.2f} s after t={t / 1e9:.3f}'
              for topic, t, seconds in s['gaps'][:10]]
    missing = s['sequence_missing']
    lines.append('Lost messages:        ' + (', '.join(f'{t}: {n}' for t, n in missing.items())
                                             if missing else
                                             'none (publisher sequence numbers contiguous)'))
    lines.append(f'Git commit:           {s["git_commit"] or "unknown"}'
                 + (' (uncommitted changes)' if s['git_dirty'] == 'true' else ''))
    lines.append('Seeds:                ' + (', '.join(f'{n}={v}' for n, v in
                                                      sorted(s['seeds'].items())) or 'unknown'))
    lines.append('Messages per topic:')
    return lines + [f'  {t}: {n}' for t, n in s['topics'].items()]


def summary_text(s: dict) -> str:
    lines = [
        f'Bag:                  {s["bag"]}',
        f'Run namespace:        {s["namespace"]}',
        'File state:           ' + ('complete' if s['complete'] else
                                    'NOT closed properly (recovered what was on disk)'),
    ]
    if s['recovery']:
        lines += ['Recovery:             ' + line for line in s['recovery'].splitlines()]
    lines += ['Not decoded:          ' + note for note in s['notes']]
    if s['kind_env'] == BANDIT:
        lines += bandit_text(s)
    elif s['goal']:
        lines += _success_text(s)
    else:   # an env without a goal: its returns and lengths say how it went
        lines += [f'Run kind:             {s["kind"]}',
                  f'Success rate:         n/a: {s["no_goal"]}']
    lines += [
        f'Episodes:             {s["episodes"]} ({s["train_episodes"]} train, '
        f'{s["eval_episodes"]} eval)',
        f'Steps:                {s["steps"]} in finished episodes (their lengths); '
        f'{s["env_steps"]} env steps in {s["step_messages"]} reward messages',
        f'Mean return/length:   {_fmt(s["mean_return"])} / {_fmt(s["mean_length"], ".2f")}',
        *_threshold_text(s),
    ]
    return '\n'.join(lines + _recording_text(s)) + '\n'
