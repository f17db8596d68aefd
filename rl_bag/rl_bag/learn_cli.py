"""``ros2 run rl_bag learn BAG``: a Q-table learned offline from a bag's transitions alone,
saved as an agent checkpoint (``agent_node -p load_path:=FILE`` starts from it), and its greedy
policy's exact success probability beside the online agent's (the bag's last ``q_table``).

The transitions are rebuilt from the recorded ``state``, ``reward`` and ``action`` rows
(:mod:`rl_bag.recorded_stream`); the methods are in :mod:`rl_bag.offline`. The learner is the
recorded agent's algorithm when it is a tabular learner (Q-learning, Double Q-learning, Expected
SARSA: the agent's own update, built as the agent node builds it), otherwise Q-learning; its
parameters (learning rate, its schedule, discount) are the recorded agent's.
"""
from __future__ import annotations

import argparse
import dataclasses
import os
import sys

from rl_agent_node import checkpoints
from rl_agent_node.algorithms import ALGORITHMS, build_algorithm
from rl_agent_node.finite_horizon import optimal_return, policy_return
from rl_agent_node.tabular import TabularConfig, TabularLearner
from rl_bag.analyze_cli import default_output
from rl_bag.cli_common import guarded
from rl_bag.offline import METHODS, fitted_q, learning_batches, replay, visit_counts
from rl_bag.reader import BagError
from rl_bag.recorded_stream import EVAL, TRAIN, UNKNOWN, RecordedStream, read_stream
from rl_bag.run_data import node_with, parameters_of
from rl_core.config import ConfigError
from rl_core.tabular_model import TabularModel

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
        lines.append(f'Greedy policy:  exact success probability within {horizon} steps (env '
                     f'model: {model_source})')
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


def main(args=None) -> int:
    parser = argparse.ArgumentParser(prog='learn', description=__doc__.split('\n\n')[0])
    parser.add_argument('bag', help='bag directory or .mcap file')
    parser.add_argument('--out', help='the checkpoint to write (default: '
                                      'results/<bag name>/agent.npz)')
    parser.add_argument('--method', choices=METHODS, default='replay',
                        help='replay: the agent\'s update replayed --passes times; '
                             'fitted_q: fitted Q iteration (value iteration on the empirical '
                             'model) to its fixed point')
    parser.add_argument('--passes', type=int, default=10,
                        help='passes over the transitions (replay; default 10)')
    parser.add_argument('--algorithm', choices=TABULAR, default=None,
                        help='the learner replayed (default: the recorded agent\'s when it is '
                             'one of these, else q_learning)')
    parser.add_argument('--schedule', choices=('visits', 'recorded'), default='visits',
                        help='replay step sizes: visits (default): max(learning_rate_min, '
                             '1/n^learning_rate_exponent) for the n-th update of an entry, '
                             'counted over all passes; recorded: the agent\'s own schedule (one '
                             'pass over its training episodes repeats its learning)')
    parser.add_argument('--epsilon', type=float, default=None,
                        help='exploration rate saved in the checkpoint (default: the recorded '
                             'agent\'s epsilon_min)')
    parser.add_argument('-n', '--namespace', help='run namespace when the bag holds several')
    options = parser.parse_args(args)
    if options.passes < 1:
        parser.error('--passes must be at least 1')
    if options.epsilon is not None and not 0.0 <= options.epsilon <= 1.0:
        parser.error('--epsilon must lie in [0, 1]')

    def body() -> int:
        stream = read_stream(options.bag, options.namespace)
        learner, data, how = learn(stream, options.method, options.passes, options.epsilon,
                                   options.schedule, options.algorithm)
        out = options.out or os.path.join(default_output(options.bag), 'agent.npz')
        os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
        checkpoints.save(out, checkpoints.AgentState(learner.kind, extra={
            'learned_from': os.path.abspath(options.bag), 'namespace': stream.namespace,
            'method': options.method, 'passes': options.passes if options.method ==
            'replay' else 0, 'schedule': options.schedule, 'transitions': len(data)}),
            learner)
        label = options.method if options.method == 'fitted_q' else \
            f'replay of {learner.kind}, {options.passes} passes'
        sys.stdout.write(report(stream, learner, data, how, label, out))
        return 0

    return guarded('learn', body)


if __name__ == '__main__':
    raise SystemExit(main())
