"""The numbers that sum a run up, and the text of ``summary.txt``, for every kind of run.

FrozenLake (and any episodic run): the headline is the success rate over the evaluation
episodes with its standard error (a planner acts greedily in every episode, so all of its
episodes count), over the first K each env started (:func:`rl_bag.episodes.first_started`):
K is the launcher's when its recorder kept it (``eval_per_env``, as the demo samples), else
the most every env of the run has finished. The agent's own running rate over its last
episodes follows as a second line.
Bandits: see :mod:`rl_bag.bandit_summary`. Then what every recording has: throughput (env steps,
the rows of the reward messages, per second of stepping), silences, lost messages, git commit,
seeds, messages per topic.
"""
from __future__ import annotations

import math

import numpy as np

from rl_bag.bandit_summary import bandit_summary, bandit_text
from rl_bag.episodes import (SUCCESS_WINDOW, episode_table, fewest, first_started,
                             success_rate)
from rl_bag.run_data import REWARD, Run, parameters, recorder_parameters
from rl_bag.run_info import RUN_RECORD
from rl_bag.run_kind import BANDIT, FROZEN_LAKE, detect
from rl_bag.topic_stats import GAP_FACTOR, GAP_SECONDS


def _recording(run: Run) -> dict:
    reward = run.topic(REWARD)
    info = next((d for n, d in run.metadata if n == RUN_RECORD), {})
    params = parameters(run)
    silences = {s.topic: s.silences() for s in run.topics.values()}
    return {
        'step_messages': run.env_steps.messages,
        'env_steps': run.env_steps.steps,
        'throughput_steps_per_s': run.env_steps.per_second,
        'stream_seconds': run.env_steps.seconds,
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
    out = {
        'bag': run.path, 'namespace': run.namespace, 'complete': run.complete,
        'recovery': run.recovery, 'notes': list(run.notes),
        'kind': kind.label, 'kind_env': kind.env, 'planner': kind.planner,
        'episodes': len(rows), 'train_episodes': len(train), 'eval_episodes': len(evaluation),
        'steps': sum(r['length'] for r in rows),
        # The headline: the first per_env evaluation episodes (any, for a planner) of each env.
        'success': success_rate(first_started(greedy, per_env, envs) if per_env else []),
        'sample': {'per_env': per_env, 'envs': len(envs), 'asked': asked,
                   'greedy': len(greedy)},
        'train_success': success_rate(train),
        'final_success_rate_train': train[-1]['success_rate'] if train else None,
        'final_success_rate_eval': evaluation[-1]['success_rate'] if evaluation else None,
        'mean_return': float(np.mean([r['return'] for r in rows])) if rows else None,
        'mean_length': float(np.mean([r['length'] for r in rows])) if rows else None,
        **_recording(run),
    }
    if kind.env == BANDIT:
        out['bandit'] = bandit_summary(run)
    return out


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
                f'({success.successes} reached the goal; ± one standard error)')
    elif sample['greedy']:
        head = (f'n/a: an env of the {sample["envs"]} finished none of the {sample["greedy"]} '
                f'{which} (the sample takes the first ones each env started)')
    else:
        head = 'no evaluation episodes in the bag'
    lines = [f'Run kind:             {s["kind"]}',
             f'Success rate:         {head}',
             f'Agent\'s running rate: train {_fmt(s["final_success_rate_train"])}, eval '
             f'{_fmt(s["final_success_rate_eval"])} (its own figure at its last episode of '
             f'each mode: the rate over its last {SUCCESS_WINDOW} episodes since it last '
             'changed mode, of either mode)']
    if train is not None and not s['planner']:
        lines.append(f'Training success:     {train.rate:.3f} over all {train.episodes} '
                     'training episodes')
    return lines


def _recording_text(s: dict) -> list[str]:
    lines = [
        f'Throughput:           {_fmt(s["throughput_steps_per_s"], ".1f")} env steps/s over '
        f'{s["stream_seconds"]:.1f} s of stepping (first to last reward message)',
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
    elif s['kind_env'] == FROZEN_LAKE:
        lines += _success_text(s)
    else:   # an env without a goal state: its returns and lengths say how it went
        lines += [f'Run kind:             {s["kind"]}',
                  'Success rate:         n/a: the env has no goal state we know (see the '
                  'returns and lengths)']
    lines += [
        f'Episodes:             {s["episodes"]} ({s["train_episodes"]} train, '
        f'{s["eval_episodes"]} eval)',
        f'Steps:                {s["steps"]} in finished episodes (their lengths); '
        f'{s["env_steps"]} env steps in {s["step_messages"]} reward messages',
        f'Mean return/length:   {_fmt(s["mean_return"])} / {_fmt(s["mean_length"], ".2f")}',
    ]
    return '\n'.join(lines + _recording_text(s)) + '\n'
