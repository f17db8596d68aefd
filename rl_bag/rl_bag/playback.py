"""The timing of a replay, without ROS: which message is due when, with rate, pause and step.

:class:`PlaybackClock` maps bag time (recorded log time, ns) onto wall time (s): message ``t``
is due at ``anchor_wall + (t - anchor_bag) / rate``. Pausing freezes bag time; resuming shifts
the anchor by the time spent paused; stepping (play-next) re-anchors at the message stepped to,
so the messages after it keep their original spacing. :func:`in_log_time_order` restores
log-time order over a stream that is only nearly sorted (files are written in batches).
"""
from __future__ import annotations

import heapq
import itertools
from typing import Iterable, Iterator


class PlaybackClock:

    def __init__(self, rate: float = 1.0):
        if not rate > 0.0:
            raise ValueError('rate must be positive')
        self.rate = rate
        self.anchor_bag: int | None = None
        self.anchor_wall = 0.0
        self.paused_at: float | None = None

    @property
    def paused(self) -> bool:
        return self.paused_at is not None

    def start(self, bag_time: int, wall: float) -> None:
        self.anchor_bag, self.anchor_wall = bag_time, wall

    def due(self, bag_time: int) -> float:
        """Wall time at which a message with this log time is due (inf while paused)."""
        if self.paused_at is not None:
            return float('inf')
        return self.anchor_wall + (bag_time - self.anchor_bag) / 1e9 / self.rate

    def pause(self, wall: float) -> bool:
        if self.paused_at is not None:
            return False
        self.paused_at = wall
        return True

    def resume(self, wall: float) -> bool:
        if self.paused_at is None:
            return False
        self.anchor_wall += wall - self.paused_at
        self.paused_at = None
        return True

    def step_to(self, bag_time: int) -> None:
        """Play-next while paused: the bag's clock stands at this message now."""
        self.anchor_bag = bag_time
        self.anchor_wall = self.paused_at if self.paused_at is not None else self.anchor_wall

    def set_rate(self, rate: float, wall: float) -> None:
        if not rate > 0.0:
            raise ValueError('rate must be positive')
        if self.anchor_bag is not None and self.paused_at is None:
            # Keep the current bag position where it is.
            position = self.anchor_bag + (wall - self.anchor_wall) * 1e9 * self.rate
            self.anchor_bag, self.anchor_wall = int(position), wall
        self.rate = rate


def in_log_time_order(messages: Iterable, window_ns: int = 2_000_000_000) -> Iterator:
    """Yields ``messages`` (objects with ``log_time``) sorted by log time, assuming none comes
    more than ``window_ns`` after a later one; ties keep their file order."""
    heap: list = []
    counter = itertools.count()
    newest = None
    for message in messages:
        heapq.heappush(heap, (message.log_time, next(counter), message))
        newest = message.log_time if newest is None else max(newest, message.log_time)
        while heap and heap[0][0] < newest - window_ns:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]


def parse_remaps(remaps: Iterable[str]) -> dict[str, str]:
    """``['/a:=/b']`` -> ``{'/a': '/b'}``; raises ValueError on anything else."""
    out = {}
    for rule in remaps:
        source, sep, target = rule.partition(':=')
        if not sep or not source or not target:
            raise ValueError(f'remap {rule!r} is not FROM:=TO')
        out[source] = target
    return out
