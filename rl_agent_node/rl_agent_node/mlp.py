"""The dense networks of the deep learners (``dqn``, ``ppo``, ``a2c``, ``td3``) in numpy: a
multilayer perceptron with its exact backward pass, Adam, a running observation normaliser,
and the base class of the learners (what they share of the algorithm interface).

A one-hot input times a weight matrix is a row lookup (``one_hot_layers.py``); a real-valued
observation vector goes through the same affine map as a matrix product, so these layers are
the dense form of the tabular networks' layers. Parameters are a dict of arrays, as everywhere
in the agent node: a network named ``policy`` owns ``policy.w0, policy.b0, policy.w1, ...``, so
several networks share one dict, one optimizer and one global-norm clip
(``actor_critic.clip_by_global_norm``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_core import checkpoint

ACTIVATIONS = ('tanh', 'relu')


def orthogonal(rng: np.random.Generator, shape: tuple[int, int], gain: float) -> np.ndarray:
    """An (in, out) matrix with orthonormal rows or columns times ``gain`` (Saxe et al.
    2014), the initialisation of SB3's and CleanRL's PPO and DQN networks."""
    a = rng.standard_normal((max(shape), min(shape)))
    q, r = np.linalg.qr(a)
    q = q * np.sign(np.diag(r))          # a unique decomposition: the draw fixes the matrix
    return gain * (q if shape[0] >= shape[1] else q.T)


@dataclass(frozen=True)
class MLP:
    """Layer sizes (input, hidden..., output); hidden layers apply ``activation``, the output
    layer is affine."""
    sizes: tuple[int, ...]
    activation: str = 'tanh'
    name: str = 'net'

    def __post_init__(self):
        if len(self.sizes) < 2 or min(self.sizes) < 1:
            raise ValueError(f'an MLP needs an input and an output size, got {self.sizes}')
        if self.activation not in ACTIVATIONS:
            raise ValueError(f'activation must be one of {ACTIVATIONS}, got '
                             f'{self.activation!r}')

    @property
    def layers(self) -> int:
        return len(self.sizes) - 1

    def shapes(self) -> dict[str, tuple[int, ...]]:
        shapes = {}
        for i, (n_in, n_out) in enumerate(zip(self.sizes[:-1], self.sizes[1:])):
            shapes[f'{self.name}.w{i}'] = (n_in, n_out)
            shapes[f'{self.name}.b{i}'] = (n_out,)
        return shapes

    def init(self, rng: np.random.Generator, output_gain: float = 1.0,
             hidden_gain: float = np.sqrt(2.0)) -> dict[str, np.ndarray]:
        """Orthogonal weights (gain sqrt 2 on hidden layers, ``output_gain`` on the last),
        zero biases."""
        params = {}
        for i, (n_in, n_out) in enumerate(zip(self.sizes[:-1], self.sizes[1:])):
            gain = output_gain if i == self.layers - 1 else hidden_gain
            params[f'{self.name}.w{i}'] = orthogonal(rng, (n_in, n_out), gain)
            params[f'{self.name}.b{i}'] = np.zeros(n_out)
        return params

    def forward(self, params, x: np.ndarray) -> tuple[np.ndarray, list[np.ndarray]]:
        """Outputs (B, out) of inputs (B, in), and the layers' inputs for :meth:`backward`."""
        activity = [np.asarray(x, dtype=np.float64)]
        h = activity[0]
        for i in range(self.layers):
            h = h @ params[f'{self.name}.w{i}'] + params[f'{self.name}.b{i}']
            if i < self.layers - 1:
                h = np.tanh(h) if self.activation == 'tanh' else np.maximum(h, 0.0)
                activity.append(h)
        return h, activity

    def backward(self, params, activity: list[np.ndarray],
                 d_out: np.ndarray) -> dict[str, np.ndarray]:
        """The gradient of every parameter given the gradient ``d_out`` of the outputs."""
        return self.backward_to_input(params, activity, d_out, False)[0]

    def backward_to_input(self, params, activity: list[np.ndarray], d_out: np.ndarray,
                          to_input: bool = True):
        """(parameter gradients, the gradient of the inputs or None)."""
        grads = {}
        d = np.asarray(d_out, dtype=np.float64)
        for i in range(self.layers - 1, -1, -1):
            grads[f'{self.name}.w{i}'] = activity[i].T @ d
            grads[f'{self.name}.b{i}'] = d.sum(axis=0)
            if i or to_input:
                d = d @ params[f'{self.name}.w{i}'].T
            if i:
                h = activity[i]          # the activation's output: its derivative from it
                d = d * (1.0 - h * h) if self.activation == 'tanh' else d * (h > 0.0)
        return grads, (d if to_input else None)


class Adam:
    """Kingma & Ba 2015, with bias correction; ``state`` holds the moment arrays (what a
    checkpoint saves) and ``steps`` the step count."""

    def __init__(self, shapes: dict[str, tuple[int, ...]], learning_rate: float,
                 beta1: float = 0.9, beta2: float = 0.999, eps: float = 1e-8):
        self.learning_rate, self.beta1, self.beta2, self.eps = learning_rate, beta1, beta2, eps
        self.state = {f'{moment}.{name}': np.zeros(shape) for name, shape in shapes.items()
                      for moment in ('m', 'v')}
        self.steps = 0

    def step(self, params, grads, learning_rate: float | None = None) -> None:
        """One step on every parameter of ``grads`` (at ``learning_rate`` if given)."""
        self.steps += 1
        lr = self.learning_rate if learning_rate is None else learning_rate
        correction1 = 1.0 - self.beta1 ** self.steps
        correction2 = 1.0 - self.beta2 ** self.steps
        for name, grad in grads.items():
            m, v = self.state[f'm.{name}'], self.state[f'v.{name}']
            m *= self.beta1
            m += (1.0 - self.beta1) * grad
            v *= self.beta2
            v += (1.0 - self.beta2) * grad * grad
            params[name] -= lr * (m / correction1) / (np.sqrt(v / correction2) + self.eps)


def annealed(learning_rate: float, anneal_steps: int, transitions: int) -> float:
    """The step size falling linearly from ``learning_rate`` to 0 over ``anneal_steps``
    transitions (0: constant), as SB3's linear schedules."""
    if not anneal_steps:
        return learning_rate
    return learning_rate * max(0.0, 1.0 - transitions / anneal_steps)


class RunningMeanStd:
    """Mean and variance of everything seen so far, merged a batch at a time (Chan et al.'s
    parallel update, as SB3's VecNormalize), and inputs normalised by them."""

    def __init__(self, shape: tuple[int, ...], clip: float = 10.0):
        self.mean = np.zeros(shape)
        self.var = np.ones(shape)
        self.count = 0
        self.clip = clip

    def update(self, x: np.ndarray) -> None:
        x = np.asarray(x, dtype=np.float64)
        n = x.shape[0]
        if not n:
            return
        mean, var = x.mean(axis=0), x.var(axis=0)
        total = self.count + n
        delta = mean - self.mean
        self.mean = self.mean + delta * n / total
        self.var = (self.var * self.count + var * n
                    + delta * delta * self.count * n / total) / total
        self.count = total

    def normalize(self, x: np.ndarray) -> np.ndarray:
        return np.clip((x - self.mean) / np.sqrt(self.var + 1e-8), -self.clip, self.clip)

    def state_dict(self, prefix: str) -> dict:
        return {f'{prefix}mean': self.mean.copy(), f'{prefix}var': self.var.copy(),
                f'{prefix}count': int(self.count)}

    def load_state_dict(self, state: dict, prefix: str) -> None:
        mean = np.asarray(state[f'{prefix}mean'], dtype=np.float64)
        if mean.shape != self.mean.shape:
            raise ValueError(f'normaliser for shape {mean.shape}, this one is '
                             f'{self.mean.shape}')
        self.mean, self.var = mean.copy(), np.asarray(state[f'{prefix}var'], np.float64).copy()
        self.count = int(state[f'{prefix}count'])


def check_shapes(saved: dict, prefix: str, shapes: dict[str, tuple[int, ...]]) -> dict:
    """The arrays ``prefix + name`` of a saved state, one per shape, as float64 copies;
    ValueError naming the first that is missing or of another shape."""
    arrays = {}
    for name, shape in shapes.items():
        if prefix + name not in saved:
            raise ValueError(f'the saved state has no {prefix + name} (another network '
                             f'layout: hidden_units / hidden_layers differ?)')
        array = np.asarray(saved[prefix + name], dtype=np.float64)
        if array.shape != tuple(shape):
            raise ValueError(f'{prefix + name} has shape {array.shape}, this network '
                             f'needs {tuple(shape)}')
        arrays[name] = array.copy()
    return arrays


def restore_normalizer(normalizer: RunningMeanStd | None, state: dict,
                       prefix: str = 'obs_norm.') -> RunningMeanStd | None:
    """A fresh normaliser with the saved statistics (None without one); ValueError when the
    saved run normalised and this one does not, or the other way round."""
    if (normalizer is None) != (f'{prefix}mean' not in state):
        raise ValueError('normalize_observations differs from the saved run')
    if normalizer is None:
        return None
    restored = RunningMeanStd(normalizer.mean.shape, normalizer.clip)
    restored.load_state_dict(state, prefix)
    return restored


class DeepLearner:
    """What the deep learners share of the ``algorithm.Algorithm`` interface: one shared
    learner over every row, no table (the observation is continuous), checkpoints of
    :meth:`state_dict` through ``rl_core.checkpoint`` under the learner's ``kind``."""

    needs_model = False
    per_row = False
    kind = ''
    normalizer = None       # a RunningMeanStd of the observations, where the config asks for one

    @property
    def epsilon(self):
        return None

    def _inputs(self, observations) -> np.ndarray:
        """Observation rows as the network takes them (normalized, with a normalizer)."""
        x = np.asarray(observations, dtype=np.float64).reshape(-1, self.obs_size)
        return x if self.normalizer is None else self.normalizer.normalize(x)

    def end_episodes(self, rows) -> None:
        self.episodes += int(np.asarray(rows).shape[0])

    def table(self) -> np.ndarray:
        """No table over a continuous observation: an empty (0, actions) snapshot."""
        return np.zeros((0, self.n_actions))

    def counts(self):
        return None

    def check_kind(self, state: dict) -> None:
        if state.get('algorithm') != self.kind:
            raise ValueError(f'a {state.get("algorithm")} state, not {self.kind}')

    def save(self, path: str) -> None:
        checkpoint.save(path, self.kind, self.state_dict())

    def load(self, path: str) -> None:
        """Restores a saved learner; CheckpointError saying what does not fit, and this learner
        stays as it was."""
        try:
            self.load_state_dict(checkpoint.load(path, self.kind))
        except (KeyError, ValueError) as exc:
            raise checkpoint.CheckpointError(f'{path}: {exc}') from None
