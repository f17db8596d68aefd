"""Which topics the recorder takes, by ros2 bag record's rules. Pure: no rclpy."""
from __future__ import annotations

import re
from dataclasses import dataclass


@dataclass(frozen=True)
class TopicSelection:
    namespace: str
    explicit: frozenset = frozenset()     # full names listed by the user: always recorded
    include: re.Pattern | None = None     # --regex
    exclude: re.Pattern | None = None     # --exclude-regex

    @classmethod
    def make(cls, namespace: str, explicit, regex: str = '', exclude_regex: str = ''):
        return cls(namespace, frozenset(explicit), re.compile(regex) if regex else None,
                   re.compile(exclude_regex) if exclude_regex else None)

    def in_namespace(self, name: str) -> bool:
        return self.namespace == '/' or name.startswith(self.namespace.rstrip('/') + '/')

    def selected(self, name: str) -> bool:
        if name in self.explicit:
            return True
        if any(part.startswith('_') for part in name.split('/')):
            return False  # hidden topics, as ros2 bag record
        if self.explicit or self.include:
            wanted = bool(self.include and self.include.search(name))
        else:
            wanted = self.in_namespace(name)
        return wanted and not (self.exclude and self.exclude.search(name))


def namespace_pattern(namespace: str) -> re.Pattern:
    """Matches every topic under ``namespace`` (every topic for ``/``)."""
    return re.compile('^' + re.escape(namespace.rstrip('/')) + '/')
