"""The bridge's decisions about what to forward, and when. Pure: no ROS, no sockets."""
from __future__ import annotations

import time
from collections import deque


class RateLimit:
    """A token bucket: on average at most ``rate`` messages a second, in bursts of up to
    ``rate`` (at least one); ``rate`` 0 lets everything through. When a batch is larger than
    what may pass, the newest of it pass (an old position is worth less than a new one)."""

    def __init__(self, rate: float, now: float):
        self.rate = float(rate)
        self.capacity = max(1.0, self.rate)
        self.tokens = self.capacity
        self.last = now

    def admit(self, count: int, now: float) -> int:
        """How many of the ``count`` newest messages may be forwarded now."""
        if self.rate <= 0:
            return count
        self.refill(now)
        passed = min(count, int(self.tokens))
        self.tokens -= passed
        return passed

    def ready(self, now: float) -> bool:
        """Whether a message may pass now (so that one is worth taking)."""
        if self.rate <= 0:
            return True
        self.refill(now)
        return self.tokens >= 1

    def refill(self, now: float) -> None:
        self.tokens = min(self.capacity, self.tokens + (now - self.last) * self.rate)
        self.last = now


class LatchedHistory:
    """The last ``depth`` messages of a latched topic, replayed to each client that subscribes
    after they arrived (as a late ROS subscriber gets them from the publisher's history)."""

    def __init__(self, depth: int):
        self.messages: deque[tuple[bytes, int]] = deque(maxlen=max(1, depth))

    def add(self, data: bytes, log_time: int) -> None:
        self.messages.append((data, log_time))

    def clear(self) -> None:
        self.messages.clear()


def log_time(info: dict) -> int:
    """A message's time for Foxglove: when its publisher wrote it (so that the history of a
    latched topic keeps its own times), else when it arrived, else now; nanoseconds."""
    return info.get('source_timestamp') or info.get('received_timestamp') or time.time_ns()
