"""The algorithms the agent node can run, by name.

Each entry is ``(config class, factory)``; ``factory(config, description, rng)`` builds the
algorithm from the env's latched description. An algorithm offers ``select_action(state,
explore)``, ``update(state, action, reward, next_state, terminated)``, ``end_episode()``, a
2-D ``q`` table (states x actions, published as the Q-table snapshot), ``epsilon`` (or None),
and ``save(path)`` / ``load(path)``; optionally ``counts``, the Q-table's shape, how often each
action was learned from (published beside the Q-table).
"""
from __future__ import annotations

from rl_agent_node.bandits import STRATEGIES as BANDIT_STRATEGIES
from rl_agent_node.q_learning import QLearning, QLearningConfig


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
        if cls.UNIT_REWARDS and (low is None or high is None or low < 0 or high > 1):
            raise DescriptionError(f'{cls.name} needs rewards in [0, 1], '
                                   f'{description.get("env_id")} pays in [{low}, {high}]')
        return cls(config, n_arms, rng)
    return factory


ALGORITHMS = {
    'q_learning': (QLearningConfig, _q_learning),
    **{name: (config_cls, _bandit_factory(cls))
       for name, (config_cls, cls) in BANDIT_STRATEGIES.items()},
}
