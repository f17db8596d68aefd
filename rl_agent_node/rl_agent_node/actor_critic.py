"""The actor-critic network of A3C (Mnih et al. 2016; the survey's "A3C Overview") in numpy.

One-hot state -> optional hidden ReLU layer (the shared body) -> two fully connected heads: a
softmax policy pi(a|s) and a value V(s). For a segment of transitions with n-step returns R_t
the loss, averaged over the transitions, is

    loss = mean_t [-A_t log pi(a_t|s_t) - entropy_coef H(pi(.|s_t)) + value_coef (R_t - V(s_t))^2]

with the advantage A_t = R_t - V(s_t) held constant (it weights the policy gradient; only the
value term trains V) and R_t a constant too (its bootstrap is not differentiated). The
gradients are exact (backprop written out; tests check them against finite differences).

With ``inputs: vector`` the observation is a ``Box`` vector of reals instead, and the network
is two MLPs of ``mlp.py`` (as PPO's and SB3's A2C's): a policy ``policy.w0, policy.b0, ...``
giving the logits and a value ``value.w0, ...`` giving V, with the same loss. Both forms sit
behind one interface (:func:`make_network`), which the A3C roles use.

Parameters are a dict of arrays. Their flat form, one float64 vector for a Float64MultiArray,
concatenates the C-order ravel of each array in the canonical order (:func:`parameter_order`):
those of ``PARAMETER_ORDER`` in that order, then the MLPs' by network, layer, weight first.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.mlp import ACTIVATIONS, MLP
from rl_agent_node.one_hot_layers import head, head_gradient, hidden_gradients, hidden_layer
from rl_core.config import ConfigError, ValidatedConfig, param

# The fixed order of the flat vector; absent arrays (no hidden layer, no biases) are skipped.
PARAMETER_ORDER = ('w_hidden', 'b_hidden', 'w_policy', 'b_policy', 'w_value', 'b_value')
# The MLP networks of ``inputs: vector``, in their flat order.
MLP_NETWORKS = ('policy', 'value')
OPTIMIZERS = ('rmsprop', 'sgd')
INPUTS = ('one_hot', 'vector')


@dataclass(frozen=True)
class ActorCriticConfig(ValidatedConfig):
    learning_rate: float = param(0.03, 'Step size of the learner\'s optimizer.',
                                 low=0.0, high=10.0, low_open=True)
    discount: float = param(0.99, 'Discount factor gamma of the n-step returns.',
                            low=0.0, high=1.0)
    n_steps: int = param(5, 'Transitions per segment (t_max of A3C): a row\'s segment is '
                             'learned from once it holds this many or its episode ended.',
                         low=1, high=10_000)
    entropy_coef: float = param(0.02, 'Weight beta of the entropy bonus that keeps the '
                                      'policy exploring.', low=0.0, high=100.0)
    value_coef: float = param(0.5, 'Weight of the squared value error (R - V)^2.',
                              low=0.0, high=100.0)
    max_grad_norm: float = param(1.0, 'A worker scales its gradient down to this global L2 '
                                      'norm when above it; 0 does not clip.',
                                 low=0.0, high=1e6)
    inputs: str = param('one_hot', "'one_hot': the observation is a state index (of n_states); "
                                   "'vector': a Box observation of n_states reals, through an "
                                   "MLP policy and an MLP value.", choices=INPUTS)
    hidden_units: int = param(0, 'Units of every hidden layer; 0: none (one-hot inputs: the '
                                 'state straight to both heads, tabular; vector inputs: '
                                 'linear in the observation).', low=0, high=4096)
    hidden_layers: int = param(1, 'Hidden layers of each MLP (vector inputs); one-hot networks '
                                  'have one shared ReLU layer at most.', low=1, high=8)
    activation: str = param('tanh', 'Activation of the MLPs\' hidden layers (vector inputs).',
                            choices=ACTIVATIONS)
    use_bias: bool = param(False, 'Give every layer a bias. A bias is shared by all states, '
                                  'so the network generalises across them.')
    init_scale: float = param(0.01, 'Head weights start uniform in [-init_scale, '
                                    'init_scale]; hidden weights use Glorot-uniform; biases 0.',
                              low=0.0, high=10.0)
    optimizer: str = param('rmsprop', "'rmsprop': RMSProp with statistics shared by all "
                                      "workers, kept by the learner (Mnih et al. 2016); "
                                      "'sgd': plain gradient steps.", choices=OPTIMIZERS)
    rmsprop_decay: float = param(0.99, 'RMSProp decay alpha of the mean squared gradient.',
                                 low=0.0, high=1.0, high_open=True)
    rmsprop_eps: float = param(1e-4, 'RMSProp epsilon, added under the square root.',
                               low=0.0, high=10.0, low_open=True)
    max_gradient_norm_accepted: float = param(
        1e3, 'The learner rejects a gradient whose global L2 norm exceeds this (a corrupt or '
             'diverged worker).', low=0.0, high=1e12, low_open=True)
    max_staleness: int = param(0, 'The learner rejects a gradient computed more than this '
                                  'many versions behind its own; 0 accepts any lag.',
                               low=0, high=10**9)

    def validate(self) -> None:
        if self.inputs == 'one_hot' and self.hidden_layers != 1:
            raise ConfigError('hidden_layers', f'{self.hidden_layers}: a one-hot network has '
                                               'one hidden layer at most (hidden_units 0: none)')
        if self.max_grad_norm > self.max_gradient_norm_accepted:
            raise ConfigError('max_gradient_norm_accepted',
                              f'{self.max_gradient_norm_accepted} is below max_grad_norm '
                              f'{self.max_grad_norm}: the learner would reject clipped '
                              'gradients')


# --- parameters ---------------------------------------------------------------------------------

def parameter_shapes(config: ActorCriticConfig, n_states: int,
                     n_actions: int) -> dict[str, tuple[int, ...]]:
    """The shape of every parameter array, in ``PARAMETER_ORDER``."""
    shapes = {}
    width = n_states
    if config.hidden_units:
        shapes['w_hidden'] = (n_states, config.hidden_units)
        if config.use_bias:
            shapes['b_hidden'] = (config.hidden_units,)
        width = config.hidden_units
    shapes['w_policy'] = (width, n_actions)
    if config.use_bias:
        shapes['b_policy'] = (n_actions,)
    shapes['w_value'] = (width, 1)
    if config.use_bias:
        shapes['b_value'] = (1,)
    return shapes


def parameter_count(shapes: dict[str, tuple[int, ...]]) -> int:
    """Values in the flat form of parameters of these shapes."""
    return sum(int(np.prod(shape, dtype=np.int64)) for shape in shapes.values())


def initial_parameters(config: ActorCriticConfig, n_states: int, n_actions: int,
                       rng: np.random.Generator) -> dict[str, np.ndarray]:
    params = {}
    for name, shape in parameter_shapes(config, n_states, n_actions).items():
        if name == 'w_hidden':
            limit = np.sqrt(6.0 / (shape[0] + shape[1]))
            params[name] = rng.uniform(-limit, limit, shape)
        elif name.startswith('w_'):
            params[name] = rng.uniform(-config.init_scale, config.init_scale, shape)
        else:
            params[name] = np.zeros(shape)
    return params


def _order_key(name: str) -> tuple:
    if name in PARAMETER_ORDER:
        return (0, PARAMETER_ORDER.index(name), 0)
    network, _, layer = name.partition('.')
    if network in MLP_NETWORKS and layer[:1] in ('w', 'b') and layer[1:].isdigit():
        return (1 + MLP_NETWORKS.index(network), int(layer[1:]), layer[0] == 'b')
    raise ValueError(f'unknown parameter array {name!r}')


def parameter_order(names) -> list[str]:
    """The names in the canonical order of the flat form; ValueError on an unknown name."""
    return sorted(names, key=_order_key)


def flatten(arrays: dict[str, np.ndarray]) -> np.ndarray:
    """One float64 vector: the arrays, in :func:`parameter_order`, each C-order."""
    return np.concatenate([np.asarray(arrays[name], dtype=np.float64).ravel()
                           for name in parameter_order(arrays)])


def unflatten(vector, shapes: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """The arrays of ``flatten``'s vector, given their shapes (see ``parameter_shapes``)."""
    vector = np.asarray(vector, dtype=np.float64)
    names = parameter_order(shapes)
    sizes = [int(np.prod(shapes[name], dtype=np.int64)) for name in names]
    if vector.ndim != 1 or vector.size != sum(sizes):
        raise ValueError(f'flat parameters have {vector.size} values, the shapes '
                         f'{ {n: tuple(shapes[n]) for n in names} } need {sum(sizes)}')
    arrays, start = {}, 0
    for name, size in zip(names, sizes):
        arrays[name] = vector[start:start + size].reshape(shapes[name]).copy()
        start += size
    return arrays


def global_norm(arrays: dict[str, np.ndarray]) -> float:
    return float(np.sqrt(sum(float(np.sum(np.square(a))) for a in arrays.values())))


def clip_by_global_norm(arrays: dict[str, np.ndarray],
                        max_norm: float) -> tuple[dict[str, np.ndarray], float]:
    """The arrays scaled together down to global norm ``max_norm`` when above it (0: never),
    and their norm before clipping."""
    norm = global_norm(arrays)
    if max_norm <= 0.0 or norm <= max_norm:
        return arrays, norm
    scale = max_norm / norm
    return {name: a * scale for name, a in arrays.items()}, norm


# --- the network --------------------------------------------------------------------------------

def _forward(params, states: np.ndarray):
    """Logits (B, A), values (B,) and the body's activity for backprop."""
    pre, body = hidden_layer(params, states)
    logits = head(params, states, body, 'w_policy', 'b_policy')
    values = head(params, states, body, 'w_value', 'b_value')[:, 0]
    return logits, values, (pre, body)


def log_softmax(logits: np.ndarray) -> np.ndarray:
    shifted = logits - logits.max(axis=1, keepdims=True)
    return shifted - np.log(np.exp(shifted).sum(axis=1, keepdims=True))


def policy_and_values(params, states) -> tuple[np.ndarray, np.ndarray]:
    """pi(.|s) (B, A) and V(s) (B,) of the given states."""
    states = np.atleast_1d(np.asarray(states, dtype=np.int64))
    logits, values, _ = _forward(params, states)
    return np.exp(log_softmax(logits)), values


def n_step_returns(rewards, bootstrap: float, discount: float) -> np.ndarray:
    """R_t = r_t + gamma R_{t+1} backwards over one row's segment, from R_k = ``bootstrap``:
    V(s_k) when the segment ends unfinished or truncated, 0 when it ends on termination."""
    rewards = np.asarray(rewards, dtype=np.float64)
    returns = np.empty_like(rewards)
    running = float(bootstrap)
    for t in range(rewards.size - 1, -1, -1):
        running = rewards[t] + discount * running
        returns[t] = running
    return returns


def loss_and_gradients(params, states, actions, returns, entropy_coef: float,
                       value_coef: float, advantages=None):
    """The loss (module docstring) of the transitions and its exact gradient.

    ``advantages`` default to ``returns - V(states)`` under ``params``; pass them to hold them
    fixed while ``params`` move (a finite-difference check does). Returns (loss, gradients,
    stats) with stats the mean entropy and mean squared value error."""
    states = np.asarray(states, dtype=np.int64)
    logits, values, (pre, body) = _forward(params, states)
    loss, d_logits, d_values, stats = output_loss(logits, values, actions, returns,
                                                  entropy_coef, value_coef, advantages)
    grads = {'w_policy': head_gradient(params, states, body, 'w_policy', d_logits),
             'w_value': head_gradient(params, states, body, 'w_value', d_values[:, None])}
    if 'b_policy' in params:
        grads['b_policy'] = d_logits.sum(axis=0)
        grads['b_value'] = np.array([d_values.sum()])
    if body is not None:
        grads.update(hidden_gradients(params, states, pre,
                                      d_logits @ params['w_policy'].T
                                      + d_values[:, None] @ params['w_value'].T))
    grads = {name: grads[name] for name in PARAMETER_ORDER if name in grads}
    return loss, grads, stats


def output_loss(logits, values, actions, returns, entropy_coef: float, value_coef: float,
                advantages=None):
    """The loss of the module docstring from the network's outputs, and its gradient with
    respect to them: (loss, d logits (B, A), d values (B,), stats)."""
    actions = np.asarray(actions, dtype=np.int64)
    returns = np.asarray(returns, dtype=np.float64)
    n = actions.size
    log_pi = log_softmax(logits)
    pi = np.exp(log_pi)
    rows = np.arange(n)
    entropy = -(pi * log_pi).sum(axis=1)
    value_error = returns - values
    advantages = value_error if advantages is None else np.asarray(advantages, np.float64)
    loss = float(np.mean(-advantages * log_pi[rows, actions] - entropy_coef * entropy
                         + value_coef * value_error ** 2))
    # d(-log pi_a)/dz = pi - onehot(a);  dH/dz = -pi (log pi + H).
    d_logits = advantages[:, None] * pi
    d_logits[rows, actions] -= advantages
    d_logits += entropy_coef * pi * (log_pi + entropy[:, None])
    d_logits /= n
    d_values = -2.0 * value_coef * value_error / n
    stats = {'entropy': float(entropy.mean()), 'value_error': float(np.mean(value_error ** 2))}
    return loss, d_logits, d_values, stats


# --- the two networks behind one interface --------------------------------------------------------

class OneHotNetwork:
    """States are indices in [0, n_states): the module's functions above."""

    def __init__(self, config: ActorCriticConfig, n_states: int, n_actions: int):
        self.config, self.n_inputs, self.n_actions = config, n_states, n_actions
        self.shapes = parameter_shapes(config, n_states, n_actions)

    def init(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return initial_parameters(self.config, self.n_inputs, self.n_actions, rng)

    def describe(self) -> str:
        return f'{self.n_inputs} states x {self.n_actions} actions'

    def states(self, states) -> np.ndarray:
        return np.atleast_1d(np.asarray(states, dtype=np.int64))

    def states_problem(self, name: str, states: np.ndarray, n: int) -> str | None:
        """Why ``states`` are not ``n`` states of this network (None when they are)."""
        if states.shape != (n,):
            return f'{name} need shape ({n},), got {states.shape}'
        if n and (states.min() < 0 or states.max() >= self.n_inputs):
            return f'{name} must lie in [0, {self.n_inputs}), got {states.min()}..{states.max()}'
        return None

    def policy_and_values(self, params, states):
        return policy_and_values(params, states)

    def loss_and_gradients(self, params, states, actions, returns, entropy_coef, value_coef,
                           advantages=None):
        return loss_and_gradients(params, states, actions, returns, entropy_coef, value_coef,
                                  advantages)


class VectorNetwork:
    """States are observation vectors of n_inputs reals: an MLP policy (logits) and an MLP
    value, initialised as PPO's (orthogonal; output gains 0.01 and 1)."""

    def __init__(self, config: ActorCriticConfig, n_inputs: int, n_actions: int):
        self.config, self.n_inputs, self.n_actions = config, n_inputs, n_actions
        hidden = (config.hidden_units,) * config.hidden_layers if config.hidden_units else ()
        self.policy = MLP((n_inputs,) + hidden + (n_actions,), config.activation, 'policy')
        self.value = MLP((n_inputs,) + hidden + (1,), config.activation, 'value')
        shapes = {**self.policy.shapes(), **self.value.shapes()}
        self.shapes = {name: shapes[name] for name in parameter_order(shapes)}

    def init(self, rng: np.random.Generator) -> dict[str, np.ndarray]:
        return {**self.policy.init(rng, 0.01), **self.value.init(rng, 1.0)}

    def describe(self) -> str:
        hidden = self.policy.sizes[1:-1]
        return (f'observation vectors of {self.n_inputs} reals x {self.n_actions} actions '
                f'(MLPs, hidden layers {list(hidden)})')

    def states(self, states) -> np.ndarray:
        return np.atleast_2d(np.asarray(states, dtype=np.float64))

    def states_problem(self, name: str, states: np.ndarray, n: int) -> str | None:
        if states.shape != (n, self.n_inputs):
            return f'{name} need shape ({n}, {self.n_inputs}), got {states.shape}'
        if not np.all(np.isfinite(states)):
            return f'{name} hold non-finite values'
        return None

    def policy_and_values(self, params, states):
        x = self.states(states)
        logits = self.policy.forward(params, x)[0]
        return np.exp(log_softmax(logits)), self.value.forward(params, x)[0][:, 0]

    def loss_and_gradients(self, params, states, actions, returns, entropy_coef, value_coef,
                           advantages=None):
        x = self.states(states)
        logits, policy_activity = self.policy.forward(params, x)
        values, value_activity = self.value.forward(params, x)
        loss, d_logits, d_values, stats = output_loss(logits, values[:, 0], actions, returns,
                                                      entropy_coef, value_coef, advantages)
        grads = {**self.policy.backward(params, policy_activity, d_logits),
                 **self.value.backward(params, value_activity, d_values[:, None])}
        return loss, {name: grads[name] for name in self.shapes}, stats


def make_network(config: ActorCriticConfig, n_inputs: int, n_actions: int):
    """The network of ``config.inputs``: n_inputs states (one-hot) or reals (vector)."""
    cls = VectorNetwork if config.inputs == 'vector' else OneHotNetwork
    return cls(config, n_inputs, n_actions)


# --- optimizers ---------------------------------------------------------------------------------

class SGD:
    """theta <- theta - eta g."""

    def __init__(self, config: ActorCriticConfig, shapes):
        self.learning_rate = config.learning_rate
        self.state: dict[str, np.ndarray] = {}

    def step(self, params, grads) -> None:
        for name, grad in grads.items():
            params[name] -= self.learning_rate * grad


class SharedRMSProp:
    """Mnih et al. 2016, section 4: g <- alpha g + (1 - alpha) grad^2 and
    theta <- theta - eta grad / sqrt(g + eps), the statistics g shared by all workers because
    only the learner that applies their gradients keeps them."""

    def __init__(self, config: ActorCriticConfig, shapes):
        self.learning_rate = config.learning_rate
        self.decay, self.eps = config.rmsprop_decay, config.rmsprop_eps
        self.state = {name: np.zeros(shape) for name, shape in shapes.items()}

    def step(self, params, grads) -> None:
        for name, grad in grads.items():
            mean_square = self.state[name]
            mean_square *= self.decay
            mean_square += (1.0 - self.decay) * grad ** 2
            params[name] -= self.learning_rate * grad / np.sqrt(mean_square + self.eps)


def make_optimizer(config: ActorCriticConfig, shapes):
    return {'rmsprop': SharedRMSProp, 'sgd': SGD}[config.optimizer](config, shapes)


def parameter_problem(arrays, shapes) -> str | None:
    """Why ``arrays`` cannot stand for parameters (or their gradient) of these shapes: missing
    or extra arrays, a wrong shape, a non-numeric or non-finite value; None when they can."""
    if not isinstance(arrays, dict):
        return f'expected a dict of arrays, got {type(arrays).__name__}'
    if set(arrays) != set(shapes):
        return f'arrays {sorted(arrays)}, the network has {sorted(shapes)}'
    for name in parameter_order(shapes):
        array = arrays[name]
        if not isinstance(array, np.ndarray) or array.dtype.kind not in 'fiu':
            return f'{name} is not a numeric array'
        if array.shape != tuple(shapes[name]):
            return f'{name} has shape {array.shape}, the network needs {tuple(shapes[name])}'
        if not np.all(np.isfinite(array)):
            return f'{name} holds non-finite values (NaN or infinity)'
    return None
