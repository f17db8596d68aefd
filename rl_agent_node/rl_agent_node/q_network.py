"""A Q-network, the survey's section 2.3, in numpy: one-hot state -> (hidden ReLU layer) ->
one Q-value per action, trained by SGD on the squared TD error.

    loss = mean over the minibatch of (y - Q(s, a))^2,   y = r + gamma max_a' Q_target(s', a')

with the bootstrap dropped when s' is terminal (kept on truncation), and ``Q_target`` the
online network itself unless a target network is switched on. The target is a constant of the
step (semi-gradient, as in DQN). Without a hidden layer and without biases a one-hot input
selects one weight per (s, a), so an SGD step of size eta is exactly a Q-table update with
alpha = 2 eta: the survey's network differs from its Q-table only by the random start.

One ``rng`` drives everything random: the initial weights, exploration, tie-breaking and replay
sampling, so a seed reproduces a run exactly, in process or through the nodes.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.algorithm import agent_generator, generator_state, restore_generator
from rl_agent_node.one_hot_layers import head, head_gradient, hidden_gradients, hidden_layer
from rl_agent_node.selection import EpsilonGreedyConfig, epsilon_greedy
from rl_core.batches import Transitions
from rl_core.config import param


@dataclass(frozen=True)
class QNetworkConfig(EpsilonGreedyConfig):
    learning_rate: float = param(0.1, 'SGD step size on the loss mean (y - Q(s, a))^2.',
                                 low=0.0, high=10.0, low_open=True)
    discount: float = param(0.99, 'Discount factor gamma.', low=0.0, high=1.0)
    hidden_units: int = param(0, "Units of one hidden ReLU layer; 0 maps the one-hot state "
                                 "straight to the Q-values (the survey's network).",
                              low=0, high=4096)
    use_bias: bool = param(False, 'Give every layer a bias. A bias is shared by all states, '
                                  "so the network generalises across them (the survey's "
                                  'network has none).')
    init_scale: float = param(0.01, 'Output weights start uniform in [0, init_scale) as in '
                                    'the survey; hidden weights use Glorot-uniform.',
                              low=0.0, high=10.0)
    replay_capacity: int = param(0, 'Transitions kept for experience replay; 0 learns from '
                                    'each transition once, as it arrives.', low=0, high=10**7)
    batch_size: int = param(32, 'Transitions per SGD step with replay (sampled uniformly, '
                                'once the buffer holds that many).', low=1, high=65536)
    target_update_every: int = param(
        0, 'SGD steps between copies of the network into a target network that computes '
           'the bootstrap; 0 uses no target network.', low=0, high=10**9)


class QNetwork:
    """The network, its optional target copy and replay buffer, and epsilon-greedy acting.
    A batch of transitions is learned one row at a time, in row order (each row's SGD step
    sees the previous ones)."""

    needs_model = False
    per_row = False
    kind = 'q_network'

    def __init__(self, config: QNetworkConfig, n_states: int, n_actions: int,
                 seed: int | np.random.Generator = 0):
        self.config = config
        # A seed (the agent node's) or, for tests and studies, a generator to draw from.
        self.rng = seed if isinstance(seed, np.random.Generator) else agent_generator(seed)
        self.n_states, self.n_actions = n_states, n_actions
        self.params = self._initial_params()
        self.target = {k: v.copy() for k, v in self.params.items()}
        self.epsilon = config.epsilon
        self.episodes = 0
        self.updates = 0
        capacity = config.replay_capacity
        self.replay = {'state': np.zeros(capacity, np.int64),
                       'action': np.zeros(capacity, np.int64),
                       'reward': np.zeros(capacity), 'next_state': np.zeros(capacity, np.int64),
                       'terminated': np.zeros(capacity, bool)}
        self.replay_size = 0
        self.replay_next = 0

    def _initial_params(self) -> dict[str, np.ndarray]:
        c, n_s, n_a = self.config, self.n_states, self.n_actions
        params = {}
        width = n_s
        if c.hidden_units:
            limit = np.sqrt(6.0 / (n_s + c.hidden_units))
            params['w_hidden'] = self.rng.uniform(-limit, limit, (n_s, c.hidden_units))
            if c.use_bias:
                params['b_hidden'] = np.zeros(c.hidden_units)
            width = c.hidden_units
        params['w_out'] = self.rng.uniform(0.0, c.init_scale, (width, n_a))
        if c.use_bias:
            params['b_out'] = np.zeros(n_a)
        return params

    # --- the network ------------------------------------------------------------------------

    def _forward(self, params, states: np.ndarray):
        """Q-values (B, A) of one-hot ``states`` (B,), and the hidden activity for backprop."""
        pre, hidden = hidden_layer(params, states)
        return head(params, states, hidden, 'w_out', 'b_out'), (pre, hidden)

    def q_values(self, states, target: bool = False) -> np.ndarray:
        states = np.atleast_1d(np.asarray(states, dtype=np.int64))
        return self._forward(self.target if target else self.params, states)[0]

    @property
    def q(self) -> np.ndarray:
        """Q-values of every state (states x actions), as a Q-table snapshot."""
        return self.q_values(np.arange(self.n_states))

    def targets(self, rewards, next_states, terminated) -> np.ndarray:
        """y = r + gamma max_a' Q(s', a'), by the target network when there is one."""
        use_target = self.config.target_update_every > 0
        ahead = self.q_values(next_states, target=use_target).max(axis=1)
        return np.asarray(rewards, float) + np.where(
            terminated, 0.0, self.config.discount * ahead)

    def loss_and_gradients(self, states, actions, targets, params=None):
        """The minibatch loss and its exact gradient with respect to every parameter."""
        params = self.params if params is None else params
        states = np.asarray(states, dtype=np.int64)
        actions = np.asarray(actions, dtype=np.int64)
        q, (pre, hidden) = self._forward(params, states)
        rows = np.arange(states.size)
        error = np.asarray(targets, float) - q[rows, actions]
        loss = float(np.mean(error ** 2))
        d_q = np.zeros_like(q)
        d_q[rows, actions] = -2.0 * error / states.size
        grads = {'w_out': head_gradient(params, states, hidden, 'w_out', d_q)}
        if 'b_out' in params:
            grads['b_out'] = d_q.sum(axis=0)
        if hidden is not None:
            grads.update(hidden_gradients(params, states, pre, d_q @ params['w_out'].T))
        return loss, grads

    def sgd_step(self, states, actions, targets) -> float:
        loss, grads = self.loss_and_gradients(states, actions, targets)
        for name, grad in grads.items():
            self.params[name] -= self.config.learning_rate * grad
        self.updates += 1
        every = self.config.target_update_every
        if every and self.updates % every == 0:
            self.target = {k: v.copy() for k, v in self.params.items()}
        return loss

    # --- the agent interface ------------------------------------------------------------------

    def act(self, rows: np.ndarray, states: np.ndarray, explore: bool = True) -> np.ndarray:
        u = self.rng.random((states.shape[0], 2))
        return epsilon_greedy(self.q, states, self.epsilon if explore else 0.0, u)

    def learn(self, batch: Transitions) -> np.ndarray:
        """Learns from each row in turn (directly, or by a replayed minibatch); returns each
        row's target y, computed just before its step."""
        targets = np.empty(len(batch))
        for j, (s, a, r, s2, term) in enumerate(zip(
                batch.states.tolist(), batch.actions.tolist(), batch.rewards.tolist(),
                batch.next_states.tolist(), batch.terminated.tolist())):
            y = self.targets([r], [s2], [term])
            targets[j] = y[0]
            if not self.config.replay_capacity:
                self.sgd_step([s], [a], y)
                continue
            self._remember(s, a, r, s2, term)
            if self.replay_size >= self.config.batch_size:
                pick = self.rng.integers(self.replay_size, size=self.config.batch_size)
                m = self.replay
                self.sgd_step(m['state'][pick], m['action'][pick], self.targets(
                    m['reward'][pick], m['next_state'][pick], m['terminated'][pick]))
        return targets

    def end_episodes(self, rows) -> None:
        m = int(np.asarray(rows).shape[0])
        self.episodes += m
        self.epsilon = max(self.config.epsilon_min, self.epsilon * self.config.epsilon_decay ** m)

    def table(self) -> np.ndarray:
        return self.q

    def counts(self):
        return None

    def _remember(self, state, action, reward, next_state, terminated) -> None:
        i = self.replay_next
        for key, value in (('state', state), ('action', action), ('reward', reward),
                           ('next_state', next_state), ('terminated', terminated)):
            self.replay[key][i] = value
        self.replay_next = (i + 1) % self.config.replay_capacity
        self.replay_size = min(self.replay_size + 1, self.config.replay_capacity)

    def greedy_policy(self) -> np.ndarray:
        return self.q.argmax(axis=1)

    # --- persistence without pickle (the replay buffer is not saved) ---------------------------

    def state_dict(self) -> dict:
        state = {f'param_{k}': v.copy() for k, v in self.params.items()}
        state.update({f'target_{k}': v.copy() for k, v in self.target.items()})
        state.update(epsilon=float(self.epsilon), episodes=int(self.episodes),
                     updates=int(self.updates), rng=generator_state(self.rng),
                     config=self.config.as_dict(), algorithm=self.kind)
        return state

    def load_state_dict(self, state: dict) -> None:
        for prefix, store in (('param_', self.params), ('target_', self.target)):
            saved = {k[len(prefix):] for k in state if k.startswith(prefix)}
            if saved != set(store):
                raise ValueError(f'layers {sorted(saved)}, this network has {sorted(store)} '
                                 f'(hidden_units / use_bias differ)')
            for name in store:
                if state[prefix + name].shape != store[name].shape:
                    raise ValueError(f'{name} has shape {state[prefix + name].shape}, this '
                                     f'network needs {store[name].shape}')
                store[name] = np.asarray(state[prefix + name], dtype=np.float64).copy()
        self.epsilon = float(state['epsilon'])
        self.episodes = int(state['episodes'])
        self.updates = int(state['updates'])
        if 'rng' in state:
            restore_generator(self.rng, state['rng'])
