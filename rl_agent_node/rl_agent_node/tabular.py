"""What the tabular learners share: batched updates in row order, step-size schedules,
epsilon-greedy acting, decay per episode, and checkpoint state.

The batch rule. A batch's targets are computed from the table as it was before the batch; the
rows are then applied in row order, Q <- Q + alpha_j (y_j - Q) for row j, so two rows of one
batch that update the same (s, a) compound exactly as two successive updates would (with the
second's target taken before the first was applied). With one row per batch this is the
textbook one-transition-at-a-time update. It vectorises: for the m rows j of one (s, a),

    Q_m = Q_0 prod_j (1 - alpha_j) + sum_j alpha_j y_j prod_{l > j} (1 - alpha_l),

computed with log-sums (so thousands of rows on one entry cost one pass), or, when every row has
the same alpha (the constant and decay schedules), with kept powers of 1 - alpha; entries updated
by a single row of the batch take the direct form Q + alpha (y - Q).

Step sizes (``learning_rate_schedule``): ``constant`` alpha (the survey's), ``decay`` (alpha
multiplied by ``learning_rate_decay`` after every training episode, floored at
``learning_rate_min``), or ``visits``: alpha = 1 / n(s, a)^omega for the n-th update of (s, a),
omega = ``learning_rate_exponent`` in (0.5, 1] (Even-Dar & Mansour 2003), never below
``learning_rate_min``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rl_agent_node.algorithm import agent_generator, generator_state, restore_generator
from rl_agent_node.selection import EpsilonGreedyConfig, epsilon_greedy
from rl_core.config import param

SCHEDULES = ('constant', 'decay', 'visits')
# exp() of this is 0 in float64: stands for log(0) so that sums stay finite.
_LOG_ZERO = -1000.0


@dataclass(frozen=True)
class TabularConfig(EpsilonGreedyConfig):
    """The parameters every tabular learner declares (same names, docs and ranges)."""
    learning_rate: float = param(0.1, 'Learning rate alpha of the update (with the decay '
                                      'schedule: its first value).',
                                 low=0.0, high=1.0, low_open=True)
    learning_rate_schedule: str = param(
        'constant', 'constant: alpha throughout; decay: alpha times learning_rate_decay after '
                    'every training episode; visits: 1 / n(s, a)^learning_rate_exponent for '
                    'the n-th update of (s, a).', choices=SCHEDULES)
    learning_rate_decay: float = param(
        1.0, 'Factor applied to alpha after every training episode (decay schedule).',
        low=0.0, high=1.0, low_open=True)
    learning_rate_min: float = param(0.01, 'Floor of the decayed or visit-count learning '
                                           'rate.', low=0.0, high=1.0)
    learning_rate_exponent: float = param(
        0.8, 'omega of the visits schedule alpha = 1 / n^omega; in (0.5, 1] the estimates '
             'converge (Even-Dar & Mansour 2003).', low=0.5, high=1.0, low_open=True)
    discount: float = param(0.99, 'Discount factor gamma.', low=0.0, high=1.0)
    initial_value: float = param(0.0, 'Initial value beta of every Q(s, a); large values are '
                                      'optimistic and encourage exploration.',
                                 low=-1e6, high=1e6)


def stable_order(index: np.ndarray, size: int) -> np.ndarray:
    """argsort(index, stable) for entries below ``size``: as 16-bit keys numpy radix-sorts,
    several times faster than its int64 sort."""
    if size < 1 << 15:
        return np.argsort(index.astype(np.int16), kind='stable')
    if size < 1 << 31:
        return np.argsort(index.astype(np.int32), kind='stable')
    return np.argsort(index, kind='stable')


# (base, base ** 0, base ** 1, ...) for the last constant step size: reused batch after batch.
_kept_powers: tuple = (None, np.ones(1))


def _powers(base: float, n: int) -> np.ndarray:
    """base ** 0 .. n (at least)."""
    global _kept_powers
    kept_base, powers = _kept_powers
    if kept_base != base or powers.shape[0] <= n:
        powers = np.power(base, np.arange(max(2 * n, 64) + 1))
        _kept_powers = (base, powers)
    return powers


def apply_in_row_order(table: np.ndarray, index: np.ndarray, targets: np.ndarray,
                       alphas: float | np.ndarray) -> None:
    """``table.flat[index[j]] <- Q + alphas[j] (targets[j] - Q)`` for j in row order (see the
    module docstring), in place. ``alphas`` is one step size per row, or one for them all
    (the constant and decay schedules: powers of 1 - alpha then stand for the log-sums)."""
    flat = table.reshape(-1)
    n = index.shape[0]
    constant = isinstance(alphas, float)
    if n == 1:
        flat[index] += alphas * (targets - flat[index])
        return
    order = stable_order(index, flat.shape[0])
    idx = index.take(order)
    first = np.empty(n, dtype=bool)
    first[0] = True
    np.not_equal(idx[1:], idx[:-1], out=first[1:])
    starts = first.nonzero()[0]
    y = targets.take(order)
    if starts.shape[0] == n:              # every entry once: the direct form
        flat[idx] += (alphas if constant else alphas.take(order)) * (y - flat[idx])
        return
    ends = np.empty_like(starts)
    ends[:-1] = starts[1:]
    ends[-1] = n
    sizes = ends - starts
    entries = idx.take(starts)
    if constant:
        # Row j of an entry updated m times keeps (1 - alpha)^(rows after it) of its step.
        a = alphas
        powers = _powers(1.0 - min(a, 1.0), n)
        after = np.repeat(ends - 1, sizes)
        after -= np.arange(n)
        weighted = (a * y) * powers.take(after)
        keep_all = powers.take(sizes)
    else:
        a = alphas.take(order)
        log_keep = np.log1p(-np.minimum(a, 1.0), out=np.full(n, _LOG_ZERO), where=a < 1.0)
        # suffix[j] = sum of log(1 - alpha_l) over the rows l >= j (of every entry).
        suffix = np.zeros(n + 1)
        np.cumsum(log_keep[::-1], out=suffix[n - 1::-1])
        after = suffix[1:] - np.repeat(suffix.take(ends), sizes)
        weighted = a * y * np.exp(after)
        keep_all = np.exp(suffix.take(starts) - suffix.take(ends))
    new = flat.take(entries) * keep_all + np.add.reduceat(weighted, starts)
    single = sizes == 1
    if single.any():                      # the direct form where one row touches the entry
        s = starts[single]
        q = flat.take(entries[single])
        new[single] = q + (a if constant else a[s]) * (y[s] - q)
    flat[entries] = new


class TabularLearner:
    """Base of the tabular learners: one table per ``table_names`` entry (states x actions),
    epsilon-greedy acting on :meth:`acting_values`, the step-size schedules and persistence.
    Subclasses implement :meth:`learn`."""

    needs_model = False
    per_row = False
    kind = 'tabular'
    table_names = ('q',)

    def __init__(self, config, n_states: int, n_actions: int,
                 seed: int | np.random.Generator = 0):
        self.config = config
        # A seed (the agent node's) or, for tests and studies, a generator to draw from.
        self.rng = seed if isinstance(seed, np.random.Generator) else agent_generator(seed)
        self.n_states, self.n_actions = int(n_states), int(n_actions)
        self.tables = {name: np.full((n_states, n_actions), config.initial_value,
                                     dtype=np.float64) for name in self.table_names}
        self.visits = np.zeros((n_states, n_actions), dtype=np.int64)
        self.epsilon = config.epsilon
        self.learning_rate = config.learning_rate
        self.episodes = 0

    @property
    def q(self) -> np.ndarray:
        return self.tables['q']

    @q.setter
    def q(self, value) -> None:
        self.tables['q'] = np.asarray(value, dtype=np.float64)

    # --- acting ----------------------------------------------------------------------------

    def acting_table(self) -> np.ndarray:
        """The values (states x actions) the policy is epsilon-greedy in."""
        return self.q

    def act(self, rows: np.ndarray, states: np.ndarray, explore: bool = True) -> np.ndarray:
        u = self.rng.random((states.shape[0], 2))
        return epsilon_greedy(self.acting_table(), states, self.epsilon if explore else 0.0, u)

    # --- step sizes --------------------------------------------------------------------------

    def step_sizes(self, index: np.ndarray,
                   visits: np.ndarray | None = None) -> float | np.ndarray:
        """alpha for each row's update of flat entry ``index`` (in row order; one float when
        the schedule gives every row of the batch the same), counting the
        visits in ``visits`` (default :attr:`visits`; a learner with several tables passes
        the counts of the table it updates); call once per batch, before applying it."""
        counts = (self.visits if visits is None else visits).reshape(-1)
        if self.config.learning_rate_schedule != 'visits':
            counts += np.bincount(index, minlength=counts.shape[0])
            return float(self.learning_rate)   # one alpha for the whole batch
        if index.shape[0] == 1:
            counts[index] += 1
            n = counts[index].astype(np.float64)
        else:
            order = stable_order(index, counts.shape[0])
            idx = index.take(order)
            first = np.ones(idx.shape[0], dtype=bool)
            first[1:] = idx[1:] != idx[:-1]
            start = np.maximum.accumulate(np.where(first, np.arange(idx.shape[0]), 0))
            rank = np.arange(idx.shape[0]) - start
            n = np.empty(idx.shape[0])
            n[order] = counts.take(idx) + rank + 1
            counts += np.bincount(index, minlength=counts.shape[0])
        table = self._visit_rates(int(n.max()))
        return table.take(n.astype(np.int64))

    def _visit_rates(self, n_max: int) -> np.ndarray:
        """max(learning_rate_min, n^-omega) for n = 0 .. at least n_max, computed once with
        Python's pow: numpy's vectorised power differs from it in the last bit for some n,
        and a batch and a single row must take the very same step."""
        table = getattr(self, '_rates', None)
        if table is None or table.shape[0] <= n_max:
            size = max(1024, 2 * n_max + 1)
            omega, floor = self.config.learning_rate_exponent, self.config.learning_rate_min
            table = np.array([1.0] + [max(floor, float(n) ** -omega) for n in range(1, size)])
            self._rates = table
        return table

    # --- episodes ----------------------------------------------------------------------------

    def end_episodes(self, rows: np.ndarray) -> None:
        """epsilon (and alpha under the decay schedule) decay once per ended episode."""
        m = int(np.asarray(rows).shape[0])
        if m == 0:
            return
        c = self.config
        self.episodes += m
        self.epsilon = max(c.epsilon_min, self.epsilon * c.epsilon_decay ** m)
        if c.learning_rate_schedule == 'decay':
            self.learning_rate = max(c.learning_rate_min,
                                     self.learning_rate * c.learning_rate_decay ** m)

    # --- what observers see --------------------------------------------------------------------

    def table(self) -> np.ndarray:
        return self.acting_table().copy()

    def counts(self) -> np.ndarray:
        return self.visits

    def greedy_policy(self) -> np.ndarray:
        """First-index argmax per state (deterministic, for display and exact evaluation)."""
        return self.table().argmax(axis=1)

    # --- persistence ---------------------------------------------------------------------------

    def state_dict(self) -> dict:
        state = {f'table_{name}': t.copy() for name, t in self.tables.items()}
        state.update(visits=self.visits.copy(), epsilon=float(self.epsilon),
                     learning_rate=float(self.learning_rate), episodes=int(self.episodes),
                     rng=generator_state(self.rng), config=self.config.as_dict(),
                     algorithm=self.kind)
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get('algorithm', self.kind) != self.kind:
            raise ValueError(f'a {state.get("algorithm")} state, not {self.kind}')
        for name in self.table_names:
            table = state.get(f'table_{name}')
            if table is None:
                raise ValueError(f'no table {name!r} in the saved state')
            if table.shape != (self.n_states, self.n_actions):
                raise ValueError(f'table shape {table.shape}, the env needs '
                                 f'{(self.n_states, self.n_actions)}')
            self.tables[name] = np.asarray(table, dtype=np.float64).copy()
        if 'visits' in state:
            self.visits = np.asarray(state['visits'], dtype=np.int64).copy()
        self.epsilon = float(state['epsilon'])
        self.learning_rate = float(state.get('learning_rate', self.learning_rate))
        self.episodes = int(state.get('episodes', 0))
        if 'rng' in state:
            restore_generator(self.rng, state['rng'])
