"""Per-topic facts of a recording: counts, time spans, silences, publisher sequence gaps."""
from __future__ import annotations

from array import array
from dataclasses import dataclass, field

import numpy as np

# A silence on a topic is a recording gap when longer than both of these.
GAP_SECONDS = 1.0
GAP_FACTOR = 20.0


@dataclass
class TopicStats:
    topic: str
    type: str = ''
    times: array = field(default_factory=lambda: array('q'))
    sequence_missing: int = 0
    sequence_ok: bool = True                     # False once sequences interleave
    _last_sequence: int = 0

    def add(self, log_time: int, sequence: int) -> None:
        self.times.append(log_time)
        if sequence and self.sequence_ok:
            if self._last_sequence and sequence <= self._last_sequence:
                self.sequence_ok = False     # several publishers: their numbers interleave
                self.sequence_missing = 0
            elif self._last_sequence:
                self.sequence_missing += sequence - self._last_sequence - 1
            self._last_sequence = sequence

    @property
    def count(self) -> int:
        return len(self.times)

    @property
    def span(self) -> float:
        return (max(self.times) - min(self.times)) / 1e9 if self.times else 0.0

    def silences(self) -> tuple[float, list[tuple[int, float]]]:
        """The largest silence (s) and the gaps: silences longer than GAP_SECONDS and than
        GAP_FACTOR times the topic's usual (median) spacing, as (log time, seconds)."""
        if len(self.times) < 3:
            return 0.0, []
        t = np.sort(np.frombuffer(self.times, dtype=np.int64))
        d = np.diff(t)
        limit = max(GAP_SECONDS * 1e9, GAP_FACTOR * float(np.median(d)))
        where = np.flatnonzero(d > limit)
        return float(d.max()) / 1e9, [(int(t[i]), float(d[i]) / 1e9) for i in where]
