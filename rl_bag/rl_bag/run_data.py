"""A recorded run, loaded from the bag file alone (no ROS graph) in one scan.

:func:`load_run` reads the agent's ``episode_stats`` rows (one per finished episode), the last
``q_table``, the env's ``description`` (map, action names), and for every topic its count, time
span and publisher sequence numbers (:class:`rl_bag.topic_stats.TopicStats`). Messages are
decoded by rclpy and the contract's codec (:mod:`rl_bag.decode`), as the live topics are.
"""
from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from rl_bag.decode import DecodeError, decode, decode_description
from rl_bag.reader import Bag, BagError
from rl_bag.run_info import PARAMETERS_RECORD
from rl_bag.topic_stats import TopicStats
from rl_msgs_py import codec

EPISODE_STATS, Q_TABLE, DESCRIPTION, REWARD = 'episode_stats', 'q_table', 'description', 'reward'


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


def parameters(run: Run) -> dict[str, dict]:
    out = {}
    for name, data in run.metadata:
        if name == PARAMETERS_RECORD:
            try:
                out[data.get('node', '?')] = json.loads(data.get('parameters', '{}'))
            except ValueError:
                continue
    return out
