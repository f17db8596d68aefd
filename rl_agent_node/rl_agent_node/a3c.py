"""The two roles of A3C over batches, with no ROS: workers that act and compute gradients, and
one learner that applies them (Mnih et al. 2016, asynchronous advantage actor-critic).

A worker keeps a local copy of the learner's parameters and their version. It appends each
row's transitions to that row's segment; a segment is complete after ``n_steps`` transitions
or at the end of its episode. After each batch the worker computes one gradient over all the
complete segments against its local parameters and queues it, stamped with their version.
The learner applies gradients as they come, one optimizer step each, and counts how many
versions behind its own each one was computed (its staleness). Between them only
:class:`Gradient` and ``(arrays, version)`` pass, so node adapters can carry them as flat
vectors (``actor_critic.flatten``).

The worker is an :class:`rl_agent_node.algorithm.Algorithm` (``a3c_worker`` in
``algorithms.py``): the agent node and the in-process rollout loop drive it like any other
agent, and a node adapter (``a3c_link.py``) carries its gradients and the learner's
parameters over ROS.

A state is an index of ``n_states`` (the config's ``inputs: one_hot``) or an observation
vector of ``n_states`` reals (``inputs: vector``); ``actor_critic.make_network`` is the
network either way, and nothing else here depends on which.
"""
from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass

import numpy as np

from rl_agent_node.actor_critic import (
    ActorCriticConfig, clip_by_global_norm, global_norm, make_network, make_optimizer,
    n_step_returns, parameter_problem, unflatten)
from rl_agent_node.algorithm import generator_state, restore_generator
from rl_agent_node.selection import sample_categorical
from rl_core import checkpoint
from rl_core.batches import Transitions
from rl_core.config import param

# Tags a worker's generator, so a worker and an env given the same seed draw different numbers.
WORKER_STREAM = 0xA3C
# The checkpoint kinds (rl_core.checkpoint) of the two roles.
LEARNER_KIND = 'a3c_learner'
WORKER_KIND = 'a3c_worker'


@dataclass(frozen=True)
class A3CWorkerConfig(ActorCriticConfig):
    """The agent node's parameters for ``algorithm: a3c_worker``: the network's, and where the
    learner is."""
    learner_namespace: str = param(
        '', 'Namespace of the A3C learner, whose a3c_parameters the worker follows and to '
            'whose a3c_gradients it sends (absolute, or relative to this node\'s namespace); '
            'empty: this node\'s own namespace.')


@dataclass(frozen=True)
class Gradient:
    """A worker's gradient: computed against parameters ``version`` over ``transitions``
    transitions (their mean loss), clipped by the worker."""
    version: int
    arrays: dict[str, np.ndarray]
    transitions: int


class GradientRejected(ValueError):
    """The learner refused a gradient; ``kind`` names the check it failed."""

    def __init__(self, kind: str, reason: str):
        super().__init__(reason)
        self.kind = kind


def _index_problem(name: str, values: list[int], size: int) -> str | None:
    if values and (min(values) < 0 or max(values) >= size):
        return f'{name} must lie in [0, {size}), got {min(values)}..{max(values)}'
    return None


class ActorCriticWorker:
    """Acts for its rows with a local copy of the parameters and turns their transitions into
    gradients. ``rows``: the rows it serves (None: any non-negative row, as the agent node
    numbers the rows of every env it follows). Randomness: one generator derived from
    ``seed``, one uniform per sampled row. ``n_states``: the network's input width (states
    of a one-hot network, reals of an observation vector)."""

    needs_model = False
    per_row = False
    kind = WORKER_KIND

    def __init__(self, config: ActorCriticConfig, n_states: int, n_actions: int, seed: int,
                 rows=None):
        if rows is not None:
            rows = tuple(int(r) for r in np.atleast_1d(rows))
            if not rows or len(set(rows)) != len(rows) or min(rows) < 0:
                raise ValueError(f'rows must be distinct non-negative numbers, got {rows}')
        self.config = config
        self.n_states, self.n_actions = n_states, n_actions
        self.rows = rows
        self.rng = np.random.default_rng([WORKER_STREAM, seed])
        self.network = make_network(config, n_states, n_actions)
        self.shapes = self.network.shapes
        self.params: dict[str, np.ndarray] | None = None
        self.version = -1                       # no parameters until the learner sends some
        self._segments: dict[int, list[tuple]] = {row: [] for row in rows or ()}
        self._queue: list[Gradient] = []
        self.transitions = 0                    # transitions turned into gradients
        self.last_stats: dict | None = None     # loss, entropy, value error, norm of the last

    @property
    def epsilon(self):
        return None

    def set_parameters(self, arrays, version: int, force: bool = False) -> bool:
        """Takes the learner's parameters if newer than the local ones (or, with ``force``,
        whatever their version: a learner restarted from an older save); returns whether."""
        if int(version) <= self.version and not force:
            return False
        problem = parameter_problem(arrays, self.shapes)
        if problem:
            raise ValueError(f'parameters version {version}: {problem}')
        self.params = {name: np.array(a, dtype=np.float64) for name, a in arrays.items()}
        self.version = int(version)
        return True

    def _require_parameters(self) -> None:
        if self.params is None:
            raise RuntimeError('the worker has no parameters yet: set_parameters() with the '
                               "learner's first")

    @property
    def ready(self) -> bool:
        """Whether it has parameters to act with (the learner's first have arrived)."""
        return self.params is not None

    def _rows_problem(self, rows: list[int]) -> str | None:
        if self.rows is None:
            return f'rows must be non-negative, got {min(rows)}' if rows and min(rows) < 0 \
                else None
        unknown = set(rows) - self._segments.keys()
        if unknown:
            return f'rows {sorted(unknown)} are not this worker\'s rows {list(self.rows)}'
        return None

    def act(self, rows, states, explore: bool = True) -> np.ndarray:
        """One action per row: sampled from pi, or (``explore=False``) the most probable one
        (the first on ties)."""
        self._require_parameters()
        rows = np.atleast_1d(np.asarray(rows, dtype=np.int64))
        states = self.network.states(states)
        problem = (self._rows_problem(rows.tolist())
                   or self.network.states_problem('states', states, rows.size))
        if problem:
            raise ValueError(problem)
        pi, _ = self.network.policy_and_values(self.params, states)
        if not explore:
            return pi.argmax(axis=1)
        return sample_categorical(pi, self.rng.random(rows.size))

    def learn(self, batch: Transitions) -> None:
        """Adds each row's transition to its segment and queues one gradient over the segments
        this completes (none if none). A bad batch raises ``ValueError`` and changes nothing."""
        self._require_parameters()
        n = len(batch)
        names = list(batch.__dataclass_fields__)
        columns = [getattr(batch, name) for name in names]
        if any(np.shape(column) != (n,) for name, column in zip(names, columns)
               if name not in ('states', 'next_states')):      # the network checks those
            raise ValueError(f'every column but the states needs shape ({n},), got '
                             f'{[np.shape(column) for column in columns]}')
        network = self.network
        problem = (network.states_problem('states', np.asarray(batch.states), n)
                   or network.states_problem('next_states', np.asarray(batch.next_states), n))
        if problem:
            raise ValueError(problem)
        # Python lists: the checks and the per-row loop below are cheaper on them.
        rows, states, actions, rewards, next_states, terminated, truncated = (
            column.tolist() for column in columns)
        problem = (self._rows_problem(rows)
                   or _index_problem('actions', actions, self.n_actions)
                   or (None if all(map(math.isfinite, rewards))
                       else 'rewards hold non-finite values'))
        if problem:
            raise ValueError(problem)
        complete = []
        for i, row in enumerate(rows):
            segment = self._segments.setdefault(row, [])
            segment.append((states[i], actions[i], rewards[i], next_states[i], terminated[i]))
            if len(segment) == self.config.n_steps or terminated[i] or truncated[i]:
                complete.append(segment)
                self._segments[row] = []
        if complete:
            self._queue.append(self._gradient(complete))

    def _gradient(self, segments: list[list[tuple]]) -> Gradient:
        c = self.config
        # Bootstrap from V(s_k) unless the segment ended on termination.
        _, ahead = self.network.policy_and_values(self.params,
                                                  [seg[-1][3] for seg in segments])
        states, actions, returns = [], [], []
        for segment, value_ahead in zip(segments, ahead):
            s, a, r, _, terminated = zip(*segment)
            states += s
            actions += a
            returns.append(n_step_returns(r, 0.0 if terminated[-1] else value_ahead,
                                          c.discount))
        loss, grads, stats = self.network.loss_and_gradients(
            self.params, states, actions, np.concatenate(returns), c.entropy_coef, c.value_coef)
        grads, norm = clip_by_global_norm(grads, c.max_grad_norm)
        self.transitions += len(states)
        self.last_stats = dict(stats, loss=loss, gradient_norm=norm)
        return Gradient(self.version, grads, len(states))

    def take_gradients(self) -> list[Gradient]:
        queued, self._queue = self._queue, []
        return queued

    def end_episodes(self, rows) -> None:
        """Nothing to do: a segment already ends with its episode's last transition."""

    def pending(self) -> dict[int, int]:
        """Transitions waiting in each row's unfinished segment."""
        return {row: len(segment) for row, segment in self._segments.items()}

    def snapshot(self) -> np.ndarray:
        """pi of every state (states x actions), for display."""
        self._require_parameters()
        return every_state(self.network, self.params)[0]

    def values(self) -> np.ndarray:
        """V of every state."""
        self._require_parameters()
        return every_state(self.network, self.params)[1]

    # --- the rest of the Algorithm protocol ----------------------------------------------------

    def table(self) -> np.ndarray:
        """The published snapshot: pi per state (its argmax is the greedy policy); uniform
        before the first parameters. No table over observation vectors: (0, actions)."""
        if self.config.inputs == 'vector':
            return np.zeros((0, self.n_actions))
        if self.params is None:
            return np.full((self.n_states, self.n_actions), 1.0 / self.n_actions)
        return self.snapshot()

    def counts(self):
        return None

    def state_dict(self) -> dict:
        """The local parameters, their version and the generator; unfinished segments are not
        kept (a resumed worker starts them afresh)."""
        state = {'version': int(self.version), 'rng': generator_state(self.rng),
                 'config': self.config.as_dict(), 'algorithm': self.kind,
                 'transitions': int(self.transitions)}
        if self.params is not None:
            state.update({f'param_{k}': v.copy() for k, v in self.params.items()})
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get('algorithm') != self.kind:
            raise ValueError(f'a {state.get("algorithm")} state, not {self.kind}')
        params = {k[len('param_'):]: np.asarray(v) for k, v in state.items()
                  if k.startswith('param_')}
        if params:
            problem = parameter_problem(params, self.shapes)
            if problem:
                raise ValueError(f'{problem} (hidden_units / use_bias differ?)')
        restore_generator(self.rng, state['rng'])
        if params:
            self.set_parameters(params, int(state['version']), force=True)
        self.transitions = int(state.get('transitions', 0))


class ActorCriticLearner:
    """Owns the parameters, their version (one more per applied gradient) and the optimizer's
    state; checks and applies workers' gradients and keeps their staleness statistics."""

    def __init__(self, config: ActorCriticConfig, n_states: int, n_actions: int, seed: int):
        self.config = config
        self.n_states, self.n_actions = n_states, n_actions
        self.network = make_network(config, n_states, n_actions)
        self.shapes = self.network.shapes
        self.params = self.network.init(np.random.default_rng(seed))
        self.version = 0
        self.transitions = 0                    # transitions of the applied gradients
        self.optimizer = make_optimizer(config, self.shapes)
        self.staleness_counts: Counter[int] = Counter()
        self.rejected: Counter[str] = Counter()

    def _problem(self, gradient) -> tuple[str, str] | None:
        if not isinstance(gradient, Gradient):
            return 'type', f'expected a Gradient, got {type(gradient).__name__}'
        version = gradient.version
        if not isinstance(version, (int, np.integer)) or isinstance(version, bool):
            return 'version', f'version {version!r} is not an integer'
        if not 0 <= version <= self.version:
            return 'version', (f'version {version} is outside the learner\'s versions '
                               f'0..{self.version}')
        lag = self.version - int(version)
        if self.config.max_staleness and lag > self.config.max_staleness:
            return 'stale', (f'computed {lag} versions behind the learner, more than '
                             f'max_staleness {self.config.max_staleness}')
        transitions = gradient.transitions
        if not isinstance(transitions, (int, np.integer)) or transitions < 1:
            return 'transitions', f'transitions {transitions!r} is not a positive integer'
        problem = parameter_problem(gradient.arrays, self.shapes)
        if problem:
            kind = 'non-finite' if 'non-finite' in problem else 'shape'
            return kind, problem
        norm = global_norm(gradient.arrays)
        if norm > self.config.max_gradient_norm_accepted:
            return 'norm', (f'global norm {norm:.6g} above max_gradient_norm_accepted '
                            f'{self.config.max_gradient_norm_accepted:g}')
        return None

    def check(self, gradient) -> str | None:
        """Why the gradient would be rejected, or None if it would be applied."""
        problem = self._problem(gradient)
        return problem[1] if problem else None

    def apply(self, gradient: Gradient) -> int:
        """One optimizer step with the gradient; returns its staleness (learner version minus
        the gradient's). A rejected gradient raises :class:`GradientRejected` (and is counted
        in ``rejected`` by kind) and changes nothing else."""
        problem = self._problem(gradient)
        if problem:
            self.rejected[problem[0]] += 1
            raise GradientRejected(*problem)
        staleness = self.version - int(gradient.version)
        self.optimizer.step(self.params, {name: np.asarray(a, dtype=np.float64)
                                          for name, a in gradient.arrays.items()})
        self.version += 1
        self.transitions += int(gradient.transitions)
        self.staleness_counts[staleness] += 1
        return staleness

    def apply_flat(self, version, transitions, vector) -> int:
        """:meth:`apply` for a gradient in its flat wire form (``actor_critic.flatten``); a
        vector of the wrong size is rejected as ``shape``."""
        try:
            arrays = unflatten(vector, self.shapes)
        except ValueError as exc:
            self.rejected['shape'] += 1
            raise GradientRejected('shape', str(exc)) from None
        return self.apply(Gradient(version, arrays, transitions))

    def reject(self, kind: str) -> None:
        """Counts a gradient refused before it could be checked here (say an unreadable
        message), so that every refusal is in ``rejected``."""
        self.rejected[kind] += 1

    def parameters(self) -> tuple[dict[str, np.ndarray], int]:
        """Copies of the parameters and their version."""
        return {name: a.copy() for name, a in self.params.items()}, self.version

    def staleness(self) -> dict:
        """Applied gradients: count, mean and max staleness, histogram {staleness: count}."""
        count = sum(self.staleness_counts.values())
        total = sum(lag * n for lag, n in self.staleness_counts.items())
        return {'count': count, 'mean': total / count if count else 0.0,
                'max': max(self.staleness_counts, default=0),
                'histogram': dict(sorted(self.staleness_counts.items()))}

    def policy(self) -> np.ndarray:
        """pi of every state (states x actions)."""
        return every_state(self.network, self.params)[0]

    def greedy_policy(self) -> np.ndarray:
        """The most probable action of every state (the first on ties)."""
        return self.policy().argmax(axis=1)

    # --- persistence: rl_core.checkpoint (format version, atomic, no pickle) ------------------

    def state_dict(self) -> dict:
        state = {f'param_{name}': a.copy() for name, a in self.params.items()}
        state.update({f'optimizer_{name}': a.copy() for name, a in self.optimizer.state.items()})
        state.update(optimizer=self.config.optimizer, config=self.config.as_dict(),
                     sizes=[self.n_states, self.n_actions], version=int(self.version),
                     transitions=int(self.transitions),
                     staleness={str(k): v for k, v in self.staleness_counts.items()},
                     rejected=dict(self.rejected))
        return state

    def save(self, path: str) -> None:
        checkpoint.save(path, LEARNER_KIND, self.state_dict())

    def load(self, path: str) -> None:
        """Restores a saved learner; a file that does not fit raises ``CheckpointError`` (a
        ``ValueError``) saying why, and leaves this learner as it was."""
        data = checkpoint.load(path, LEARNER_KIND)
        try:
            sizes = tuple(int(v) for v in data['sizes'])
            if sizes != (self.n_states, self.n_actions):
                raise checkpoint.CheckpointError(
                    f'{path}: saved for {sizes[0]} states x {sizes[1]} actions, this learner '
                    f'has {self.n_states} x {self.n_actions}')
            params = {k[len('param_'):]: v for k, v in data.items() if k.startswith('param_')}
            problem = parameter_problem(params, self.shapes)
            if problem:
                raise checkpoint.CheckpointError(f'{path}: {problem} (hidden_units / use_bias '
                                                 'differ?)')
            # Optimizer statistics carry over only between runs of the same optimizer.
            state = {name: np.zeros_like(a) for name, a in self.optimizer.state.items()}
            if data['optimizer'] == self.config.optimizer:
                state = {name: data[f'optimizer_{name}'].astype(np.float64) for name in state}
            version = int(data['version'])
            transitions = int(data['transitions'])
            staleness = Counter({int(k): int(v) for k, v in data['staleness'].items()})
            rejected = Counter({str(k): int(v) for k, v in data['rejected'].items()})
        except KeyError as exc:
            raise checkpoint.CheckpointError(f'{path}: learner checkpoint without {exc}') \
                from None
        self.params = {name: a.astype(np.float64) for name, a in params.items()}
        self.optimizer.state.update(state)
        self.version = version
        self.transitions = transitions
        self.staleness_counts = staleness
        self.rejected = rejected


def every_state(network, params) -> tuple[np.ndarray, np.ndarray]:
    """pi (states x actions) and V of every state of a one-hot network; ValueError for
    observation vectors, which have no such list."""
    if network.config.inputs == 'vector':
        raise ValueError('a network over observation vectors has no table of states')
    return network.policy_and_values(params, np.arange(network.n_inputs))


def staleness_buckets(histogram: dict[int, int], top: int = 8) -> dict[str, int]:
    """The histogram {staleness: count} as printed: each staleness below ``top`` that occurred
    on its own, every larger one only in the ``>=top`` bucket (there when any occurred)."""
    buckets = {str(lag): n for lag, n in sorted(histogram.items()) if lag < top}
    more = sum(n for lag, n in histogram.items() if lag >= top)
    if more:
        buckets[f'>={top}'] = more
    return buckets
