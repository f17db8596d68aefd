"""What the recorder and the live-view bridge share: which topics to take, and taking their
serialized messages in batches instead of one executor wake-up per message."""
from __future__ import annotations

import re
from dataclasses import dataclass, field

from rclpy.callback_groups import CallbackGroup


class PolledGroup(CallbackGroup):
    """Subscriptions in this group are never waited on by the executor: their owner takes the
    messages itself, in batches (:func:`take_serialized`), from a timer."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def never_called(message, info=None) -> None:  # pragma: no cover - the executor never runs it
    """The callback of a subscription in a :class:`PolledGroup`."""


def take_serialized(subscription, limit: int | None = None) -> list[tuple[bytes, dict]]:
    """Up to ``limit`` (None: all) messages waiting on a ``raw=True`` subscription, oldest
    first, each as ``(cdr bytes, message info)``; the info holds the middleware's
    ``received_timestamp``, the publisher's ``source_timestamp`` and its
    ``publication_sequence_number``."""
    out = []
    with subscription.handle:
        while limit is None or len(out) < limit:
            message = subscription.handle.take_message(subscription.msg_type, True)
            if message is None:
                break
            out.append(message)
    return out


@dataclass(frozen=True)
class TopicSelection:
    """``ros2 bag record``'s choice of topics: those named (always), else those matching
    ``include`` or, without ``include``, every topic of the namespace; never hidden ones
    (a ``_`` part) unless named, and never those matching ``exclude`` unless named."""
    namespace: str
    explicit: frozenset[str] = field(default_factory=frozenset)
    include: re.Pattern | None = None
    exclude: re.Pattern | None = None

    def in_namespace(self, name: str) -> bool:
        return self.namespace == '/' or name.startswith(self.namespace.rstrip('/') + '/')

    def selected(self, name: str) -> bool:
        if name in self.explicit:
            return True
        if any(part.startswith('_') for part in name.split('/')):
            return False
        if self.explicit or self.include:
            wanted = bool(self.include and self.include.search(name))
        else:
            wanted = self.in_namespace(name)
        return wanted and not (self.exclude and self.exclude.search(name))


def namespace_pattern(namespace: str) -> re.Pattern:
    """Matches every topic under ``namespace`` (every topic for ``/``)."""
    return re.compile('^' + re.escape(namespace.rstrip('/')) + '/')
