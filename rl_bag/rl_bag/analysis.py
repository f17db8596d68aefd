"""What a recorded run shows, computed from the bag file alone (no ROS graph). Pure: no rclpy.

:func:`load_run` scans a bag once: the agent's ``episode_stats`` rows (one per finished
episode), the last ``q_table``, the env's ``description`` (map, action names), the step stream
(``reward``) for throughput, and for every topic its count, time span, largest silence and
publisher sequence gaps. :func:`write_report` turns that into ``learning_curve.png``,
``q_table.png``, ``episodes.csv`` and ``summary.txt``. Field names come from the messages' own
layout labels, so nothing here depends on the node code.
"""
from __future__ import annotations

import csv
import json
import math
import os
from array import array
from collections import deque
from dataclasses import dataclass, field

import numpy as np

from rl_bag.decode import DecodeError, decode, decode_description
from rl_bag.reader import Bag, BagError
from rl_bag.run_info import PARAMETERS_RECORD, RUN_RECORD
from rl_msgs_py import codec

EPISODE_STATS, Q_TABLE, DESCRIPTION, REWARD = 'episode_stats', 'q_table', 'description', 'reward'
# A silence on a topic is a recording gap when longer than both of these.
GAP_SECONDS = 1.0
GAP_FACTOR = 20.0
SUCCESS_WINDOW = 100


@dataclass
class TopicStats:
    topic: str
    type: str = ''
    times: array = field(default_factory=lambda: array('q'))
    sequence_missing: int = 0
    sequence_ok: bool = True                     # False once sequences interleave
    _last_sequence: int = 0

    def add(self, log_time: int, sequence: int) -> None:
        self.times.append(log_time)
        if sequence and self.sequence_ok:
            if self._last_sequence and sequence <= self._last_sequence:
                self.sequence_ok = False     # several publishers: their numbers interleave
                self.sequence_missing = 0
            elif self._last_sequence:
                self.sequence_missing += sequence - self._last_sequence - 1
            self._last_sequence = sequence

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def span(self) -> float:
        return (max(self.times) - min(self.times)) / 1e9 if self.times else 0.0

    def silences(self) -> tuple[float, list[tuple[int, float]]]:
        """The largest silence (s) and the gaps: silences longer than GAP_SECONDS and than
        GAP_FACTOR times the topic's usual (median) spacing, as (log time, seconds)."""
        if len(self.times) < 3:
            return 0.0, []
        t = np.sort(np.frombuffer(self.times, dtype=np.int64))
        d = np.diff(t)
        limit = max(GAP_SECONDS * 1e9, GAP_FACTOR * float(np.median(d)))
        where = np.flatnonzero(d > limit)
        return float(d.max()) / 1e9, [(int(t[i]), float(d[i]) / 1e9) for i in where]


@dataclass
class Run:
    path: str
    namespace: str
    episodes: list[dict]
    q_table: np.ndarray | None
    description: dict
    topics: dict[str, TopicStats]
    recovery: str
    complete: bool
    metadata: list[tuple[str, dict]]

    def topic(self, leaf: str) -> TopicStats | None:
        return self.topics.get(_join(self.namespace, leaf))

    @property
    def steps(self) -> int:
        return sum(int(e['length']) for e in self.episodes)


def _join(namespace: str, leaf: str) -> str:
    return namespace.rstrip('/') + '/' + leaf


def find_namespace(topics, wanted: str | None = None) -> str:
    """The namespace whose ``episode_stats`` is in the bag (the one asked for, or the only
    one)."""
    found = sorted(t[:-len(EPISODE_STATS)].rstrip('/') or '/'
                   for t in topics if t.rsplit('/', 1)[-1] == EPISODE_STATS)
    if wanted is not None:
        wanted = '/' + wanted.strip('/') if wanted.strip('/') else '/'
        if wanted not in found:
            raise BagError(f'no {EPISODE_STATS} topic in namespace {wanted!r} '
                           f'(found: {", ".join(found) or "none"})')
        return wanted
    if not found:
        raise BagError(f'the bag has no {EPISODE_STATS} topic: nothing to analyse '
                       '(was the agent recorded?)')
    if len(found) > 1:
        raise BagError(f'the bag holds several runs ({", ".join(found)}); pick one with '
                       '--namespace')
    return found[0]


def load_run(path: str, namespace: str | None = None) -> Run:
    bag = Bag(path)
    topics: dict[str, TopicStats] = {}
    stats_rows, q_message, description_message = [], None, None
    ns = namespace
    try:
        for message in bag.messages():
            stats = topics.get(message.topic)
            if stats is None:
                stats = topics[message.topic] = TopicStats(message.topic)
            stats.add(message.log_time, message.sequence)
            leaf = message.topic.rsplit('/', 1)[-1]
            if leaf == EPISODE_STATS:
                stats_rows.append(message)
            elif leaf == Q_TABLE:
                q_message = message
            elif leaf == DESCRIPTION:
                description_message = message
    except OSError as exc:
        raise BagError(f'{path}: {exc.strerror or exc}') from None
    for topic, stats in topics.items():
        channel = bag.channels.get(topic)
        stats.type = channel.schema.name if channel and channel.schema else ''
    if not bag.reports or not any(r.messages for r in bag.reports):
        note = bag.recovery_note()
        raise BagError(f'{path}: no messages could be read' + (f' ({note})' if note else ''))
    ns = find_namespace(topics, ns)

    types = {t: s.type for t, s in topics.items()}
    episodes = []
    for message in stats_rows:
        if message.topic != _join(ns, EPISODE_STATS):
            continue
        try:
            rows = decode(message.data, types[message.topic], codec.decode_episode_stats)
        except DecodeError as exc:
            raise BagError(f'{path}: unreadable {message.topic} message: {exc}') from None
        for row in rows:
            row['log_time'] = message.log_time
            episodes.append(row)
    q_table = None
    if q_message and q_message.topic == _join(ns, Q_TABLE):
        try:
            q_table = decode(q_message.data, types[q_message.topic], codec.decode_q_table)
        except DecodeError:
            q_table = None
    description = {}
    if description_message and description_message.topic == _join(ns, DESCRIPTION):
        try:
            description = decode_description(description_message.data,
                                             types[description_message.topic])
        except DecodeError:
            description = {}
    return Run(path=path, namespace=ns, episodes=episodes, q_table=q_table,
               description=description, topics=topics, recovery=bag.recovery_note(),
               complete=bag.complete, metadata=bag.metadata_records())


# --- derived numbers -----------------------------------------------------------------------------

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


def parameters(run: Run) -> dict[str, dict]:
    out = {}
    for name, data in run.metadata:
        if name == PARAMETERS_RECORD:
            try:
                out[data.get('node', '?')] = json.loads(data.get('parameters', '{}'))
            except ValueError:
                continue
    return out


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


# --- files ---------------------------------------------------------------------------------------

def write_csv(rows: list[dict], path: str) -> None:
    columns = ['index', 'env_index', 'episode_id', 'mode', 'return', 'length', 'success',
               'success_rate', 'running_success_rate', 'epsilon', 'time_s']
    with open(path, 'w', newline='', encoding='utf-8') as f:
        writer = csv.DictWriter(f, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)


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


def write_report(run: Run, out_dir: str) -> dict[str, str]:
    """Writes the four outputs; returns {kind: path}."""
    os.makedirs(out_dir, exist_ok=True)
    rows = episode_table(run)
    stats = summary(run, rows)
    paths = {'csv': os.path.join(out_dir, 'episodes.csv'),
             'summary': os.path.join(out_dir, 'summary.txt'),
             'learning_curve': os.path.join(out_dir, 'learning_curve.png'),
             'q_table': os.path.join(out_dir, 'q_table.png')}
    write_csv(rows, paths['csv'])
    with open(paths['summary'], 'w', encoding='utf-8') as f:
        f.write(summary_text(stats))
    name = os.path.basename(os.path.normpath(run.path))
    env = run.description.get('env_id', '')
    plot_learning_curve(rows, paths['learning_curve'], f'{name}: {env} learning curve')
    if run.q_table is not None:
        plot_q_table(run.q_table, run.description, paths['q_table'],
                     f'{name}: Q-table and greedy policy')
    else:
        paths.pop('q_table')
    return paths
