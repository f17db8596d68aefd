"""PPO (Schulman et al. 2017) on real-valued observation vectors, in numpy, and ``a2c``, its
synchronous advantage actor-critic special case.

Two MLPs, a policy and a value V. The policy is categorical over ``Discrete`` actions (logits
out of the network) or a diagonal Gaussian over ``Box`` actions (means out of the network, one
state-independent learned log standard deviation per dimension). Transitions are gathered for
``n_steps`` batch steps of every row (the batch of N envs), then

    delta_t = r_t + gamma (1 - terminated_t) V(s'_t) - V(s_t)
    A_t     = delta_t + gamma lambda (1 - done_t) A_{t+1}       (GAE(lambda), per row)
    R_t     = A_t + V(s_t)

and ``n_epochs`` passes over the rollout in shuffled minibatches minimise

    loss = -mean min(rho A, clip(rho, 1 - eps, 1 + eps) A) + value_coef mean (R - V(s))^2
           - entropy_coef mean H(pi(.|s)),           rho = pi(a|s) / pi_old(a|s)

with A normalised per minibatch (optional), Adam and a global-norm gradient clip. Each
transition bootstraps from its own next state, so a truncated episode keeps V(s') and a
terminated one drops it, wherever the rollout cuts them. pi_old, V(s) and V(s') are computed at
the start of the update with the parameters that acted during the whole rollout.

Action bounds (``Box``) are handled as SB3's PPO does by default: the Gaussian sample is
clipped to the bounds when sent to the env, and the unclipped sample is what the policy's
likelihood is computed on (the learner keeps each row's last sample for that). Squashing
instead (tanh of the sample, SB3's ``squash_output`` and SAC's choice) keeps every sample
inside the bounds but changes the likelihood by the tanh's Jacobian; it is not used here.

``a2c`` is the same learner with one gradient step over the whole rollout per update: at the
rollout's own parameters rho = 1, where the clipped surrogate's gradient is exactly the policy
gradient -A grad log pi, so the clip never acts (A2C of Mnih et al. 2016, synchronous).

Observation normalisation (optional) folds each rollout's observations into the running
statistics at the start of its update, so acting within a rollout and pi_old use the same
statistics. One generator drives initial weights, sampling and minibatch shuffling.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.actor_critic import clip_by_global_norm, log_softmax
from rl_agent_node.algorithm import agent_generator, generator_state, restore_generator
from rl_agent_node.mlp import (
    ACTIVATIONS, MLP, Adam, DeepLearner, RunningMeanStd, annealed, check_shapes,
    restore_normalizer)
from rl_agent_node.selection import sample_categorical
from rl_core.config import ValidatedConfig, param

LOG_2PI = float(np.log(2.0 * np.pi))


@dataclass(frozen=True)
class PPOConfig(ValidatedConfig):
    learning_rate: float = param(3e-4, 'Adam step size.', low=0.0, high=1.0, low_open=True)
    anneal_steps: int = param(0, 'Transitions over which the step size falls linearly to 0; '
                                 '0 keeps it constant.', low=0, high=10**10)
    discount: float = param(0.99, 'Discount factor gamma.', low=0.0, high=1.0)
    gae_lambda: float = param(0.95, 'GAE lambda: 0 is the one-step TD advantage, 1 the '
                                    'Monte Carlo one.', low=0.0, high=1.0)
    n_steps: int = param(128, 'Batch steps of every row gathered per update.',
                         low=1, high=10**6)
    n_epochs: int = param(10, 'Passes over the rollout per update.', low=1, high=1000)
    batch_size: int = param(64, 'Transitions per minibatch; 0 takes the whole rollout.',
                            low=0, high=10**7)
    clip_range: float = param(0.2, 'Clip epsilon of the probability ratio.',
                              low=0.0, high=10.0, low_open=True)
    entropy_coef: float = param(0.0, 'Weight of the entropy bonus.', low=0.0, high=100.0)
    value_coef: float = param(0.5, 'Weight of the squared value error (R - V)^2.',
                              low=0.0, high=100.0)
    max_grad_norm: float = param(0.5, 'Clip the gradient to this global L2 norm; 0 does not '
                                      'clip.', low=0.0, high=1e6)
    normalize_advantages: bool = param(True, 'Normalise the advantages of each minibatch to '
                                             'mean 0 and standard deviation 1.')
    normalize_observations: bool = param(False, 'Normalise observations by their running mean '
                                                'and standard deviation (clipped to +-10).')
    reward_scale: float = param(1.0, 'Rewards are multiplied by this before learning.',
                                low=0.0, high=1e6, low_open=True)
    hidden_units: int = param(64, 'Units of every hidden layer.', low=1, high=4096)
    hidden_layers: int = param(2, 'Hidden layers of the policy and of the value network.',
                               low=1, high=8)
    activation: str = param('tanh', 'Activation of the hidden layers.', choices=ACTIVATIONS)
    log_std_init: float = param(0.0, 'Initial log standard deviation of a Gaussian policy.',
                                low=-20.0, high=5.0)


@dataclass(frozen=True)
class A2CConfig(PPOConfig):
    """PPO's parameters with A2C's defaults (SB3's, but Adam): five steps a row, one gradient
    step over the whole rollout, Monte Carlo advantages within it."""
    learning_rate: float = param(7e-4, 'Adam step size.', low=0.0, high=1.0, low_open=True)
    gae_lambda: float = param(1.0, 'GAE lambda: 0 is the one-step TD advantage, 1 the '
                                   'n-step return one (A2C).', low=0.0, high=1.0)
    n_steps: int = param(5, 'Batch steps of every row gathered per update.',
                         low=1, high=10**6)
    n_epochs: int = param(1, 'Passes over the rollout per update: 1 is A2C (more would make '
                             'it PPO).', low=1, high=1)
    batch_size: int = param(0, '0: one step over the whole rollout (A2C).', low=0, high=0)
    normalize_advantages: bool = param(False, 'Normalise the advantages of each update to '
                                              'mean 0 and standard deviation 1.')


class PPO(DeepLearner):
    """The agent interface of ``algorithm.py`` over observation vectors. ``actions``: an int
    (``Discrete(n)``) or a pair (low, high) of arrays (``Box``)."""

    kind = 'ppo'

    def __init__(self, config: PPOConfig, obs_size: int, actions,
                 seed: int | np.random.Generator = 0):
        self.config = c = config
        self.obs_size = int(obs_size)
        self.rng = seed if isinstance(seed, np.random.Generator) else agent_generator(seed)
        if np.ndim(actions) == 0:
            self.continuous, self.n_actions = False, int(actions)
            self.low = self.high = None
        else:
            low, high = (np.asarray(b, dtype=np.float64).ravel() for b in actions)
            if low.shape != high.shape or not np.all(low <= high):
                raise ValueError(f'action bounds low {low} and high {high} do not fit')
            self.continuous, self.n_actions, self.low, self.high = True, low.size, low, high
        hidden = (c.hidden_units,) * c.hidden_layers
        self.policy = MLP((self.obs_size,) + hidden + (self.n_actions,), c.activation,
                          'policy')
        self.value = MLP((self.obs_size,) + hidden + (1,), c.activation, 'value')
        # SB3's gains: small policy outputs (a near-uniform start), unit value outputs.
        self.params = {**self.policy.init(self.rng, 0.01), **self.value.init(self.rng, 1.0)}
        if self.continuous:
            self.params['log_std'] = np.full(self.n_actions, c.log_std_init)
        self.optimizer = Adam({k: v.shape for k, v in self.params.items()}, c.learning_rate,
                              eps=1e-5)
        self.normalizer = RunningMeanStd((self.obs_size,)) if c.normalize_observations \
            else None
        self._rollout: list[tuple] = []     # (rows, states, actions, rewards, next, term, trunc)
        self._rollout_size = 0
        self._rollout_rows: set[int] = set()
        self._last_sample: dict[int, np.ndarray] = {}   # a Box row's unclipped last action
        self.transitions = 0
        self.updates = 0            # gradient steps
        self.episodes = 0
        self.last_stats: dict | None = None

    # --- the networks ---------------------------------------------------------------------------

    def values(self, observations, params=None) -> np.ndarray:
        params = self.params if params is None else params
        return self.value.forward(params, self._inputs(observations))[0][:, 0]

    def _log_prob(self, params, out: np.ndarray, actions: np.ndarray):
        """log pi(a|s) (B,), the entropy (B,) and what the backward pass needs, from the policy
        network's outputs."""
        rows = np.arange(out.shape[0])
        if not self.continuous:
            log_pi = log_softmax(out)
            entropy = -(np.exp(log_pi) * log_pi).sum(axis=1)
            return log_pi[rows, actions], entropy, log_pi
        log_std = params['log_std']
        z = (actions - out) / np.exp(log_std)
        log_p = (-0.5 * z * z - log_std - 0.5 * LOG_2PI).sum(axis=1)
        entropy = np.full(out.shape[0], float(np.sum(log_std)) + 0.5 * self.n_actions
                          * (1.0 + LOG_2PI))
        return log_p, entropy, z

    def log_prob(self, observations, actions, params=None) -> np.ndarray:
        params = self.params if params is None else params
        out = self.policy.forward(params, self._inputs(observations))[0]
        return self._log_prob(params, out, self._action_array(actions))[0]

    def _action_array(self, actions) -> np.ndarray:
        if self.continuous:
            return np.asarray(actions, dtype=np.float64).reshape(-1, self.n_actions)
        return np.asarray(actions, dtype=np.int64).ravel()

    def loss_and_gradients(self, x, actions, old_log_prob, advantages, returns, params=None):
        """The minibatch loss (module docstring; ``x`` the network inputs, advantages as given)
        and its exact gradient with respect to every parameter."""
        c = self.config
        params = self.params if params is None else params
        n = x.shape[0]
        out, policy_activity = self.policy.forward(params, x)
        values, value_activity = self.value.forward(params, x)
        values = values[:, 0]
        log_p, entropy, aux = self._log_prob(params, out, actions)
        ratio = np.exp(log_p - old_log_prob)
        unclipped = ratio * advantages
        clipped = np.clip(ratio, 1.0 - c.clip_range, 1.0 + c.clip_range) * advantages
        value_error = returns - values
        loss = float(-np.mean(np.minimum(unclipped, clipped))
                     + c.value_coef * np.mean(value_error ** 2)
                     - c.entropy_coef * np.mean(entropy))
        # The minimum's gradient flows through rho only where the unclipped term is the one.
        d_log_p = np.where(unclipped <= clipped, -unclipped, 0.0) / n
        d_entropy = -c.entropy_coef / n
        grads = {}
        if self.continuous:
            z, std = aux, np.exp(params['log_std'])
            d_out = d_log_p[:, None] * z / std
            grads['log_std'] = (d_log_p[:, None] * (z * z - 1.0)).sum(axis=0) + d_entropy * n
        else:
            log_pi = aux
            pi = np.exp(log_pi)
            d_out = -d_log_p[:, None] * pi
            d_out[np.arange(n), actions] += d_log_p
            d_out += d_entropy * (-pi * (log_pi + entropy[:, None]))
        grads.update(self.policy.backward(params, policy_activity, d_out))
        d_values = -2.0 * c.value_coef * value_error / n
        grads.update(self.value.backward(params, value_activity, d_values[:, None]))
        clip_fraction = float(np.mean(np.abs(ratio - 1.0) > c.clip_range))
        return loss, grads, {'entropy': float(np.mean(entropy)), 'clip_fraction': clip_fraction,
                             'value_error': float(np.mean(value_error ** 2))}

    # --- the agent interface ------------------------------------------------------------------

    def act(self, rows, states, explore: bool = True) -> np.ndarray:
        """Sampled actions (``explore``) or the most likely ones; Box actions within bounds."""
        out = self.policy.forward(self.params, self._inputs(states))[0]
        if not self.continuous:
            if not explore:
                return out.argmax(axis=1)
            return sample_categorical(np.exp(log_softmax(out)), self.rng.random(out.shape[0]))
        if not explore:
            return np.clip(out, self.low, self.high)
        sample = out + np.exp(self.params['log_std']) * self.rng.standard_normal(out.shape)
        for row, action in zip(np.atleast_1d(rows).tolist(), sample):
            self._last_sample[row] = action
        return np.clip(sample, self.low, self.high)

    def learn(self, batch) -> None:
        """Adds the batch to the rollout; updates once every row has ``n_steps`` in it."""
        actions = self._action_array(batch.actions)
        rows = np.asarray(batch.rows, dtype=np.int64)
        if self.continuous:     # the unclipped samples the env got clipped
            actions = np.array([self._last_sample.get(row, action)
                                for row, action in zip(rows.tolist(), actions)])
        self._rollout.append((rows, np.asarray(batch.states, dtype=np.float64),
                              actions, np.asarray(batch.rewards, dtype=np.float64),
                              np.asarray(batch.next_states, dtype=np.float64),
                              np.asarray(batch.terminated, bool),
                              np.asarray(batch.truncated, bool)))
        self._rollout_size += rows.size
        self._rollout_rows.update(rows.tolist())
        self.transitions += rows.size
        if self._rollout_size >= self.config.n_steps * len(self._rollout_rows):
            self.update()

    def advantages(self, rows, rewards, values, next_values, terminated, truncated):
        """GAE(lambda) per row, backwards in time (rows interleave in arrival order)."""
        c = self.config
        delta = rewards + c.discount * np.where(terminated, 0.0, next_values) - values
        done = (terminated | truncated).tolist()
        advantages = np.empty_like(delta)
        ahead: dict[int, float] = {}
        for i in range(delta.size - 1, -1, -1):
            row = int(rows[i])
            running = delta[i] + (0.0 if done[i] else
                                  c.discount * c.gae_lambda * ahead.get(row, 0.0))
            advantages[i] = ahead[row] = running
        return advantages

    def update(self) -> None:
        """PPO's epochs over the gathered rollout, which is then cleared."""
        c = self.config
        rows, states, actions, rewards, next_states, terminated, truncated = (
            np.concatenate(column) for column in zip(*self._rollout))
        self._rollout, self._rollout_size, self._rollout_rows = [], 0, set()
        if self.normalizer is not None:
            self.normalizer.update(states)
        x = self._inputs(states)
        values = self.values(states)
        advantages = self.advantages(rows, rewards * c.reward_scale, values,
                                     self.values(next_states), terminated, truncated)
        returns = advantages + values
        old_log_prob = self.log_prob(states, actions)
        n = rows.size
        size = c.batch_size or n
        learning_rate = annealed(c.learning_rate, c.anneal_steps, self.transitions)
        stats = []
        for _ in range(c.n_epochs):
            order = self.rng.permutation(n)
            for start in range(0, n, size):
                pick = order[start:start + size]
                adv = advantages[pick]
                if c.normalize_advantages and pick.size > 1:
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                loss, grads, info = self.loss_and_gradients(
                    x[pick], actions[pick], old_log_prob[pick], adv, returns[pick])
                grads, norm = clip_by_global_norm(grads, c.max_grad_norm)
                self.optimizer.step(self.params, grads, learning_rate)
                self.updates += 1
                stats.append(dict(info, loss=loss, gradient_norm=norm))
        self.last_stats = {key: float(np.mean([s[key] for s in stats])) for key in stats[0]}

    # --- persistence: rl_core.checkpoint (format version, atomic, no pickle) ------------------
    # Saved between updates: a rollout in progress is not kept (a resumed run starts afresh).

    def state_dict(self) -> dict:
        state = {f'param.{k}': v.copy() for k, v in self.params.items()}
        state.update({f'adam.{k}': v.copy() for k, v in self.optimizer.state.items()})
        if self.normalizer is not None:
            state.update(self.normalizer.state_dict('obs_norm.'))
        state.update(algorithm=self.kind, config=self.config.as_dict(),
                     sizes=[self.obs_size, self.n_actions], continuous=self.continuous,
                     rng=generator_state(self.rng), adam_steps=self.optimizer.steps,
                     transitions=self.transitions, updates=self.updates,
                     episodes=self.episodes)
        return state

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict`; ValueError naming what does not fit (nothing changes)."""
        self.check_kind(state)
        sizes = [int(v) for v in state['sizes']]
        if sizes != [self.obs_size, self.n_actions] \
                or bool(state['continuous']) != self.continuous:
            kind = 'Box' if state['continuous'] else 'Discrete'
            raise ValueError(f'saved for {sizes[0]} observations and {kind} actions of size '
                             f'{sizes[1]}, this learner has {self.obs_size} and '
                             f'{"Box" if self.continuous else "Discrete"} of {self.n_actions}')
        params = check_shapes(state, 'param.', {k: v.shape for k, v in self.params.items()})
        moments = check_shapes(state, 'adam.', {k: v.shape
                                                for k, v in self.optimizer.state.items()})
        normalizer = restore_normalizer(self.normalizer, state)
        restore_generator(self.rng, state['rng'])
        self.normalizer = normalizer
        self.params = params
        self.optimizer.state.update(moments)
        self.optimizer.steps = int(state['adam_steps'])
        self.transitions = int(state['transitions'])
        self.updates = int(state['updates'])
        self.episodes = int(state['episodes'])
        self._rollout, self._rollout_size, self._rollout_rows = [], 0, set()
        self._last_sample = {}



class A2C(PPO):
    """PPO with :class:`A2CConfig`: one policy-gradient step per rollout."""
    kind = 'a2c'
