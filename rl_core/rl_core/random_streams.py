"""Per-step random draws for many independent runs, each from its own generator.

A run that draws ``generator.random(shape)`` once per step gets exactly the numbers that
``generator.random((B,) + shape)`` returns in one call (NumPy fills arrays in order from the same
stream; the same holds for ``standard_normal``). So a batch of thousands of runs can fetch its
draws a block of steps at a time, and every run still sees the numbers it would see alone, one
call per step, as in an env node or an agent node. That is what keeps the vectorised
experiments and the node processes on the same random streams.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

KINDS = ('random', 'standard_normal')


class BlockDraws:
    """Hands out one ``(runs,) + shape`` array of draws per step.

    ``block`` steps are drawn ahead per generator (1: exactly one call per step, so the
    generator is never advanced beyond what was used; larger only pays off for batches).
    """

    def __init__(self, generators: Sequence[np.random.Generator], shape: tuple[int, ...] = (),
                 kind: str = 'random', block: int = 1):
        if kind not in KINDS:
            raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')
        if block < 1:
            raise ValueError(f'block must be at least 1, got {block}')
        self.generators = list(generators)
        self.shape = tuple(shape)
        self.kind = kind
        self.block = block
        self._buffer = None
        self._next = 0

    def next(self) -> np.ndarray:
        if self._buffer is None or self._next == self.block:
            size = (self.block,) + self.shape
            # (block, runs) + shape: one step's draws for every run are one contiguous slice.
            self._buffer = np.stack([getattr(g, self.kind)(size) for g in self.generators],
                                    axis=1)
            self._next = 0
        out = self._buffer[self._next]
        self._next += 1
        return out


class UniformTape:
    """Per-run streams of draws that runs read at different rates (rejection sampling, envs
    stepped a subset of rows at a time).

    Run r reads ``getattr(generators[r], kind)()`` values strictly in order; a buffer of
    upcoming values per run lets a whole batch read them with array indexing. What a run reads
    does not depend on the buffer size nor on the other runs.
    """

    def __init__(self, generators: Sequence[np.random.Generator], capacity: int = 4096,
                 kind: str = 'random'):
        if kind not in KINDS:
            raise ValueError(f'kind must be one of {KINDS}, got {kind!r}')
        self.generators = list(generators)
        self.capacity = int(capacity)
        self.kind = kind
        self._buffer = np.stack([self._draw(g, self.capacity) for g in self.generators]) \
            if self.generators else np.zeros((0, self.capacity))
        self._next = np.zeros(len(self.generators), dtype=np.int64)

    def _draw(self, generator: np.random.Generator, count: int,
              out: np.ndarray | None = None) -> np.ndarray:
        return getattr(generator, self.kind)(count, out=out)

    def reserve(self, need: int) -> None:
        """Makes at least ``need`` unread values available to every run."""
        if need > self.capacity:
            raise ValueError(f'cannot reserve {need} values with capacity {self.capacity}')
        low = np.flatnonzero(self._next > self.capacity - need)
        if low.shape[0] == 0:
            return
        capacity = self.capacity
        for r in low.tolist():
            used = int(self._next[r])
            row = self._buffer[r]
            row[:capacity - used] = row[used:]        # the unread values move to the front
            self._draw(self.generators[r], used, out=row[capacity - used:])
        self._next[low] = 0

    def peek(self, rows: np.ndarray, offsets: np.ndarray) -> np.ndarray:
        """The values ``offsets`` ahead of each row's next unread one (after reserve)."""
        return self._buffer[rows, self._next[rows] + offsets]

    def advance(self, counts: np.ndarray) -> None:
        """Marks ``counts[r]`` values of run r as read."""
        self._next += counts

    def take(self, rows: np.ndarray, width: int = 1) -> np.ndarray:
        """The next ``width`` values of each of ``rows`` (distinct runs), marked read:
        shape (len(rows), width)."""
        self.reserve(width)
        start = self._next[rows]
        flat = rows * self.capacity + start   # 1-D take: far cheaper than 2-D fancy indexing
        if width == 1:
            out = self._buffer.ravel().take(flat)[:, None]
        else:
            out = self._buffer.ravel().take(flat[:, None] + np.arange(width))
        self._next[rows] = start + width
        return out

    def take_one(self, row: int) -> float:
        """The next value of run ``row``, marked read (the single-row form of :meth:`take`)."""
        n = self._next[row]
        if n >= self.capacity:
            self.reserve(1)
            n = self._next[row]
        self._next[row] = n + 1
        return float(self._buffer[row, n])

    def replace(self, rows: np.ndarray, generators: Sequence[np.random.Generator]) -> None:
        """Runs ``rows`` start reading new generators (a reseeded env) from their first value."""
        for r, g in zip(np.asarray(rows).tolist(), generators):
            self.generators[r] = g
            self._buffer[r] = self._draw(g, self.capacity)
            self._next[r] = 0
