"""The algorithms the agent node can run, by name, each behind the one interface of
:class:`rl_agent_node.algorithm.Algorithm`.

``ALGORITHMS[name]`` is an :class:`AlgorithmEntry`: its config class (the node's parameters)
and ``build(config, spec, seed, rows, model)``. A planner's entry has ``needs_model``: it is
built only once the env's exact model has arrived (the latched ``model`` topic). The spec is
what the algorithm reads of the env's description (:func:`env_spec`): a state index and
integer actions (``EnvSpec``), or, for the deep learners (``vector_actions``), an observation
vector and the Discrete or Box actions they take (``VectorSpec``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from rl_agent_node.a3c import A3CWorkerConfig, ActorCriticWorker
from rl_agent_node.algorithm import (  # noqa: F401
    DescriptionError, EnvSpec, VectorSpec, agent_generator)
from rl_agent_node.bandits import STRATEGIES as BANDIT_STRATEGIES, RewardRangeError, range_text
from rl_agent_node.blas import limit_blas_threads
from rl_agent_node.double_q_learning import DoubleQLearning, DoubleQLearningConfig
from rl_agent_node.dqn import DQN, DQNConfig
from rl_agent_node.expected_sarsa import ExpectedSarsa, ExpectedSarsaConfig
from rl_agent_node.planning import PLANNERS, PlannedAgent
from rl_agent_node.ppo import A2C, PPO, A2CConfig, PPOConfig
from rl_agent_node.q_learning import QLearning, QLearningConfig
from rl_agent_node.q_network import QNetwork, QNetworkConfig
from rl_agent_node.td3 import TD3, TD3Config
from rl_core.batches import Transitions


@dataclass(frozen=True)
class AlgorithmEntry:
    config_cls: type
    build: Callable      # (config, spec: EnvSpec, seed, rows, model=None) -> Algorithm
    needs_model: bool = False
    per_row: bool = False
    # Sends gradients to a learner and acts with the parameters it publishes (A3C's worker):
    # the agent node links it to the learner's topics (``a3c_link.py``).
    sends_gradients: bool = False
    # A learner over observation vectors (a Box observation), acting in these action spaces;
    # None: a state index (a tabular env).
    vector_actions: tuple[str, ...] | None = None
    # The config's ``inputs`` chooses between the two (A3C's worker): 'vector' reads a Box
    # observation and acts in vector_actions, 'one_hot' reads a state index.
    inputs_from_config: bool = False

    def actions_for(self, config) -> tuple[str, ...] | None:
        """The action spaces it takes over observation vectors with ``config`` (None: it reads
        a state index)."""
        if self.inputs_from_config and config.inputs != 'vector':
            return None
        return self.vector_actions


class BanditRuns:
    """Bandit strategies behind the algorithm interface: every env row is an independent
    bandit run with its own generator (run r: the agent's seed + r), as the experiments run
    thousands of seeds side by side."""

    needs_model = False
    per_row = True

    def __init__(self, cls, config, n_arms: int, seed: int, rows: int):
        self.cls, self.config, self.n_arms, self.seed = cls, config, n_arms, int(seed)
        # Run r draws from default_rng(seed + r), as in the experiments (whose agent seeds are
        # the env seeds + 1e6: never the env's stream).
        self.strategy = cls(config, n_arms, [np.random.default_rng(self.seed + r)
                                             for r in range(rows)])
        self.name = cls.name
        self._all = np.arange(rows)

    def _whole(self, rows: np.ndarray) -> None:
        if rows.shape[0] != self.strategy.runs or not np.array_equal(rows, self._all):
            raise NotImplementedError(
                f'{self.name}: a batch of rows {rows[:8].tolist()}... that is not every run '
                f'in order (partial batches of bandit runs are not supported yet)')

    def act(self, rows, states, explore=True):
        self._whole(rows)
        return self.strategy.select(explore)

    def learn(self, batch: Transitions) -> None:
        self._whole(batch.rows)
        self.strategy.learn(batch.actions, batch.rewards)

    def end_episodes(self, rows) -> None:
        """The arms stay the same across episodes, and so does what was learned of them."""

    def table(self) -> np.ndarray:
        return self.strategy.q.copy()

    def counts(self) -> np.ndarray:
        return self.strategy.counts.copy()

    @property
    def epsilon(self):
        return self.strategy.epsilon

    @epsilon.setter
    def epsilon(self, value) -> None:
        self.strategy.epsilon = value

    def state_dict(self) -> dict:
        state = {'q': self.strategy.q.copy(), 'counts': self.strategy.counts.copy(),
                 'algorithm': self.name, 'config': self.config.as_dict(),
                 'rng': [g.bit_generator.state for g in self.strategy.rngs]}
        state.update({f'extra_{k}': v for k, v in self.strategy._extra_state().items()})
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get('algorithm') != self.name:
            raise ValueError(f'a {state.get("algorithm")} state, not {self.name}')
        if state['q'].shape != self.strategy.q.shape:
            raise ValueError(f'shape {state["q"].shape}, this run needs {self.strategy.q.shape}')
        self.strategy.q = np.asarray(state['q'], dtype=np.float64).copy()
        self.strategy.counts = np.asarray(state['counts'], dtype=np.int64).copy()
        self.strategy._load_extra({k[len('extra_'):]: v for k, v in state.items()
                                   if k.startswith('extra_')})


def _spec_check_bandit(cls, config, spec: EnvSpec):
    """``config`` fitted to the env's rewards (Thompson sampling picks its posterior model by
    them); DescriptionError when the strategy cannot serve the env."""
    if spec.n_states != 1:
        raise DescriptionError(f'{cls.name} is a bandit strategy: it needs a single-state '
                               f'env, {spec.env_id} has {spec.n_states} states')
    try:
        return cls.for_rewards(config, spec.reward_range)
    except RewardRangeError as exc:
        raise DescriptionError(f'{exc}; {spec.env_id} pays in '
                               f'{range_text(spec.reward_range)}') from None


def _bandit_entry(config_cls, cls) -> AlgorithmEntry:
    def build(config, spec: EnvSpec, seed: int, rows: int, model=None):
        return BanditRuns(cls, _spec_check_bandit(cls, config, spec), spec.n_actions, seed,
                          rows)
    return AlgorithmEntry(config_cls, build, per_row=True)


def _tabular_entry(config_cls, cls) -> AlgorithmEntry:
    def build(config, spec: EnvSpec, seed: int, rows: int, model=None):
        return cls(config, spec.n_states, spec.n_actions, seed=seed)
    return AlgorithmEntry(config_cls, build)


def _planner_entry(name: str) -> AlgorithmEntry:
    config_cls, planner_cls = PLANNERS[name]

    def build(config, spec: EnvSpec, seed: int, rows: int, model=None):
        if (model.n_states, model.n_actions) != (spec.n_states, spec.n_actions):
            raise DescriptionError(f'model has {model.n_states} states x {model.n_actions} '
                                   f'actions, the description {spec.n_states} x '
                                   f'{spec.n_actions}')
        return PlannedAgent(config, planner_cls(config).plan(model), name,
                            {'map': list(spec.map), 'action_names': list(spec.action_names)})
    return AlgorithmEntry(config_cls, build, needs_model=True)


def _a3c_worker(config, spec: EnvSpec | VectorSpec, seed: int, rows: int, model=None):
    # Any row: an agent following several env nodes numbers their rows one after the other.
    if spec.observation_size is not None:
        limit_blas_threads(1)   # its MLPs' small products, as the other vector learners'
    return ActorCriticWorker(config, spec.observation_size or spec.n_states, spec.n_actions,
                             seed)


def _vector_entry(config_cls, cls, action_types: tuple[str, ...]) -> AlgorithmEntry:
    def build(config, spec: VectorSpec, seed: int, rows: int, model=None):
        limit_blas_threads(1)   # their small products: one thread beats several (blas.py)
        try:
            return cls(config, spec.observation_size, spec.actions, seed)
        except ValueError as exc:   # the spaces passed, their bounds did not (td3: finite)
            raise DescriptionError(f'{cls.kind} cannot serve {spec.env_id}: {exc}') from None
    return AlgorithmEntry(config_cls, build, vector_actions=action_types)


ALGORITHMS = {
    'q_learning': _tabular_entry(QLearningConfig, QLearning),
    'double_q_learning': _tabular_entry(DoubleQLearningConfig, DoubleQLearning),
    'expected_sarsa': _tabular_entry(ExpectedSarsaConfig, ExpectedSarsa),
    **{name: _bandit_entry(config_cls, cls)
       for name, (config_cls, cls) in BANDIT_STRATEGIES.items()},
    'q_network': _tabular_entry(QNetworkConfig, QNetwork),
    'value_iteration': _planner_entry('value_iteration'),
    'policy_iteration': _planner_entry('policy_iteration'),
    'a3c_worker': AlgorithmEntry(A3CWorkerConfig, _a3c_worker, sends_gradients=True,
                                 vector_actions=('Discrete',), inputs_from_config=True),
    'dqn': _vector_entry(DQNConfig, DQN, ('Discrete',)),
    'ppo': _vector_entry(PPOConfig, PPO, ('Discrete', 'Box')),
    'a2c': _vector_entry(A2CConfig, A2C, ('Discrete', 'Box')),
    'td3': _vector_entry(TD3Config, TD3, ('Box',)),
}


def needs_model(name: str) -> bool:
    """Whether the algorithm plans from the env's exact model (and so waits for it)."""
    return ALGORITHMS[name].needs_model


def env_spec(name: str, description: dict, config) -> EnvSpec | VectorSpec:
    """What the algorithm ``name`` with ``config`` reads of the env of ``description``
    (raises DescriptionError, naming the space, when it cannot serve that env)."""
    actions = ALGORITHMS[name].actions_for(config)
    if actions is None:
        return EnvSpec.from_description(description)
    return VectorSpec.from_description(description, name, actions)


def build_algorithm(name: str, config, description: dict, seed: int, rows: int, model=None):
    """The algorithm ``name`` for the env of ``description`` (raises DescriptionError when it
    cannot serve that env)."""
    return ALGORITHMS[name].build(config, env_spec(name, description, config), seed, rows,
                                  model)
