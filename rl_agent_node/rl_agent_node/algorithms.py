"""The algorithms the agent node can run, by name.

Each entry is ``(config class, factory)``; ``factory(config, description, rng)`` builds the
algorithm from the env's latched description. An algorithm offers ``select_action(state,
explore)``, ``update(state, action, reward, next_state, terminated)``, ``end_episode()``, a
2-D ``q`` table (states x actions, published as the Q-table snapshot), ``epsilon`` (or None),
and ``save(path)`` / ``load(path)``; optionally ``counts``, the Q-table's shape, how often each
action was learned from (published beside the Q-table).

A factory marked ``needs_model`` (the planners) is called as ``factory(config, description,
rng, model)`` with the env's exact :class:`TabularModel` from the latched ``model`` topic.
"""
from __future__ import annotations

from rl_agent_node.bandits import STRATEGIES as BANDIT_STRATEGIES, RewardRangeError, range_text
from rl_agent_node.bandits import build_strategy as build_bandit
from rl_agent_node.planning import PLANNERS, PlannedAgent
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_agent_node.q_network import QNetwork, QNetworkConfig


class DescriptionError(ValueError):
    """The env's description does not fit the algorithm (say a continuous observation)."""


def discrete_sizes(description: dict) -> tuple[int, int]:
    obs, act = description.get('observation_space', {}), description.get('action_space', {})
    if obs.get('type') != 'Discrete' or act.get('type') != 'Discrete':
        raise DescriptionError('tabular algorithms need Discrete observation and action '
                               f'spaces, env offers {obs.get("type")} / {act.get("type")}')
    return int(obs['n']), int(act['n'])


def _q_learning(config: QLearningConfig, description: dict, rng):
    n_states, n_actions = discrete_sizes(description)
    return QLearning(config, n_states, n_actions, rng)


def _bandit_factory(cls):
    def factory(config, description: dict, rng):
        n_states, n_arms = discrete_sizes(description)
        if n_states != 1:
            raise DescriptionError(f'{cls.name} is a bandit strategy: it needs a single-state '
                                   f'env, {description.get("env_id")} has {n_states} states')
        low, high = description.get('reward_range') or [0.0, 1.0]
        try:
            return build_bandit(cls.name, config, n_arms, rng, (low, high))
        except RewardRangeError as exc:
            raise DescriptionError(f'{exc}; {description.get("env_id")} pays in '
                                   f'{range_text((low, high))}') from None
    return factory


def _q_network(config: QNetworkConfig, description: dict, rng):
    n_states, n_actions = discrete_sizes(description)
    return QNetwork(config, n_states, n_actions, rng)


def _planner(name: str):
    planner_cls = PLANNERS[name][1]

    def factory(config, description: dict, rng, model):
        sizes = discrete_sizes(description)
        if (model.n_states, model.n_actions) != sizes:
            raise DescriptionError(f'model has {model.n_states} states x {model.n_actions} '
                                   f'actions, the description {sizes[0]} x {sizes[1]}')
        return PlannedAgent(config, planner_cls(config).plan(model), name, description)
    factory.needs_model = True
    return factory


ALGORITHMS = {
    'q_learning': (QLearningConfig, _q_learning),
    **{name: (config_cls, _bandit_factory(cls))
       for name, (config_cls, cls) in BANDIT_STRATEGIES.items()},
    'q_network': (QNetworkConfig, _q_network),
    'value_iteration': (PLANNERS['value_iteration'][0], _planner('value_iteration')),
    'policy_iteration': (PLANNERS['policy_iteration'][0], _planner('policy_iteration')),
}


def needs_model(name: str) -> bool:
    """Whether the algorithm plans from the env's exact model (and so waits for it)."""
    return bool(getattr(ALGORITHMS[name][1], 'needs_model', False))
