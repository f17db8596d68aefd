"""What ``topic hz`` and ``topic bw`` measure, from arrival times (seconds) and sizes (bytes)
alone. Pure: no node.

Both keep a window of the last N messages, as ros2cli does (``-w N``: messages, not seconds),
and report once a second while messages arrive; a report with no message since the last one
says so ("no new messages") once, instead of a rate of messages that are not there.
"""
from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

NO_NEW_MESSAGES = 'no new messages'


@dataclass(frozen=True)
class Rate:
    """The rate over a window of intervals between consecutive messages."""
    rate: float        # messages per second: 1 / the mean interval
    min: float         # seconds
    max: float
    std_dev: float
    window: int        # intervals in the window

    def __str__(self) -> str:
        return (f'average rate: {self.rate:.3f}\n\tmin: {self.min:.3f}s max: {self.max:.3f}s '
                f'std dev: {self.std_dev:.5f}s window: {self.window}')


class _Reports:
    """Says, at each report, whether messages arrived since the last one, and writes "no new
    messages" only once for a silence."""

    def __init__(self):
        self.received = 0          # messages in all
        self._reported = 0         # received at the last report
        self._silent = False

    def next_report(self, measure):
        """The text of this report: ``measure()`` when messages arrived since the last,
        "no new messages" on the first report of a silence, None otherwise (nothing to say, or
        no message yet)."""
        if self.received != self._reported:
            self._reported, self._silent = self.received, False
            return measure()
        if self.received and not self._silent:
            self._silent = True
            return NO_NEW_MESSAGES
        return None


class HzStats(_Reports):
    """``topic hz``: the message rate over the last ``window`` intervals between messages."""

    def __init__(self, window: int):
        super().__init__()
        if window < 1:
            raise ValueError('window must be at least 1 message')
        self.intervals = deque(maxlen=window)
        self._last = None

    def on_message(self, now: float) -> None:
        self.received += 1
        if self._last is not None:
            self.intervals.append(now - self._last)
        self._last = now

    def rate(self) -> Rate | None:
        """None until two messages have arrived."""
        n = len(self.intervals)
        if not n:
            return None
        mean = sum(self.intervals) / n
        std_dev = math.sqrt(sum((x - mean) ** 2 for x in self.intervals) / n)
        return Rate(1.0 / mean if mean > 0 else math.inf, min(self.intervals),
                    max(self.intervals), std_dev, n)

    def report(self) -> str | None:
        def measure():
            rate = self.rate()
            return None if rate is None else str(rate)
        return self.next_report(measure)


def format_bytes(count: float, unit: str) -> str:
    return {'B': f'{count:.0f} B', 'KB': f'{count / 1e3:.2f} KB',
            'MB': f'{count / 1e6:.2f} MB'}[unit]


@dataclass(frozen=True)
class Bandwidth:
    """Bytes per second over a window of messages, and the sizes of those messages."""
    bytes_per_s: float
    messages: int
    mean: float
    min: int
    max: int

    def __str__(self) -> str:
        unit = 'B' if self.bytes_per_s < 1e3 else 'KB' if self.bytes_per_s < 1e6 else 'MB'
        rate, mean, low, high = (format_bytes(v, unit) for v in (
            self.bytes_per_s, self.mean, self.min, self.max))
        return (f'{rate}/s from {self.messages} messages\n\tMessage size mean: {mean} '
                f'min: {low} max: {high}')


class BwStats(_Reports):
    """``topic bw``: the serialized bytes per second over the last ``window`` messages: the
    bytes that arrived after the window's first message, over the time since it."""

    def __init__(self, window: int):
        super().__init__()
        if window < 2:
            raise ValueError('window must be at least 2 messages')
        self.samples = deque(maxlen=window)     # (arrival time, size)

    def on_message(self, now: float, size: int) -> None:
        self.received += 1
        self.samples.append((now, size))

    def bandwidth(self) -> Bandwidth | None:
        """None until two messages have arrived (or while they arrived at the same time)."""
        if len(self.samples) < 2:
            return None
        span = self.samples[-1][0] - self.samples[0][0]
        if span <= 0:
            return None
        sizes = [size for _, size in self.samples]
        return Bandwidth(sum(sizes[1:]) / span, len(sizes), sum(sizes) / len(sizes),
                         min(sizes), max(sizes))

    def report(self) -> str | None:
        def measure():
            bandwidth = self.bandwidth()
            return None if bandwidth is None else str(bandwidth)
        return self.next_report(measure)
