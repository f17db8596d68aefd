"""TD3 (Fujimoto et al. 2018) for ``Box`` actions, in numpy: a deterministic actor, twin
critics, target networks averaged in (Polyak), target policy smoothing and delayed actor
updates, on the replay buffer and MLPs of ``dqn`` / ``mlp``.

The actor squashes: mu(s) = tanh(net(s)) in [-1, 1]^k, mapped affinely onto the action bounds
(SB3's TD3 and SAC do the same), so every action sent lies inside the bounds and the critics
see actions in [-1, 1]. For a replayed minibatch,

    y = r + gamma (1 - terminated) min_j Q'_j(s', clip(mu'(s') + clip(noise, -c, c), -1, 1))
    critic loss = mean_j mean (Q_j(s, a) - y)^2
    actor loss  = -mean Q_1(s, mu(s))          (every ``policy_delay`` critic steps)

with noise ~ N(0, target_noise^2). Exploration adds N(0, action_noise^2) to mu(s) (clipped to
[-1, 1]); the first ``learning_starts`` transitions act uniformly at random, as SB3 does.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.actor_critic import clip_by_global_norm
from rl_agent_node.algorithm import agent_generator, generator_state, restore_generator
from rl_agent_node.mlp import ACTIVATIONS, MLP, Adam, DeepLearner, check_shapes
from rl_agent_node.replay import ReplayBuffer, store_and_train
from rl_core.config import ValidatedConfig, param

KIND = 'td3'


@dataclass(frozen=True)
class TD3Config(ValidatedConfig):
    learning_rate: float = param(1e-3, 'Adam step size of the actor and the critics.',
                                 low=0.0, high=1.0, low_open=True)
    discount: float = param(0.98, 'Discount factor gamma.', low=0.0, high=1.0)
    hidden_units: int = param(64, 'Units of every hidden layer.', low=1, high=4096)
    hidden_layers: int = param(2, 'Hidden layers of the actor and of each critic.',
                               low=1, high=8)
    activation: str = param('relu', 'Activation of the hidden layers.', choices=ACTIVATIONS)
    buffer_size: int = param(200_000, 'Transitions kept for replay.', low=1, high=10**7)
    batch_size: int = param(256, 'Transitions per gradient step.', low=1, high=65536)
    learning_starts: int = param(10_000, 'Transitions acted at random and stored before the '
                                         'first gradient step.', low=0, high=10**9)
    train_every: int = param(1, 'Transitions between rounds of gradient steps.',
                             low=1, high=10**6)
    gradient_steps: int = param(1, 'Critic gradient steps per round.', low=1, high=10**4)
    tau: float = param(0.005, 'Polyak weight of the target networks\' updates.',
                       low=0.0, high=1.0, low_open=True)
    policy_delay: int = param(2, 'Critic steps per actor step (and target update).',
                              low=1, high=1000)
    action_noise: float = param(0.1, 'Standard deviation of the exploration noise, in units '
                                     'of half the action range.', low=0.0, high=10.0)
    target_noise: float = param(0.2, 'Standard deviation of the target policy smoothing '
                                     'noise.', low=0.0, high=10.0)
    noise_clip: float = param(0.5, 'The smoothing noise is clipped to +- this.',
                              low=0.0, high=10.0)
    max_grad_norm: float = param(0.0, 'Clip each gradient to this global L2 norm; 0 does not '
                                      'clip.', low=0.0, high=1e6)


class TD3(DeepLearner):
    """The agent interface of ``algorithm.py``; ``actions`` a pair (low, high) of finite
    bounds."""

    kind = KIND

    def __init__(self, config: TD3Config, obs_size: int, actions,
                 seed: int | np.random.Generator = 0):
        self.config = c = config
        if np.ndim(actions) == 0:
            raise ValueError('td3 needs Box actions (a pair of bounds)')
        self.low, self.high = (np.asarray(b, dtype=np.float64).ravel() for b in actions)
        if self.low.shape != self.high.shape or not np.all(np.isfinite(self.low)) \
                or not np.all(np.isfinite(self.high)) or not np.all(self.low < self.high):
            raise ValueError(f'td3 needs finite bounds low < high, got {self.low}, '
                             f'{self.high}')
        self.obs_size, self.n_actions = int(obs_size), self.low.size
        self.rng = seed if isinstance(seed, np.random.Generator) else agent_generator(seed)
        hidden = (c.hidden_units,) * c.hidden_layers
        self.actor = MLP((self.obs_size,) + hidden + (self.n_actions,), c.activation, 'actor')
        self.critics = [MLP((self.obs_size + self.n_actions,) + hidden + (1,), c.activation,
                            f'critic{j}') for j in (1, 2)]
        self.params = self.actor.init(self.rng)
        for critic in self.critics:
            self.params.update(critic.init(self.rng))
        self.target = {k: v.copy() for k, v in self.params.items()}
        shapes = {k: v.shape for k, v in self.params.items()}
        self.actor_optimizer = Adam({k: s for k, s in shapes.items() if k.startswith('actor')},
                                    c.learning_rate)
        self.critic_optimizer = Adam({k: s for k, s in shapes.items()
                                      if k.startswith('critic')}, c.learning_rate)
        self.replay = ReplayBuffer(c.buffer_size, self.obs_size, (self.n_actions,), np.float64)
        self.transitions = self.updates = self.episodes = 0

    # --- actions in [-1, 1] and in the env's bounds ------------------------------------------------

    def to_env(self, u: np.ndarray) -> np.ndarray:
        return self.low + 0.5 * (u + 1.0) * (self.high - self.low)

    def from_env(self, actions) -> np.ndarray:
        a = np.asarray(actions, dtype=np.float64).reshape(-1, self.n_actions)
        return np.clip(2.0 * (a - self.low) / (self.high - self.low) - 1.0, -1.0, 1.0)

    def policy(self, params, x):
        """mu(x) in [-1, 1] and what its backward pass needs."""
        out, activity = self.actor.forward(params, x)
        return np.tanh(out), activity

    def q(self, params, j: int, x, u):
        return self.critics[j].forward(params, np.concatenate([x, u], axis=1))

    # --- losses ---------------------------------------------------------------------------------

    def targets(self, rewards, next_states, terminated) -> np.ndarray:
        c = self.config
        u, _ = self.policy(self.target, next_states)
        noise = np.clip(c.target_noise * self.rng.standard_normal(u.shape),
                        -c.noise_clip, c.noise_clip)
        u = np.clip(u + noise, -1.0, 1.0)
        ahead = np.minimum(self.q(self.target, 0, next_states, u)[0][:, 0],
                           self.q(self.target, 1, next_states, u)[0][:, 0])
        return rewards + np.where(terminated, 0.0, c.discount * ahead)

    def critic_loss_and_gradients(self, x, u, y, params=None):
        params = self.params if params is None else params
        loss, grads = 0.0, {}
        for j, critic in enumerate(self.critics):
            q, activity = self.q(params, j, x, u)
            error = q[:, 0] - y
            loss += float(np.mean(error ** 2))
            grads.update(critic.backward(params, activity, (2.0 * error / y.size)[:, None]))
        return loss, grads

    def actor_loss_and_gradients(self, x, params=None):
        params = self.params if params is None else params
        u, actor_activity = self.policy(params, x)
        q, activity = self.q(params, 0, x, u)
        n = x.shape[0]
        _, d_input = self.critics[0].backward_to_input(params, activity,
                                                       np.full((n, 1), -1.0 / n))
        d_u = d_input[:, self.obs_size:]
        return -float(np.mean(q)), self.actor.backward(params, actor_activity,
                                                       d_u * (1.0 - u * u))

    def gradient_step(self) -> None:
        c = self.config
        r = self.replay.sample(self.rng, c.batch_size)
        x = r['state']
        y = self.targets(r['reward'], r['next_state'], r['terminated'])
        _, grads = self.critic_loss_and_gradients(x, r['action'], y)
        self.critic_optimizer.step(self.params, clip_by_global_norm(grads, c.max_grad_norm)[0])
        self.updates += 1
        if self.updates % c.policy_delay:
            return
        _, grads = self.actor_loss_and_gradients(x)
        self.actor_optimizer.step(self.params, clip_by_global_norm(grads, c.max_grad_norm)[0])
        for name, value in self.params.items():
            self.target[name] = c.tau * value + (1.0 - c.tau) * self.target[name]

    # --- the agent interface ------------------------------------------------------------------

    def act(self, rows, states, explore: bool = True) -> np.ndarray:
        x = np.asarray(states, dtype=np.float64).reshape(-1, self.obs_size)
        if explore and self.transitions < self.config.learning_starts:
            u = self.rng.uniform(-1.0, 1.0, (x.shape[0], self.n_actions))
        else:
            u, _ = self.policy(self.params, x)
            if explore:
                u = np.clip(u + self.config.action_noise
                            * self.rng.standard_normal(u.shape), -1.0, 1.0)
        return self.to_env(u)

    def learn(self, batch) -> None:
        states = np.asarray(batch.states, dtype=np.float64).reshape(-1, self.obs_size)
        next_states = np.asarray(batch.next_states, np.float64).reshape(-1, self.obs_size)
        actions = self.from_env(batch.actions)
        store_and_train(self, state=states, action=actions, reward=batch.rewards,
                        next_state=next_states, terminated=batch.terminated)

    # --- persistence: rl_core.checkpoint (format version, atomic, no pickle) ------------------

    def state_dict(self) -> dict:
        state = {f'param.{k}': v.copy() for k, v in self.params.items()}
        state.update({f'target.{k}': v.copy() for k, v in self.target.items()})
        for role, optimizer in (('actor', self.actor_optimizer),
                                ('critic', self.critic_optimizer)):
            state.update({f'adam_{role}.{k}': v.copy() for k, v in optimizer.state.items()})
            state[f'adam_{role}_steps'] = optimizer.steps
        state.update(self.replay.state_dict())
        state.update(algorithm=self.kind, config=self.config.as_dict(),
                     sizes=[self.obs_size, self.n_actions], rng=generator_state(self.rng),
                     transitions=self.transitions,
                     updates=self.updates, episodes=self.episodes)
        return state

    def load_state_dict(self, state: dict) -> None:
        self.check_kind(state)
        sizes = [int(v) for v in state['sizes']]
        if sizes != [self.obs_size, self.n_actions]:
            raise ValueError(f'saved for {sizes[0]} observations x {sizes[1]} action '
                             f'dimensions, this learner has {self.obs_size} x '
                             f'{self.n_actions}')
        shapes = {k: v.shape for k, v in self.params.items()}
        params = check_shapes(state, 'param.', shapes)
        target = check_shapes(state, 'target.', shapes)
        moments = {role: check_shapes(state, f'adam_{role}.',
                                      {k: v.shape for k, v in optimizer.state.items()})
                   for role, optimizer in (('actor', self.actor_optimizer),
                                           ('critic', self.critic_optimizer))}
        self.replay.check_state(state)
        restore_generator(self.rng, state['rng'])
        self.params, self.target = params, target
        for role, optimizer in (('actor', self.actor_optimizer),
                                ('critic', self.critic_optimizer)):
            optimizer.state.update(moments[role])
            optimizer.steps = int(state[f'adam_{role}_steps'])
        self.replay.load_state_dict(state)
        self.transitions = int(state['transitions'])
        self.updates = int(state['updates'])
        self.episodes = int(state['episodes'])

