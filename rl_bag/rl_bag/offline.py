"""Offline RL from a bag (``ros2 bag learn``): the lock-step stream of a recorded run, by ids,
the transitions it is made of, and the methods that learn a Q-table from them.

:func:`read_stream` reads, in one pass (:func:`rl_bag.reader.scan`), a bag's ``state``, ``reward`` and ``action`` messages of one run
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

import dataclasses
from dataclasses import dataclass, field, replace

import numpy as np

from rl_agent_node.algorithms import ALGORITHMS, build_algorithm
from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_agent_node.tabular import TabularConfig, TabularLearner
from rl_bag.reader import BagError, TopicStats, scan
from rl_bag.run_data import EPISODE_STATS, find_namespace, node_with, parameters_of
from rl_core.batches import Transitions
from rl_core.config import ConfigError
from rl_core.tabular_model import TabularModel
from rl_msgs_py import codec, contract, model_codec
from rl_runtime.serialized import DecodeError, decode, decode_description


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
    if topic == STATE:   # every observation column (a vector observation: several)
        values = np.concatenate([b.observation.reshape(len(b.env_index), -1)
                                 for _, b in batches])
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
            f'out differently); this build reads versions {contract.READABLE_VERSIONS_TEXT}: '
            f'record the run again')


def read_stream(path: str, namespace: str | None = None,
                any_contract: bool = False) -> RecordedStream:
    """The stream of the run in ``namespace`` (or the bag's only run with a ``state`` topic).
    A bag of another contract version is refused, or with ``any_contract`` read as far as its
    messages fit this contract (what does not is counted in ``notes``)."""
    bag = scan(path, keep=STREAM_TOPICS + _OTHER)
    ns = find_namespace(bag.kept, namespace, leaves=(STATE,))

    def messages(leaf):
        return bag.of(ns, leaf)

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
                          rows[ACTION], modes, q_table, model, bag.metadata, notes, lost)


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


# ------------------------------------------------------------------------------------------------
# Learning a Q-table from recorded transitions alone (no env, no ROS).
#
# Two methods, both over the same rebuilt transitions (:mod:`rl_bag.offline`):
#
# * ``replay``: the agent's own update (``learn`` of its tabular learner) replayed over the transitions,
#   ``passes`` times, each pass in the recorded order and in the batches the agent learned them
#   in (one ``state`` message each), episodes' ends decaying the step size as online. One pass
#   over the training episodes with the recorded parameters IS the online agent's learning: it
#   ends at the online Q-table.
# * ``fitted_q``: fitted Q iteration, Q_{j+1}(s, a) = mean over the recorded (s, a, r, s') of
#   r + gamma max_a' Q_j(s', a') (no bootstrap after ``terminated``). On a table the regression is
#   that per-entry mean, and the mean is an expectation under the empirical model (transition
#   counts, mean rewards), so the iteration is value iteration on that model, run to its fixed
#   point by ``rl_agent_node.planning.ValueIteration``: the certainty-equivalent Q of the data,
#   which online Q-learning with a constant step only fluctuates around. An (s, a) never taken
#   leads to an extra absorbing state worth 0, the value an untouched table entry starts at.

METHODS = ('replay', 'fitted_q')


def learning_batches(transitions: Transitions, groups: np.ndarray) -> list[Transitions]:
    """The transitions cut where ``groups`` changes: one batch per recorded learning step."""
    cuts = np.flatnonzero(np.diff(groups)) + 1
    starts = np.concatenate([[0], cuts]).astype(np.int64)
    ends = np.concatenate([cuts, [len(transitions)]]).astype(np.int64)
    return [transitions.select(slice(a, b)) for a, b in zip(starts.tolist(), ends.tolist())]


def replay(learner, batches: list[Transitions], passes: int = 1) -> None:
    """Feeds the batches to ``learner`` ``passes`` times, as the agent server would: learn the
    batch, then end the episodes it finished."""
    for _ in range(passes):
        for batch in batches:
            learner.learn(batch)
            ended = batch.terminated | batch.truncated
            if ended.any():
                learner.end_episodes(batch.rows[ended])


def visit_counts(transitions: Transitions, n_states: int, n_actions: int) -> np.ndarray:
    """How often each (s, a) was taken."""
    counts = np.zeros((n_states, n_actions), dtype=np.int64)
    np.add.at(counts, (transitions.states, transitions.actions), 1)
    return counts


def empirical_model(transitions: Transitions, n_states: int, n_actions: int) -> TabularModel:
    """The MDP the transitions estimate, with one extra absorbing state (index ``n_states``)
    that every (s, a) never taken leads to: T(s' | s, a) = n(s, a, s') / n(s, a), R(s, a, s')
    the mean reward of those moves; a state is terminal once entered with ``terminated``."""
    unknown = n_states
    size = n_states + 1
    counts = np.zeros((size, n_actions, size))
    rewards = np.zeros((size, n_actions, size))
    index = (transitions.states, transitions.actions, transitions.next_states)
    np.add.at(counts, index, 1.0)
    np.add.at(rewards, index, transitions.rewards)
    terminal = np.zeros(size, dtype=bool)
    terminal[transitions.next_states[transitions.terminated]] = True
    terminal[unknown] = True
    taken = counts.sum(axis=2) > 0
    counts[:, :, unknown] += ~taken
    mean_reward = np.divide(rewards, counts, out=np.zeros_like(rewards), where=counts > 0)
    start = int(transitions.states[0]) if len(transitions) else 0
    return TabularModel(counts / counts.sum(axis=2, keepdims=True), mean_reward, terminal,
                        start)


def fitted_q(transitions: Transitions, n_states: int, n_actions: int, discount: float,
             tolerance: float = 1e-10, max_iterations: int = 100_000) -> tuple[np.ndarray, bool]:
    """(Q of fitted Q iteration on a table, whether the iteration converged)."""
    model = empirical_model(transitions, n_states, n_actions)
    plan = ValueIteration(ValueIterationConfig(discount=discount, tolerance=tolerance,
                                               max_iterations=max_iterations)).plan(model)
    return plan.q[:n_states].copy(), plan.converged


# ------------------------------------------------------------------------------------------------
# ``ros2 bag learn BAG``: a Q-table learned offline from a bag's transitions alone,
# saved as an agent checkpoint (``agent_node -p load_path:=FILE`` starts from it), and its greedy
# policy's exact expected return (FrozenLake: success probability) beside the online agent's
# (the bag's last ``q_table``).
#
# The transitions are rebuilt from the recorded ``state``, ``reward`` and ``action`` rows
# (:mod:`rl_bag.offline`); the methods are in :mod:`rl_bag.offline`. The learner is the
# recorded agent's algorithm when it is a tabular learner (Q-learning, Double Q-learning, Expected
# SARSA: the agent's own update, built as the agent node builds it), otherwise Q-learning; its
# parameters (learning rate, its schedule, discount) are the recorded agent's.

DEFAULT_ALGORITHM = 'q_learning'   # for a bag whose agent ran no tabular learner
# The algorithms whose learner is a table updated by transitions (what learn can replay).
TABULAR = tuple(name for name, entry in ALGORITHMS.items()
                if issubclass(entry.config_cls, TabularConfig) and not entry.needs_model and
                not entry.per_row)


def recorded_algorithm(stream: RecordedStream) -> str:
    """The recorded agent's algorithm when learn can replay it, else Q-learning."""
    agent = node_with(parameters_of(stream.metadata), stream.namespace, 'algorithm',
                      'agent_node')
    name = agent[1].get('algorithm') if agent else None
    return name if name in TABULAR else DEFAULT_ALGORITHM


def agent_config(stream: RecordedStream, algorithm: str | None = None):
    """(the recorded agent's parameters for ``algorithm`` (default: the recorded one), its
    seed, where they came from)."""
    algorithm = algorithm or recorded_algorithm(stream)
    config_cls = ALGORITHMS[algorithm].config_cls
    agent = node_with(parameters_of(stream.metadata), stream.namespace, 'algorithm',
                      'agent_node')
    if agent is None:
        return config_cls(), 0, 'defaults: the bag has no agent parameters'
    name, params = agent
    fields = {f.name for f in dataclasses.fields(config_cls)}
    try:
        config = config_cls(**{k: v for k, v in params.items() if k in fields})
        source = f"{name}'s parameters"
    except (ConfigError, TypeError) as exc:
        config, source = config_cls(), f"defaults: {name}'s parameters do not fit ({exc})"
    if params.get('algorithm') != algorithm:
        source += f'; it ran {params.get("algorithm")}, this learns with {algorithm}'
    return config, int(params.get('seed') or 0), source


def env_model(stream: RecordedStream) -> tuple[TabularModel | None, int | None, str]:
    """(the env's exact model, the episodes' step limit, where the model came from)."""
    parameters = stream.description.get('parameters') or {}
    horizon = parameters.get('max_episode_steps')
    horizon = int(horizon) if horizon else None
    if stream.model is not None:
        return stream.model, horizon, "the bag's model topic"
    if str(stream.description.get('env_id', '')).startswith('FrozenLake'):
        from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, \
            tabular_model
        fields = {f.name for f in dataclasses.fields(FrozenLakeConfig)}
        config = FrozenLakeConfig(**{k: tuple(v) if isinstance(v, list) else v
                                     for k, v in parameters.items() if k in fields})
        return tabular_model(make_frozen_lake(config)), horizon, \
            "rebuilt from the bag's description"
    return None, horizon, 'none in the bag'


def learn(stream: RecordedStream, method: str, passes: int, epsilon: float | None = None,
          schedule: str = 'visits', algorithm: str | None = None):
    """(the learner holding the offline Q-table, the replay, a line on how it learned).
    ``schedule`` 'visits' replays with step sizes max(learning_rate_min, 1/n(s, a)^omega),
    n counted over all passes; 'recorded' with the recorded agent's schedule."""
    n_states, n_actions = stream.n_states, stream.n_actions
    if n_states is None or n_actions is None:
        raise BagError(f'{stream.path}: learn needs Discrete observation and action spaces, '
                       f'the env has {stream.description.get("observation_space")} and '
                       f'{stream.description.get("action_space")}')
    data = stream.transitions()
    if len(data) == 0:
        raise BagError(f'{stream.path}: no complete transition in the bag (state, action, '
                       f'then reward and next state of the same step)')
    algorithm = algorithm or recorded_algorithm(stream)
    config, seed, source = agent_config(stream, algorithm)
    learner = build_algorithm(algorithm, config, stream.description, seed, 1)
    assert isinstance(learner, TabularLearner), algorithm
    t = data.transitions
    if method == 'replay':
        if schedule == 'visits':
            # A constant step never settles on a fixed data set: the last few samples of a
            # rarely taken action decide its value on every pass.
            learner.config = config = config.replace(learning_rate_schedule='visits')
        replay(learner, learning_batches(t, data.groups), passes)
        steps = (f'step size max({config.learning_rate_min:g}, 1/n^'
                 f'{config.learning_rate_exponent:g}) for the n-th update of (s, a)'
                 if config.learning_rate_schedule == 'visits' else
                 f'learning_rate {config.learning_rate:g} {config.learning_rate_schedule}')
        how = (f'{algorithm}, {passes} pass(es) over the transitions in recorded order '
               f'({steps}, discount {config.discount:g}; {source})')
    else:
        q, converged = fitted_q(t, n_states, n_actions, config.discount)
        for table in learner.tables.values():    # each of Double Q's two tables alike
            table[...] = q
        learner.visits = visit_counts(t, n_states, n_actions)
        how = (f'fitted_q: value iteration on the empirical model of the transitions to its '
               f'fixed point ({"converged" if converged else "NOT converged"}, discount '
               f'{config.discount:g}; {source})')
    learner.epsilon = config.epsilon_min if epsilon is None else epsilon
    return learner, data, how


def _episodes(data) -> str:
    modes, rows, episodes = data.modes, data.transitions.rows, data.episodes
    kinds = [(TRAIN, 'training'), (EVAL, 'evaluation'), (UNKNOWN, 'unfinished')]
    counts = [(int((modes == m).sum()), name) for m, name in kinds]
    n = len({(int(i), int(e)) for i, e in zip(rows, episodes)})
    return (f'{len(data)} in {n} episodes (' + ', '.join(
        f'{c} in {name} ones' for c, name in counts if c) + ')')


def report(stream: RecordedStream, learner, data, how: str, label: str, out: str) -> str:
    runs = ', '.join(f'{r}' for r in stream.run_ids)
    rows = [('Bag', f'{stream.path} (namespace {stream.namespace}, '
                    f'{stream.description.get("env_id", "?")}, env run {runs})'),
            ('Transitions', _episodes(data) + (
                f'; {data.unfinished} of {data.actions} actions without their outcome in the '
                f'bag' if data.unfinished else '')),
            ('Republished', f'{stream.state.repeated} state, {stream.reward.repeated} reward '
                            f'and {stream.action.repeated} action rows recorded again, each '
                            f'used once'),
            ('Learned by', how)]
    conflicts = stream.action.conflicting + stream.state.conflicting + \
        stream.reward.conflicting
    if stream.lost:
        rows.append(('Lost', 'the recording lacks ' + ', '.join(
            f'{n} {t} message(s)' for t, n in sorted(stream.lost.items())) +
            ' (publisher sequence numbers skip): their transitions are left out'))
    if conflicts:
        rows.append(('Conflicting', f'{conflicts} rows recorded again with other values (the '
                                    f'first recorded is used)'))
    lines = [f'{name + ":":<16}{text}' for name, text in rows] + stream.notes
    model, horizon, model_source = env_model(stream)
    if model is None or horizon is None or (model.n_states, model.n_actions) != \
            learner.q.shape:
        lines.append(f'Greedy policy:  no exact value (env model: {model_source}, step '
                     f'limit: {horizon})')
    else:
        # FrozenLake pays 1 at the goal and nothing else: its expected return is that.
        what = 'success probability' if str(stream.description.get('env_id', '')).startswith(
            'FrozenLake') else 'expected return'
        lines.append(f'Greedy policy:  exact {what} within {horizon} steps from the start '
                     f'distribution (env model: {model_source})')
        values = [(f'offline ({label})',
                   f'{policy_return(model, learner.greedy_policy(), horizon):.3f}')]
        online = stream.q_table
        values.append(("online (the bag's last q_table)",
                       f'{policy_return(model, online.argmax(axis=1), horizon):.3f}'
                       if online is not None and online.shape == learner.q.shape else
                       'no q_table of that shape in the bag'))
        values.append(('optimum', f'{optimal_return(model, horizon):.3f}'))
        width = max(len(name) for name, _ in values) + 2
        lines += [f'  {name:<{width}}{value}' for name, value in values]
    lines.append(f'Wrote:          {out}, a {learner.kind} agent checkpoint (epsilon '
                 f'{learner.epsilon:g}); an agent starts from it with')
    lines.append(f'  ros2 run rl_agent_node agent_node --ros-args -p load_path:={out}')
    return '\n'.join(lines) + '\n'
