"""The lock-step stream of a recorded run, by ids, and the transitions it is made of.

:func:`read_stream` reads a bag's ``state``, ``reward`` and ``action`` messages of one run
namespace (decoded by the contract's own ``rl_msgs_py.codec.decode_*`` from the recorded
bytes), keeps every row once under its key ``(run_id, env_index, episode_id, step_id)`` (the
first time it was recorded: the env republishes a state and its reward when an answer is late,
and the agent answers a republished state again, with the same action), and counts what came
again. :meth:`RecordedStream.transitions` pairs the rows into transitions as the agent did
(contract v2: rl_msgs_py/README.md):

    action (r, i, e, k) = a_k,  state (r, i, e, k) = s_k,
    reward (r, i, e, k+1) = r_{k+1}, terminated, truncated,  state (r, i, e, k+1) = s_{k+1}

all of the same env run ``r`` (the header's ``run_id``). Nothing here needs a ROS graph.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from rl_bag.decode import DecodeError, decode, decode_description
from rl_bag.reader import Bag, BagError
from rl_bag.run_data import EPISODE_STATS, find_namespace, leaf_of
from rl_bag.topic_stats import TopicStats
from rl_core.batches import Transitions
from rl_msgs_py import codec, contract, model_codec

STATE, REWARD, ACTION = contract.TOPIC_STATE, contract.TOPIC_REWARD, contract.TOPIC_ACTION
STREAM_TOPICS = (STATE, REWARD, ACTION)
# Besides the stream: what tells which run it is and what was learned.
_OTHER = (contract.TOPIC_DESCRIPTION, contract.TOPIC_MODEL, contract.TOPIC_Q_TABLE,
          EPISODE_STATS)
# The value columns of each stream topic's rows.
VALUE_FIELDS = {STATE: ('observation',), REWARD: ('reward', 'terminated', 'truncated'),
                ACTION: ('action',)}
# Episode modes from the agent's statistics (an episode without a statistics row: unknown).
TRAIN, EVAL, UNKNOWN = 0, 1, -1


@dataclass(frozen=True)
class Rows:
    """One stream topic's rows, each key once (as first recorded), in recorded order."""
    keys: np.ndarray         # (n, 4) int64: run_id, env_index, episode_id, step_id
    values: np.ndarray       # (n, m) float64: VALUE_FIELDS of the topic
    log_time: np.ndarray     # (n,) int64: when the row was first recorded
    message: np.ndarray      # (n,) int64: index of the message it came in (topic's order)
    position: np.ndarray     # (n,) int64: its row in that message
    messages: int            # messages decoded
    repeated: int            # rows recorded again with the same values (republished)
    conflicting: int         # rows recorded again with other values (two agents, a forgery)
    undecoded: int           # messages that broke the contract

    def __len__(self) -> int:
        return int(self.keys.shape[0])

    def of_run(self, run_id: int) -> 'Rows':
        keep = self.keys[:, 0] == run_id
        return replace(self, keys=self.keys[keep], values=self.values[keep],
                       log_time=self.log_time[keep], message=self.message[keep],
                       position=self.position[keep])


def _rows(batches: list, topic: str) -> Rows:
    """Rows of decoded batches [(log_time, batch)]; a key recorded again is kept once."""
    n_values = len(VALUE_FIELDS[topic])
    if not batches:
        empty = np.zeros(0, dtype=np.int64)
        return Rows(np.zeros((0, 4), np.int64), np.zeros((0, n_values)), empty, empty, empty,
                    0, 0, 0, 0)
    counts = np.array([len(b.env_index) for _, b in batches], dtype=np.int64)

    def column(name):
        return np.concatenate([getattr(b, name) for _, b in batches])
    keys = np.stack([np.repeat([b.run_id for _, b in batches], counts), column('env_index'),
                     column('episode_id'), column('step_id')], axis=1).astype(np.int64)
    if topic == STATE:
        values = np.concatenate([b.observation[:, :1] for _, b in batches])
    else:
        values = np.stack([column(f) for f in VALUE_FIELDS[topic]], axis=1)
    values = values.astype(np.float64)
    times = np.repeat([t for t, _ in batches], counts)
    messages = np.repeat(np.arange(len(batches), dtype=np.int64), counts)
    positions = np.arange(keys.shape[0]) - np.repeat(np.cumsum(counts) - counts, counts)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    again = np.ones(keys.shape[0], dtype=bool)
    again[first] = False
    differs = again & np.any(values != values[first[inverse]], axis=1)
    keep = np.sort(first)
    return Rows(keys[keep], values[keep], times[keep], messages[keep], positions[keep],
                len(batches), int(again.sum() - differs.sum()), int(differs.sum()), 0)


@dataclass
class RecordedStream:
    """A run's stream as recorded: rows by ids, the env's description, its episodes' modes."""
    path: str
    namespace: str
    description: dict
    run_ids: list[int]                   # the env runs of the bag's descriptions, in order
    state: Rows
    reward: Rows
    action: Rows
    modes: dict[tuple[int, int], int]    # (env_index, episode_id) -> TRAIN or EVAL
    q_table: np.ndarray | None = None    # the agent's last snapshot
    model: object = None                 # the env's exact model (TabularModel) if published
    metadata: list = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    # Messages the recording lacks, by topic (gaps in the publisher's sequence numbers; a
    # topic with several publishers is not counted).
    lost: dict[str, int] = field(default_factory=dict)

    def topic_rows(self, topic: str) -> Rows:
        return {STATE: self.state, REWARD: self.reward, ACTION: self.action}[topic]

    @property
    def n_states(self) -> int | None:
        space = self.description.get('observation_space') or {}
        return int(space['n']) if space.get('type') == 'Discrete' else None

    @property
    def n_actions(self) -> int | None:
        space = self.description.get('action_space') or {}
        return int(space['n']) if space.get('type') == 'Discrete' else None

    def transitions(self) -> 'Replay':
        return pair_transitions(self)


def _check_contract(description: dict, path: str) -> None:
    version = description.get('contract_version')
    if version not in contract.READABLE_VERSIONS:
        raise BagError(
            f'{path}: recorded under contract version {version} (its stream messages are laid '
            f'out differently); this build reads versions {contract.READABLE_VERSIONS_TEXT}: record '
            f'the run again')


def read_stream(path: str, namespace: str | None = None,
                any_contract: bool = False) -> RecordedStream:
    """The stream of the run in ``namespace`` (or the bag's only run with a ``state`` topic).
    A bag of another contract version is refused, or with ``any_contract`` read as far as its
    messages fit this contract (what does not is counted in ``notes``)."""
    bag = Bag(path)
    kept: dict[str, list] = {}
    try:
        for message in bag.messages():
            if leaf_of(message.topic) in STREAM_TOPICS + _OTHER:
                kept.setdefault(message.topic, []).append(message)
    except OSError as exc:
        raise BagError(f'{path}: {exc.strerror or exc}') from None
    ns = find_namespace(kept, namespace, leaves=(STATE,))
    types = {t: (c.schema.name if c.schema else '') for t, c in bag.channels.items()}

    def messages(leaf):
        topic = contract.qualified(ns, leaf)
        return topic, types.get(topic, ''), kept.get(topic, [])

    topic, type_name, items = messages(contract.TOPIC_DESCRIPTION)
    descriptions = []
    for m in items:
        try:
            descriptions.append(decode_description(m.data, type_name or 'std_msgs/msg/String'))
        except DecodeError:
            continue
    if not descriptions:
        raise BagError(f'{path}: no env description on {topic}: which run the stream belongs '
                       f'to and its spaces are unknown')
    if not any_contract:
        _check_contract(descriptions[-1], path)
    run_ids = []
    for d in descriptions:
        if 'run_id' in d and int(d['run_id']) not in run_ids:
            run_ids.append(int(d['run_id']))
    size = int(descriptions[-1].get('observation_size', 1))
    decoders = {STATE: lambda data: codec.decode_state(data, size),
                REWARD: codec.decode_reward, ACTION: codec.decode_action}
    rows, notes, lost = {}, [], {}
    for leaf in STREAM_TOPICS:
        topic, _, items = messages(leaf)
        batches, undecoded, first_error = [], 0, ''
        sequences = TopicStats(topic)
        for m in items:
            sequences.add(m.log_time, m.sequence)
            try:
                batches.append((m.log_time, decoders[leaf](m.data)))
            except codec.ContractError as exc:
                undecoded, first_error = undecoded + 1, first_error or str(exc)
        rows[leaf] = _rows(batches, leaf)
        if sequences.sequence_ok and sequences.sequence_missing:
            lost[leaf] = sequences.sequence_missing
        if undecoded:
            rows[leaf] = replace(rows[leaf], undecoded=undecoded)
            notes.append(f'{topic}: {undecoded} message(s) not decoded ({first_error})')
    modes = {}
    topic, type_name, items = messages(EPISODE_STATS)
    for m in items:
        try:
            for row in decode(m.data, type_name, codec.decode_episode_stats):
                modes[(row['env_index'], row['episode_id'])] = EVAL if row['evaluation'] \
                    else TRAIN
        except DecodeError:
            continue

    def last_decoded(leaf: str, decoder):
        """The topic's last message that decodes (None: none does)."""
        _, type_name, items = messages(leaf)
        for m in reversed(items):
            try:
                return decode(m.data, type_name, decoder)
            except DecodeError:
                continue
        return None

    q_table = last_decoded(contract.TOPIC_Q_TABLE, codec.decode_q_table)
    model = last_decoded(contract.TOPIC_MODEL, model_codec.decode_model)
    return RecordedStream(path, ns, descriptions[-1], run_ids, rows[STATE], rows[REWARD],
                          rows[ACTION], modes, q_table, model, bag.metadata_records(), notes,
                          lost)


@dataclass(frozen=True)
class Replay:
    """The transitions of a recorded stream in the order the agent learned them: by the
    ``state`` message that brought each next state (one learning batch per message), then by
    row. ``groups`` numbers those batches (ascending)."""
    transitions: Transitions
    groups: np.ndarray        # (n,) int64
    episodes: np.ndarray      # (n,) int64 episode ids
    modes: np.ndarray         # (n,) TRAIN, EVAL or UNKNOWN (the episode has no statistics row)
    actions: int              # action rows of the run
    unfinished: int           # actions whose outcome is not in the bag (recording ended, reset)

    def __len__(self) -> int:
        return len(self.transitions)

    def select(self, mask) -> 'Replay':
        return Replay(self.transitions.select(mask), self.groups[mask], self.episodes[mask],
                      self.modes[mask], self.actions, self.unfinished)


def pair_transitions(stream: RecordedStream) -> Replay:
    """Every transition of the bag's env runs (pairing never crosses runs)."""
    st, rw, ac = stream.state, stream.reward, stream.action
    following = ac.keys.copy()
    following[:, 3] += 1                       # the ids of the step each action leads to
    # One integer per distinct key over all of them: a join by ids is then array indexing.
    _, codes = np.unique(np.concatenate([st.keys, rw.keys, ac.keys, following]), axis=0,
                         return_inverse=True)
    codes = codes.reshape(-1)
    state_codes, reward_codes, action_codes, next_codes = np.split(
        codes, np.cumsum([len(st), len(rw), len(ac)]))
    state_at = np.full(codes.max() + 1 if codes.size else 0, -1, dtype=np.int64)
    reward_at = state_at.copy()
    state_at[state_codes] = np.arange(len(st))
    reward_at[reward_codes] = np.arange(len(rw))
    here, reward, there = state_at[action_codes], reward_at[next_codes], state_at[next_codes]
    complete = (here >= 0) & (reward >= 0) & (there >= 0)
    unfinished = int((~complete).sum())
    if not complete.any():
        empty = np.zeros(0, np.int64)
        return Replay(Transitions.of(empty, empty, empty, np.zeros(0), empty,
                                     np.zeros(0, bool)), empty, empty, empty, len(ac),
                      unfinished)
    here, reward, there = here[complete], reward[complete], there[complete]
    actions = ac.values[complete, 0].astype(np.int64)
    order = np.lexsort((st.position[there], st.message[there]))
    here, reward, there, actions = here[order], reward[order], there[order], actions[order]
    observations = st.values[:, 0]
    n = stream.n_states
    for rows in (here, there):
        obs = observations[rows]
        if n is None or np.any(obs != np.round(obs)) or np.any((obs < 0) | (obs >= n)):
            raise BagError(f'{stream.path}: observations are not the states of a Discrete '
                           f'space ({stream.description.get("observation_space")}): a '
                           f'Q-table cannot be learned from them')
    keys = st.keys[there]
    r = rw.values[reward]
    transitions = Transitions.of(keys[:, 1], observations[here].astype(np.int64), actions,
                                 r[:, 0], observations[there].astype(np.int64), r[:, 1] == 1.0,
                                 r[:, 2] == 1.0)
    modes = np.array([stream.modes.get((i, e), UNKNOWN) for i, e in keys[:, 1:3].tolist()],
                     dtype=np.int64)
    groups = st.message[there]
    return Replay(transitions, groups, keys[:, 2].copy(), modes, len(ac), unfinished)
