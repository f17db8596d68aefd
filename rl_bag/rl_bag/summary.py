"""The numbers that sum a run up, and the text of ``summary.txt``."""
from __future__ import annotations

import math

import numpy as np

from rl_bag.episodes import episode_table
from rl_bag.run_data import REWARD, Run, parameters
from rl_bag.run_info import RUN_RECORD
from rl_bag.topic_stats import GAP_FACTOR, GAP_SECONDS


def summary(run: Run, rows: list[dict] | None = None) -> dict:
    rows = episode_table(run) if rows is None else rows
    train = [r for r in rows if r['mode'] == 'train']
    evaluation = [r for r in rows if r['mode'] == 'eval']
    reward = run.topic(REWARD)
    steps = sum(r['length'] for r in rows)
    step_messages = reward.count if reward else 0
    span = reward.span if reward else 0.0
    info = next((d for n, d in run.metadata if n == RUN_RECORD), {})
    params = parameters(run)
    silences = {s.topic: s.silences() for s in run.topics.values()}
    return {
        'bag': run.path, 'namespace': run.namespace, 'complete': run.complete,
        'recovery': run.recovery,
        'episodes': len(rows), 'train_episodes': len(train), 'eval_episodes': len(evaluation),
        'steps': steps, 'step_messages': step_messages,
        'final_success_rate_train': train[-1]['success_rate'] if train else None,
        'final_success_rate_eval': evaluation[-1]['success_rate'] if evaluation else None,
        'last_100_success_train': (float(np.mean([r['success'] for r in train[-100:]]))
                                   if train else None),
        'last_100_success_eval': (float(np.mean([r['success'] for r in evaluation[-100:]]))
                                  if evaluation else None),
        'mean_return': float(np.mean([r['return'] for r in rows])) if rows else None,
        'mean_length': float(np.mean([r['length'] for r in rows])) if rows else None,
        'throughput_steps_per_s': step_messages / span if span > 0 else None,
        'stream_seconds': span,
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


def _fmt(value, spec='.3f') -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return 'n/a'
    return format(value, spec) if isinstance(value, float) else str(value)


def summary_text(s: dict) -> str:
    lines = [
        f'Bag:                  {s["bag"]}',
        f'Run namespace:        {s["namespace"]}',
        'File state:           ' + ('complete' if s['complete'] else
                                    'NOT closed properly (recovered what was on disk)'),
    ]
    if s['recovery']:
        lines += ['Recovery:             ' + line for line in s['recovery'].splitlines()]
    lines += [
        f'Episodes:             {s["episodes"]} ({s["train_episodes"]} train, '
        f'{s["eval_episodes"]} eval)',
        f'Steps:                {s["steps"]} (from episode lengths; {s["step_messages"]} '
        'reward messages)',
        f'Final success rate:   train {_fmt(s["final_success_rate_train"])}, eval '
        f'{_fmt(s["final_success_rate_eval"])} (agent\'s running rate)',
        f'Last 100 episodes:    train {_fmt(s["last_100_success_train"])}, eval '
        f'{_fmt(s["last_100_success_eval"])} success',
        f'Mean return/length:   {_fmt(s["mean_return"])} / {_fmt(s["mean_length"], ".2f")}',
        f'Throughput:           {_fmt(s["throughput_steps_per_s"], ".1f")} steps/s over '
        f'{s["stream_seconds"]:.1f} s of stepping',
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
    lines += [f'  {t}: {n}' for t, n in s['topics'].items()]
    return '\n'.join(lines) + '\n'
