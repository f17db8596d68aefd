"""DQN (Mnih et al. 2015) on real-valued observation vectors, in numpy: an MLP Q-network,
experience replay, a target network, Huber loss, Adam with gradient clipping, a linear epsilon
schedule, and optionally Double DQN (van Hasselt et al. 2016) and observation normalisation.

For a replayed minibatch of transitions (s, a, r, s', terminated) the loss is

    loss = mean Huber_delta(Q(s, a) - y),   y = r + gamma (1 - terminated) Q_target(s', a')

with a' = argmax Q_target(s', .) (DQN) or argmax Q(s', .) (Double DQN); a truncated episode
keeps its bootstrap. y is a constant of the step (semi-gradient). Every ``target_update_every``
gradient steps the target moves to tau Q + (1 - tau) Q_target: tau = 1 is DQN's hard copy,
tau < 1 Polyak averaging.

Counting is in transitions (one per env row and step), so N envs feed the schedule, the
``train_every`` cadence and ``learning_starts`` N transitions per batch step, as SB3 counts.
One generator drives the initial weights, exploration and replay sampling, so a seed
reproduces a run exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.actor_critic import clip_by_global_norm
from rl_agent_node.algorithm import agent_generator, generator_state, restore_generator
from rl_agent_node.mlp import (
    ACTIVATIONS, MLP, Adam, DeepLearner, RunningMeanStd, annealed, check_shapes,
    restore_normalizer)
from rl_agent_node.replay import ReplayBuffer, store_and_train
from rl_agent_node.selection import epsilon_greedy
from rl_core.config import ConfigError, ValidatedConfig, param

KIND = 'dqn'


@dataclass(frozen=True)
class DQNConfig(ValidatedConfig):
    learning_rate: float = param(1e-3, 'Adam step size.', low=0.0, high=1.0, low_open=True)
    anneal_steps: int = param(0, 'Transitions over which the step size falls linearly to 0; '
                                 '0 keeps it constant.', low=0, high=10**10)
    discount: float = param(0.99, 'Discount factor gamma.', low=0.0, high=1.0)
    hidden_units: int = param(64, 'Units of every hidden layer.', low=1, high=4096)
    hidden_layers: int = param(2, 'Hidden layers of the Q-network.', low=1, high=8)
    activation: str = param('relu', 'Activation of the hidden layers.', choices=ACTIVATIONS)
    buffer_size: int = param(50_000, 'Transitions kept for replay (the oldest go first).',
                             low=1, high=10**7)
    batch_size: int = param(64, 'Transitions per gradient step, sampled uniformly.',
                            low=1, high=65536)
    learning_starts: int = param(1000, 'Transitions stored before the first gradient step.',
                                 low=0, high=10**9)
    train_every: int = param(4, 'Transitions between rounds of gradient steps.',
                             low=1, high=10**6)
    gradient_steps: int = param(1, 'Gradient steps per round.', low=1, high=10**4)
    target_update_every: int = param(500, 'Gradient steps between target network updates.',
                                     low=1, high=10**9)
    target_tau: float = param(1.0, 'Target update weight tau: 1 copies the network (hard '
                                   'update), below 1 averages it in (Polyak).',
                              low=0.0, high=1.0, low_open=True)
    double_dqn: bool = param(True, 'Choose the bootstrap action with the online network and '
                                   'value it with the target network (Double DQN).')
    huber_delta: float = param(1.0, 'Huber loss threshold: squared error below it, linear '
                                    'above.', low=0.0, high=1e6, low_open=True)
    max_grad_norm: float = param(10.0, 'Clip the gradient to this global L2 norm; 0 does not '
                                       'clip.', low=0.0, high=1e6)
    epsilon: float = param(1.0, 'Exploration rate at the start of the schedule.',
                           low=0.0, high=1.0)
    epsilon_min: float = param(0.05, 'Exploration rate at the end of the schedule.',
                               low=0.0, high=1.0)
    exploration_steps: int = param(10_000, 'Transitions over which epsilon falls linearly from '
                                           'epsilon to epsilon_min.', low=1, high=10**9)
    normalize_observations: bool = param(False, 'Normalise observations by their running mean '
                                                'and standard deviation (clipped to +-10).')

    def validate(self) -> None:
        if self.epsilon_min > self.epsilon:
            raise ConfigError('epsilon_min', f'{self.epsilon_min} is above epsilon '
                                             f'{self.epsilon}')


class DQN(DeepLearner):
    """The agent interface of ``algorithm.py`` over observation vectors: ``act(rows,
    observations (n, obs_size), explore)``, ``learn(batch)`` with ``batch.states`` and
    ``batch.next_states`` (n, obs_size) arrays."""

    kind = KIND

    def __init__(self, config: DQNConfig, obs_size: int, n_actions: int,
                 seed: int | np.random.Generator = 0):
        self.config = config
        self.obs_size, self.n_actions = int(obs_size), int(n_actions)
        self.rng = seed if isinstance(seed, np.random.Generator) else agent_generator(seed)
        c = config
        self.net = MLP((self.obs_size,) + (c.hidden_units,) * c.hidden_layers
                       + (self.n_actions,), c.activation, 'q')
        self.params = self.net.init(self.rng)
        self.target = {k: v.copy() for k, v in self.params.items()}
        self.optimizer = Adam(self.net.shapes(), c.learning_rate)
        self.normalizer = RunningMeanStd((self.obs_size,)) if c.normalize_observations \
            else None
        self.replay = ReplayBuffer(c.buffer_size, self.obs_size)
        self.transitions = 0        # learned from: the clock of every schedule
        self.updates = 0            # gradient steps
        self.episodes = 0
        self.last_loss: float | None = None

    # --- the network --------------------------------------------------------------------------

    def q_values(self, observations, target: bool = False) -> np.ndarray:
        return self.net.forward(self.target if target else self.params,
                                self._inputs(observations))[0]

    def targets(self, rewards, next_states, terminated) -> np.ndarray:
        ahead = self.q_values(next_states, target=True)
        if self.config.double_dqn:
            best = self.q_values(next_states).argmax(axis=1)
        else:
            best = ahead.argmax(axis=1)
        bootstrap = ahead[np.arange(best.size), best]
        return np.asarray(rewards, float) + np.where(terminated, 0.0,
                                                     self.config.discount * bootstrap)

    def loss_and_gradients(self, states, actions, targets, params=None):
        """The minibatch Huber loss and its exact gradient with respect to every parameter."""
        params = self.params if params is None else params
        q, activity = self.net.forward(params, self._inputs(states))
        rows = np.arange(q.shape[0])
        error = q[rows, actions] - np.asarray(targets, float)
        delta = self.config.huber_delta
        small = np.abs(error) <= delta
        loss = float(np.mean(np.where(small, 0.5 * error ** 2,
                                      delta * (np.abs(error) - 0.5 * delta))))
        d_q = np.zeros_like(q)
        d_q[rows, actions] = np.clip(error, -delta, delta) / q.shape[0]
        return loss, self.net.backward(params, activity, d_q)

    def gradient_step(self) -> float:
        c = self.config
        r = self.replay.sample(self.rng, c.batch_size)
        y = self.targets(r['reward'], r['next_state'], r['terminated'])
        loss, grads = self.loss_and_gradients(r['state'], r['action'], y)
        grads, _ = clip_by_global_norm(grads, c.max_grad_norm)
        self.optimizer.step(self.params, grads,
                            annealed(c.learning_rate, c.anneal_steps, self.transitions))
        self.updates += 1
        if self.updates % c.target_update_every == 0:
            tau = c.target_tau
            for name, value in self.params.items():
                self.target[name] = tau * value + (1.0 - tau) * self.target[name] \
                    if tau < 1.0 else value.copy()
        self.last_loss = loss
        return loss

    # --- the agent interface ------------------------------------------------------------------

    @property
    def epsilon(self) -> float:
        c = self.config
        fraction = min(1.0, self.transitions / c.exploration_steps)
        return c.epsilon + fraction * (c.epsilon_min - c.epsilon)

    def act(self, rows, states, explore: bool = True) -> np.ndarray:
        """Epsilon-greedy on Q; two uniforms per row whatever is chosen (ties at random)."""
        q = self.q_values(states)
        u = self.rng.random((q.shape[0], 2))
        return epsilon_greedy(q, np.arange(q.shape[0]), self.epsilon if explore else 0.0, u)

    def learn(self, batch) -> None:
        """Stores the batch's transitions, then takes the gradient steps now due."""
        states = np.asarray(batch.states, dtype=np.float64).reshape(-1, self.obs_size)
        next_states = np.asarray(batch.next_states, dtype=np.float64).reshape(-1,
                                                                               self.obs_size)
        if self.normalizer is not None:
            self.normalizer.update(next_states)
        store_and_train(self, state=states, action=batch.actions, reward=batch.rewards,
                        next_state=next_states, terminated=batch.terminated)

    # --- persistence: rl_core.checkpoint (format version, atomic, no pickle) ------------------

    def state_dict(self) -> dict:
        state = {f'param.{k}': v.copy() for k, v in self.params.items()}
        state.update({f'target.{k}': v.copy() for k, v in self.target.items()})
        state.update({f'adam.{k}': v.copy() for k, v in self.optimizer.state.items()})
        state.update(self.replay.state_dict())
        if self.normalizer is not None:
            state.update(self.normalizer.state_dict('obs_norm.'))
        state.update(algorithm=self.kind, config=self.config.as_dict(),
                     sizes=[self.obs_size, self.n_actions], rng=generator_state(self.rng),
                     adam_steps=self.optimizer.steps,
                     transitions=self.transitions, updates=self.updates,
                     episodes=self.episodes)
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict`; ValueError naming what does not fit (nothing changes)."""
        self.check_kind(state)
        sizes = [int(v) for v in state['sizes']]
        if sizes != [self.obs_size, self.n_actions]:
            raise ValueError(f'saved for {sizes[0]} observations x {sizes[1]} actions, this '
                             f'network has {self.obs_size} x {self.n_actions}')
        shapes = self.net.shapes()
        params = check_shapes(state, 'param.', shapes)
        target = check_shapes(state, 'target.', shapes)
        moments = check_shapes(state, 'adam.', {k: v.shape
                                                for k, v in self.optimizer.state.items()})
        self.replay.check_state(state)
        normalizer = restore_normalizer(self.normalizer, state)
        restore_generator(self.rng, state['rng'])
        self.normalizer = normalizer
        self.params, self.target = params, target
        self.optimizer.state.update(moments)
        self.optimizer.steps = int(state['adam_steps'])
        self.replay.load_state_dict(state)
        self.transitions = int(state['transitions'])
        self.updates = int(state['updates'])
        self.episodes = int(state['episodes'])

