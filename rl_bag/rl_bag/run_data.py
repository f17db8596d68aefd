"""A recorded run, loaded from the bag file alone (no ROS graph).

:func:`load_run` reads the bag once (:func:`rl_bag.reader.scan`, the one pass every reader of a
run shares): the agent's ``episode_stats`` rows (one per finished
episode), the last ``q_table``, the env's ``description``, a bandit env's ``regret`` rows and
``arm_values`` (its arms' true values), and for every topic its count, time span and publisher
sequence numbers (:class:`rl_bag.reader.TopicStats`), and the env steps each ``reward``
stream carries (:class:`EnvSteps`). Messages are decoded by rclpy and the contract's codec
(:mod:`rl_runtime.serialized`), as the live topics are; the reward stream, read row by row, goes to
the codec's own decoder of the serialized bytes (the nodes' hot path), for speed.
:func:`pulls_per_arm` counts a bandit run's pulls from the ``action`` messages kept.
"""
from __future__ import annotations

import json
import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from rl_bag.metadata import PARAMETERS_RECORD, RUN_RECORD
from rl_bag.reader import BagError, BagScan, Message, TopicStats, leaf_of, scan
from rl_core.goals import goal_of, reached
from rl_msgs_py import codec, contract
from rl_runtime.serialized import DecodeError, decode, decode_description
from rl_runtime.stepping import Stepping


EPISODE_STATS = contract.TOPIC_EPISODE_STATS
Q_TABLE, DESCRIPTION = contract.TOPIC_Q_TABLE, contract.TOPIC_DESCRIPTION
REWARD, ACTION = contract.TOPIC_REWARD, contract.TOPIC_ACTION
REGRET, ARM_VALUES = contract.TOPIC_REGRET, contract.TOPIC_ARM_VALUES
ACTION_COUNTS = contract.TOPIC_ACTION_COUNTS
DIAGNOSTICS = contract.TOPIC_DIAGNOSTICS
# Topics whose every message is kept for decoding once the run's namespace is known (the
# actions for a bandit run's pulls per arm).
_KEPT = (EPISODE_STATS, Q_TABLE, DESCRIPTION, REGRET, ARM_VALUES, ACTION, ACTION_COUNTS,
         DIAGNOSTICS)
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
    # The env steps of the run's reward stream.
    env_steps: EnvSteps = field(default_factory=lambda: EnvSteps())
    # The action messages, as recorded.
    actions: list[Message] = field(default_factory=list)
    # The last action_counts (how often each Q-table entry was learned from; the agent sends
    # it with each q_table), None when the bag has none.
    action_counts: np.ndarray | None = None
    # The last diagnostics values of each agent's status in the bag (by status name): its own
    # counts, e.g. of the env steps of each mode (rl_runtime.stepping).
    agent_status: dict[str, dict] = field(default_factory=dict)

    def agent_stepping(self, mode: str) -> Stepping | None:
        """The agents' own count of their env steps in ``mode`` ('train' or 'eval') at their
        last diagnostics in the bag (several agents: side by side), None without any (or
        from agents that did not count them)."""
        counts = [Stepping.of(v, mode) for v in self.agent_status.values()]
        counts = [c for c in counts if c is not None]
        return Stepping.concurrent(counts) if counts else None

    def topic(self, leaf: str) -> TopicStats | None:
        return self.topics.get(contract.qualified(self.namespace, leaf))

    @property
    def steps(self) -> int:
        return sum(int(e['length']) for e in self.episodes)


class EnvSteps:
    """The env steps a reward stream carries: every row of a reward message is one env's step
    (a message holds the rows of all envs of a batch), each (env, episode, step) counted once
    (a republished row repeats a step already counted; a new run id starts anew)."""

    def __init__(self):
        self.steps = 0
        self.messages = 0
        self.first_time = self.last_time = 0
        self.first_steps = 0             # the steps of the first message, at the span's start
        self.failed, self.first_error = 0, ''
        self._last: dict[int, tuple[np.ndarray, np.ndarray]] = {}   # run id -> by env
        # (env, episode) -> whether it terminated, of every episode whose final row came (not
        # terminated: truncated). What tells an env's goal from its step limit.
        self.ends: dict[tuple[int, int], bool] = {}

    def add(self, log_time: int, data: bytes) -> None:
        try:
            batch = codec.decode_reward(data)
        except codec.ContractError as exc:
            self.failed, self.first_error = self.failed + 1, self.first_error or str(exc)
            return
        env, episode, step = batch.env_index, batch.episode_id, batch.step_id
        last_episode, last_step = self._last.get(batch.run_id, (np.zeros(0, np.int64),) * 2)
        if len(env) and env.max() >= len(last_episode):
            grow = int(env.max()) + 1 - len(last_episode)
            last_episode = np.r_[last_episode, np.full(grow, -1, np.int64)]
            last_step = np.r_[last_step, np.full(grow, -1, np.int64)]
        new = (episode > last_episode[env]) | ((episode == last_episode[env])
                                               & (step > last_step[env]))
        last_episode[env[new]], last_step[env[new]] = episode[new], step[new]
        self._last[batch.run_id] = (last_episode, last_step)
        for i in np.flatnonzero(new & (batch.terminated | batch.truncated)).tolist():
            self.ends[(int(env[i]), int(episode[i]))] = bool(batch.terminated[i])
        count = int(np.count_nonzero(new))
        if not self.messages:
            self.first_time, self.first_steps = log_time, count
        self.messages += 1
        self.steps += count
        self.last_time = max(self.last_time, log_time)

    @property
    def seconds(self) -> float:
        """From the first reward message to the last: the seconds of stepping."""
        return (self.last_time - self.first_time) / 1e9 if self.messages else 0.0

    @property
    def per_second(self) -> float | None:
        """Env steps per second of stepping: the steps logged after the first message over
        the seconds from the first message to the last (None below two messages)."""
        seconds = self.seconds
        return (self.steps - self.first_steps) / seconds if seconds > 0 else None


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


class _Decoder:
    """Decodes the kept messages of one namespace; what fails is noted, not fatal."""

    def __init__(self, namespace: str, bag: BagScan):
        self.namespace, self.bag = namespace, bag
        self.notes: list[str] = []

    def each(self, leaf: str, decoder):
        """(message, decoded) of every message on the namespace's ``leaf`` topic."""
        topic, type_name, messages = self.bag.of(self.namespace, leaf)
        failed, first_error = 0, ''
        for message in messages:
            try:
                yield message, decoder(message.data, type_name)
            except DecodeError as exc:
                failed, first_error = failed + 1, first_error or str(exc)
        if failed:
            self.notes.append(f'{topic}: {failed} message(s) not decoded ({first_error})')


def _codec(function):
    return lambda data, type_name: decode(data, type_name, function)


def load_run(path: str, namespace: str | None = None) -> Run:
    """The run in ``namespace`` (or the bag's only run), from one pass over the bag."""
    bag = scan(path, keep=_KEPT, folds={REWARD: EnvSteps})
    ns = find_namespace(bag.topics, namespace)
    decoder = _Decoder(ns, bag)
    episodes = []
    for message, rows in decoder.each(EPISODE_STATS, _codec(codec.decode_episode_stats)):
        for row in rows:
            row['log_time'] = message.log_time
            episodes.append(row)
    if decoder.notes:
        raise BagError(f'{path}: unreadable episode statistics: {decoder.notes[0]}')
    env_steps = bag.folds.get(contract.qualified(ns, REWARD)) or EnvSteps()
    if env_steps.failed:
        decoder.notes.append(f'{contract.qualified(ns, REWARD)}: {env_steps.failed} message(s) '
                             f'not decoded ({env_steps.first_error})')
    q_tables = [q for _, q in decoder.each(Q_TABLE, _codec(codec.decode_q_table))]
    counts = [c for _, c in decoder.each(ACTION_COUNTS, _codec(codec.decode_action_counts))]
    descriptions = [d for _, d in decoder.each(DESCRIPTION, decode_description)]
    from rl_runtime.run_launch import AGENT_STATUS   # (run_launch records bags: not at import)
    agent_status = {}
    for _, statuses in decoder.each(DIAGNOSTICS, _codec(codec.decode_diagnostics)):
        agent_status.update({name: values for name, values in statuses.items()
                             if name.endswith(AGENT_STATUS)})
    batches = [(m.log_time, b) for m, b in decoder.each(REGRET, _codec(codec.decode_regret))]
    arm_values = [(m.log_time, theta) for m, theta in
                  decoder.each(ARM_VALUES, _codec(codec.decode_arm_values))]
    return Run(path=path, namespace=ns, episodes=episodes,
               q_table=q_tables[-1] if q_tables else None,
               description=descriptions[-1] if descriptions else {},
               topics=bag.topics, recovery=bag.recovery, complete=bag.complete,
               metadata=bag.metadata, regret=_regret_columns(batches),
               arm_values=arm_values, notes=decoder.notes, env_steps=env_steps,
               actions=bag.of(ns, ACTION)[2], action_counts=counts[-1] if counts else None,
               agent_status=agent_status)


def _regret_columns(batches) -> dict[str, np.ndarray] | None:
    if not batches:
        return None
    columns = {name: np.concatenate([getattr(b, name) for _, b in batches])
               for name in _REGRET_COLUMNS}
    columns['log_time'] = np.concatenate(
        [np.full(len(b.env_index), t, dtype=np.int64) for t, b in batches])
    return columns


def pulls_per_arm(run: Run, arms: int, episodes=None) -> np.ndarray | None:
    """How often each env pulled each arm (env x arm), counted from the ``action`` stream,
    each (env, episode, step) once (a resent action is the same pull); only in ``episodes``
    ((env, episode) pairs) when given. None when the bag has no action topic."""
    stats = run.topic(ACTION)
    if stats is None:
        return None
    wanted = None if episodes is None else set(episodes)
    counts: dict[int, np.ndarray] = {}
    seen = set()
    for message in run.actions:
        try:
            batch = decode(message.data, stats.type, codec.decode_action)
        except DecodeError:
            continue
        for env, episode, step, action in zip(batch.env_index.tolist(),
                                              batch.episode_id.tolist(),
                                              batch.step_id.tolist(), batch.action.tolist()):
            if (wanted is not None and (env, episode) not in wanted) \
                    or (env, episode, step) in seen:
                continue
            seen.add((env, episode, step))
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


def recorder_parameters(run: Run) -> dict:
    """The recorder's own parameters, as it stored them in the run record ({} if none)."""
    info = next((d for n, d in run.metadata if n == RUN_RECORD), {})
    try:
        values = json.loads(info.get('recorder_parameters', '{}'))
    except ValueError:
        return {}
    return values if isinstance(values, dict) else {}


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


# ------------------------------------------------------------------------------------------------
# One row per episode of a run, with the success rate recomputed beside the agent's own, and
# the evaluation sample every tool takes (:func:`first_started`).

SUCCESS_WINDOW = 100


def episode_table(run: Run) -> list[dict]:
    """One row per episode, with our own running success rate (the env's goal: see
    :data:`rl_core.goals.GOALS`) beside the agent's."""
    goal = goal_of(str(run.description.get('env_id', '') or ''))
    ends = run.env_steps.ends
    window: dict[bool, deque] = {False: deque(maxlen=SUCCESS_WINDOW),
                                 True: deque(maxlen=SUCCESS_WINDOW)}
    start = min((e['log_time'] for e in run.episodes), default=0)
    rows = []
    for index, e in enumerate(run.episodes):
        evaluation = bool(e.get('evaluation', 0.0))
        env, episode = int(e.get('env_index', 0)), int(e.get('episode_id', index))
        success = reached(goal, float(e.get('return', 0.0)), ends.get((env, episode)))
        if success is not None:
            window[evaluation].append(success)
        rows.append({
            'index': index, 'env_index': env, 'episode_id': episode,
            'mode': 'eval' if evaluation else 'train',
            'return': float(e.get('return', 0.0)), 'length': int(e.get('length', 0)),
            'success': success,
            'success_rate': float(e.get('success_rate', float('nan'))),
            'running_success_rate': float(np.mean(window[evaluation])) if window[evaluation]
            else float('nan'),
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
    """Over every row given (None when there is none, or when a row's outcome is unknown)."""
    if not rows or any(r['success'] is None for r in rows):
        return None
    return SuccessRate(sum(r['success'] for r in rows), len(rows))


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


# ------------------------------------------------------------------------------------------------
# What kind of run a bag holds: which env (FrozenLake, a bandit, ...) and which agent.
#
# Told from the bag alone: the env's latched description (``env_id``), the agent node's
# ``algorithm`` parameter in the run metadata, and which topics were recorded (only a bandit env
# publishes ``regret`` and ``arm_values``).

FROZEN_LAKE, BANDIT, OTHER = 'frozenlake', 'bandit', 'other'
PLANNERS = ('value_iteration', 'policy_iteration')
ALGORITHM_NAMES = {'q_learning': 'Q-learning', 'q_network': 'Q-network',
                   'value_iteration': 'value iteration (planner)',
                   'policy_iteration': 'policy iteration (planner)'}


@dataclass(frozen=True)
class RunKind:
    env: str            # FROZEN_LAKE, BANDIT or OTHER
    env_id: str         # as the description names it ('' when the bag has none)
    algorithm: str      # the agent's algorithm parameter ('' when not recorded)

    @property
    def planner(self) -> bool:
        return self.algorithm in PLANNERS

    @property
    def label(self) -> str:
        env = self.env_id or {FROZEN_LAKE: 'FrozenLake', BANDIT: 'bandit'}.get(self.env,
                                                                               'unknown env')
        agent = ALGORITHM_NAMES.get(self.algorithm, self.algorithm) or \
            'agent algorithm not recorded'
        return f'{env}, {agent}'


def agent_algorithm(run: Run) -> str:
    """The ``algorithm`` parameter of the run's agent node ('' when not recorded)."""
    agent = node_with(parameters(run), run.namespace, 'algorithm', 'agent_node')
    return str(agent[1]['algorithm']) if agent else ''


def detect(run: Run) -> RunKind:
    env_id = str(run.description.get('env_id', '') or '')
    if env_id.startswith('Bandit') or run.topic(REGRET) or run.topic(ARM_VALUES):
        env = BANDIT
    elif env_id.startswith('FrozenLake'):
        env = FROZEN_LAKE
    else:
        env = OTHER
    return RunKind(env, env_id, agent_algorithm(run))
