"""The replay buffer of the off-policy deep learners (``dqn``, ``td3``): the newest
``capacity`` transitions as arrays, sampled uniformly, saved and restored as arrays."""
from __future__ import annotations

import numpy as np

COLUMNS = ('state', 'action', 'reward', 'next_state', 'terminated')


class ReplayBuffer:
    def __init__(self, capacity: int, obs_size: int, action_shape: tuple[int, ...] = (),
                 action_dtype=np.int64):
        self.capacity = int(capacity)
        self.columns = {'state': np.zeros((capacity, obs_size)),
                        'action': np.zeros((capacity,) + tuple(action_shape), action_dtype),
                        'reward': np.zeros(capacity),
                        'next_state': np.zeros((capacity, obs_size)),
                        'terminated': np.zeros(capacity, bool)}
        self.size = 0
        self.next = 0           # where the next transition goes (the oldest once full)

    def add(self, **values) -> None:
        """One array per column, the rows in arrival order (the oldest are overwritten)."""
        n = int(np.shape(values['reward'])[0])
        keep = min(n, self.capacity)
        where = (self.next + n - keep + np.arange(keep)) % self.capacity
        for name in COLUMNS:
            self.columns[name][where] = np.asarray(values[name])[n - keep:]
        self.next = (self.next + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
        pick = rng.integers(self.size, size=n)
        return {name: column[pick] for name, column in self.columns.items()}

    def state_dict(self, prefix: str = 'replay.') -> dict:
        state = {f'{prefix}{k}': v[:self.size].copy() for k, v in self.columns.items()}
        state[f'{prefix}next'] = int(self.next)
        return state

    def check_state(self, state: dict, prefix: str = 'replay.') -> int:
        """The size of a saved buffer; ValueError when it does not fit this one."""
        size = int(np.shape(state[f'{prefix}reward'])[0])
        if size > self.capacity:
            raise ValueError(f'{size} replayed transitions, buffer_size is {self.capacity}')
        for name, column in self.columns.items():
            if np.shape(state[f'{prefix}{name}']) != (size,) + column.shape[1:]:
                raise ValueError(f'{prefix}{name} has shape '
                                 f'{np.shape(state[f"{prefix}{name}"])}, this buffer needs '
                                 f'{(size,) + column.shape[1:]}')
        return size

    def load_state_dict(self, state: dict, prefix: str = 'replay.') -> None:
        size = self.check_state(state, prefix)
        for name, column in self.columns.items():
            column[:size] = state[f'{prefix}{name}']
        self.size = size
        self.next = int(state[f'{prefix}next']) % self.capacity


def rounds_due(before: int, after: int, every: int) -> int:
    """Multiples of ``every`` passed on the way from ``before`` to ``after`` transitions: the
    rounds of gradient steps due (SB3's ``train_freq``)."""
    return after // every - before // every


def store_and_train(learner, **transitions) -> None:
    """The off-policy cadence DQN and TD3 share: store a batch's transitions in
    ``learner.replay``, count them in ``learner.transitions``, and take the gradient steps
    now due (``gradient_steps`` every ``train_every`` transitions, once ``learning_starts``
    have come and the buffer holds a batch)."""
    c = learner.config
    learner.replay.add(**transitions)
    before = learner.transitions
    learner.transitions += len(transitions['state'])
    if learner.transitions < c.learning_starts or learner.replay.size < c.batch_size:
        return
    for _ in range(rounds_due(before, learner.transitions, c.train_every) * c.gradient_steps):
        learner.gradient_step()
