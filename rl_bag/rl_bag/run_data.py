"""A recorded run, loaded from the bag file alone (no ROS graph).

:func:`load_run` reads the bag once: the agent's ``episode_stats`` rows (one per finished
episode), the last ``q_table``, the env's ``description``, a bandit env's ``regret`` rows and
``arm_values`` (its arms' true values), and for every topic its count, time span and publisher
sequence numbers (:class:`rl_bag.topic_stats.TopicStats`). Messages are decoded by rclpy and the
contract's codec (:mod:`rl_bag.decode`), as the live topics are. :func:`pulls_per_arm` reads the
``action`` stream again, for bandit runs only.
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from rl_bag.decode import DecodeError, decode, decode_description
from rl_bag.reader import Bag, BagError
from rl_bag.run_info import PARAMETERS_RECORD
from rl_bag.topic_stats import TopicStats
from rl_msgs_py import codec, contract

EPISODE_STATS = contract.TOPIC_EPISODE_STATS
Q_TABLE, DESCRIPTION = contract.TOPIC_Q_TABLE, contract.TOPIC_DESCRIPTION
REWARD, ACTION = contract.TOPIC_REWARD, contract.TOPIC_ACTION
REGRET, ARM_VALUES = contract.TOPIC_REGRET, contract.TOPIC_ARM_VALUES
# Topics whose every message is kept for decoding once the run's namespace is known.
_KEPT = (EPISODE_STATS, Q_TABLE, DESCRIPTION, REGRET, ARM_VALUES)
_REGRET_COLUMNS = ('env_index', 'episode_id', 'step_id', 'expected_regret',
                   'cumulative_regret', 'optimal')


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
    # Bandit runs: every regret row (columns as in the contract, plus log_time), in file order.
    regret: dict[str, np.ndarray] | None = None
    # (log time, theta as env x arm) of every arm_values message.
    arm_values: list[tuple[int, np.ndarray]] = field(default_factory=list)
    # Messages that could not be decoded, one line per topic.
    notes: list[str] = field(default_factory=list)

    def topic(self, leaf: str) -> TopicStats | None:
        return self.topics.get(contract.qualified(self.namespace, leaf))

    @property
    def steps(self) -> int:
        return sum(int(e['length']) for e in self.episodes)


def leaf_of(topic: str) -> str:
    return topic.rsplit('/', 1)[-1]


def find_namespace(topics, wanted: str | None = None,
                   leaves: tuple[str, ...] = (EPISODE_STATS, REGRET)) -> str:
    """The namespace of the run in the bag (the one asked for, or the only one): where one of
    ``leaves`` is; by default the agent's ``episode_stats`` or a bandit env's ``regret`` (a
    bandit's one long episode may not have ended)."""
    found = sorted({t[:-len(leaf_of(t))].rstrip('/') or '/' for t in topics
                    if leaf_of(t) in leaves})
    named = leaves[0]
    if wanted is not None:
        wanted = '/' + wanted.strip('/') if wanted.strip('/') else '/'
        if wanted not in found:
            raise BagError(f'no {named} topic in namespace {wanted!r} '
                           f'(found: {", ".join(found) or "none"})')
        return wanted
    if not found:
        raise BagError(f'the bag has no {named} topic: nothing to analyse '
                       '(was the agent recorded?)' if leaves[0] == EPISODE_STATS else
                       f'the bag has no {named} topic (was the env recorded?)')
    if len(found) > 1:
        raise BagError(f'the bag holds several runs ({", ".join(found)}); pick one with '
                       '--namespace')
    return found[0]


def _scan(bag: Bag, path: str) -> tuple[dict[str, TopicStats], dict[str, list]]:
    topics: dict[str, TopicStats] = {}
    kept: dict[str, list] = {}
    try:
        for message in bag.messages():
            stats = topics.get(message.topic)
            if stats is None:
                stats = topics[message.topic] = TopicStats(message.topic)
            stats.add(message.log_time, message.sequence)
            if leaf_of(message.topic) in _KEPT:
                kept.setdefault(message.topic, []).append(message)
    except OSError as exc:
        raise BagError(f'{path}: {exc.strerror or exc}') from None
    for topic, stats in topics.items():
        channel = bag.channels.get(topic)
        stats.type = channel.schema.name if channel and channel.schema else ''
    if not bag.reports or not any(r.messages for r in bag.reports):
        note = bag.recovery_note()
        raise BagError(f'{path}: no messages could be read' + (f' ({note})' if note else ''))
    return topics, kept


class _Decoder:
    """Decodes the kept messages of one namespace; what fails is noted, not fatal."""

    def __init__(self, namespace: str, topics: dict[str, TopicStats], kept: dict[str, list]):
        self.namespace, self.topics, self.kept = namespace, topics, kept
        self.notes: list[str] = []

    def each(self, leaf: str, decoder):
        """(message, decoded) of every message on the namespace's ``leaf`` topic."""
        topic = contract.qualified(self.namespace, leaf)
        failed, first_error = 0, ''
        for message in self.kept.get(topic, ()):
            try:
                yield message, decoder(message.data, self.topics[topic].type)
            except DecodeError as exc:
                failed, first_error = failed + 1, first_error or str(exc)
        if failed:
            self.notes.append(f'{topic}: {failed} message(s) not decoded ({first_error})')


def _codec(function):
    return lambda data, type_name: decode(data, type_name, function)


def load_run(path: str, namespace: str | None = None) -> Run:
    bag = Bag(path)
    topics, kept = _scan(bag, path)
    ns = find_namespace(topics, namespace)
    decoder = _Decoder(ns, topics, kept)
    episodes = []
    for message, rows in decoder.each(EPISODE_STATS, _codec(codec.decode_episode_stats)):
        for row in rows:
            row['log_time'] = message.log_time
            episodes.append(row)
    if decoder.notes:
        raise BagError(f'{path}: unreadable episode statistics: {decoder.notes[0]}')
    q_tables = [q for _, q in decoder.each(Q_TABLE, _codec(codec.decode_q_table))]
    descriptions = [d for _, d in decoder.each(DESCRIPTION, decode_description)]
    batches = [(m.log_time, b) for m, b in decoder.each(REGRET, _codec(codec.decode_regret))]
    arm_values = [(m.log_time, theta) for m, theta in
                  decoder.each(ARM_VALUES, _codec(codec.decode_arm_values))]
    return Run(path=path, namespace=ns, episodes=episodes,
               q_table=q_tables[-1] if q_tables else None,
               description=descriptions[-1] if descriptions else {},
               topics=topics, recovery=bag.recovery_note(), complete=bag.complete,
               metadata=bag.metadata_records(), regret=_regret_columns(batches),
               arm_values=arm_values, notes=decoder.notes)


def _regret_columns(batches) -> dict[str, np.ndarray] | None:
    if not batches:
        return None
    columns = {name: np.concatenate([getattr(b, name) for _, b in batches])
               for name in _REGRET_COLUMNS}
    columns['log_time'] = np.concatenate(
        [np.full(len(b.env_index), t, dtype=np.int64) for t, b in batches])
    return columns


def pulls_per_arm(run: Run, arms: int) -> np.ndarray | None:
    """How often each env pulled each arm (env x arm), counted from the ``action`` stream;
    None when the bag has no action topic."""
    stats = run.topic(ACTION)
    if stats is None:
        return None
    counts: dict[int, np.ndarray] = {}
    for message in Bag(run.path).messages([stats.topic]):
        try:
            batch = decode(message.data, stats.type, codec.decode_action)
        except DecodeError:
            continue
        for env, action in zip(batch.env_index.tolist(), batch.action.tolist()):
            row = counts.setdefault(env, np.zeros(arms, dtype=np.int64))
            if 0 <= action < arms:
                row[action] += 1
    if not counts:
        return None
    table = np.zeros((max(counts) + 1, arms), dtype=np.int64)
    for env, row in counts.items():
        table[env] = row
    return table


def parameters(run: Run) -> dict[str, dict]:
    """Every node's parameters as the recorder harvested them, by node name."""
    return parameters_of(run.metadata)


def parameters_of(metadata: list[tuple[str, dict]]) -> dict[str, dict]:
    """:func:`parameters` from a bag's metadata records."""
    out = {}
    for name, data in metadata:
        if name == PARAMETERS_RECORD:
            try:
                out[data.get('node', '?')] = json.loads(data.get('parameters', '{}'))
            except ValueError:
                continue
    return out


def node_with(params: dict[str, dict], namespace: str, key: str,
              leaf: str) -> tuple[str, dict] | None:
    """(name, parameters) of the node of ``namespace`` that has parameter ``key``, the one
    named ``leaf`` first (``agent_node`` has ``algorithm``, ``env_node`` has ``env_id``)."""
    prefix = namespace.rstrip('/') + '/'
    candidates = [(n, p) for n, p in sorted(params.items()) if n.startswith(prefix) and key in p]
    named = [c for c in candidates if c[0].rsplit('/', 1)[-1] == leaf]
    chosen = named or candidates
    return chosen[0] if chosen else None
