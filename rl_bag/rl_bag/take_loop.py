"""The recorder's hot path: subscriptions it polls itself instead of a callback per message.

The executor never waits on these subscriptions (:class:`PolledGroup`); every poll period the
recorder takes all that waits on each of them (:func:`take_batch`) and records the batch in
receive-time order. The executor thus wakes up ``poll_period`` apart whatever the message rate,
and recording at full lock-step speed costs little CPU.
"""
from __future__ import annotations

import time

from rl_runtime.hot_path import HotGroup

# Messages taken from one subscription per poll before moving on to the next.
DRAIN_LIMIT = 5000


# The executor never runs these subscriptions, nor does the hot path wait on them.
PolledGroup = HotGroup


def never_called(message, info=None) -> None:  # pragma: no cover - never run
    """The callback of a subscription in a :class:`PolledGroup`."""


class RecordedTopic:
    """One recorded topic: its subscription and what was seen on it."""

    def __init__(self, name: str, type_name: str, latched: bool = False):
        self.name = name
        self.type_name = type_name
        self.latched = latched
        self.subscription = None
        self.channel_ready = False
        self.publishers = 0
        self.count = 0
        self.last_log_time = 0
        self.first_sequence = None
        self.last_sequence = None
        self.sequence_gaps = 0      # messages missing between two received ones
        self.reordered = 0          # receive times that went backwards (clamped)

    def stamp(self, info: dict) -> tuple[int, int, int]:
        """(log time, publish time, sequence) of a message taken with ``info``, counting
        sequence gaps on the way."""
        log_time = info.get('received_timestamp') or time.time_ns()
        if log_time < self.last_log_time:
            # A repaired (resent) sample can carry a later receive time than its successor;
            # keep log times monotonic per topic, as readers expect.
            log_time = self.last_log_time
            self.reordered += 1
        self.last_log_time = log_time
        sequence = info.get('publication_sequence_number') or 0
        if sequence and self.publishers <= 1:
            if self.first_sequence is None:
                self.first_sequence = sequence
            elif sequence > self.last_sequence + 1:
                self.sequence_gaps += sequence - self.last_sequence - 1
            self.last_sequence = sequence
        self.count += 1
        return log_time, info.get('source_timestamp') or 0, sequence

    def stats(self) -> dict:
        return {'count': self.count, 'first_sequence': self.first_sequence,
                'last_sequence': self.last_sequence, 'sequence_gaps': self.sequence_gaps,
                'reordered': self.reordered, 'publishers': self.publishers}


def take_serialized(subscription, limit: int | None = None) -> list[tuple[bytes, dict]]:
    """Up to ``limit`` (None: all) messages waiting on a ``raw=True`` subscription, oldest
    first, each as ``(cdr bytes, message info)``; the info holds the middleware's
    ``received_timestamp``, the publisher's ``source_timestamp`` and its
    ``publication_sequence_number``. The recorder and the live-view bridge take this way."""
    out = []
    with subscription.handle:
        while limit is None or len(out) < limit:
            message = subscription.handle.take_message(subscription.msg_type, True)
            if message is None:
                break
            out.append(message)
    return out


def take(topic: RecordedTopic, limit: int | None = None) -> list:
    """``(topic, bytes, info)`` of every message waiting on the topic's subscription."""
    return [(topic, data, info) for data, info in take_serialized(topic.subscription, limit)]


def take_batch(topics, limit: int | None = DRAIN_LIMIT) -> list:
    """What waits on every subscription, in receive-time order (so the file is in log-time
    order)."""
    batch = []
    for topic in topics:
        batch.extend(take(topic, limit))
    batch.sort(key=lambda item: item[2].get('received_timestamp') or 0)
    return batch
