"""Reads bags, a directory or one ``.mcap`` file, including files cut off by a crash. Pure.

Each file is read by :class:`rl_bag.mcap_file.McapFile` (the ``mcap`` library's readers, every
chunk CRC-checked on its own); :class:`Bag` strings the files together and says, per file, what
could not be read.
"""
from __future__ import annotations

import os
import re
from array import array
from dataclasses import dataclass, field
from typing import Iterator

import numpy as np

from rl_bag.mcap_file import BagError, Channel, FileReport, McapFile, Message
from rl_bag.metadata import BagMetadata, METADATA_FILENAME, MetadataBuilder, ROSBAG2_RECORD
from rl_msgs_py import contract


__all__ = ['Bag', 'BagError', 'BagScan', 'Channel', 'FileReport', 'Message', 'bag_files',
           'scan']

# --- bags: a directory or one file ---------------------------------------------------------------

_SPLIT_INDEX = re.compile(r'_(\d+)\.mcap$')


def mcap_names(bag_dir: str) -> list[str]:
    """The ``.mcap`` files of a directory in split order (``NAME_0``, ``NAME_1``, ...)."""
    return sorted((f for f in os.listdir(bag_dir) if f.endswith('.mcap')),
                  key=lambda f: (int(m.group(1)) if (m := _SPLIT_INDEX.search(f)) else -1, f))


def bag_files(path: str) -> list[str]:
    """The MCAP files of a bag directory (metadata.yaml order, else by split index) or of a
    single ``.mcap`` file."""
    if not os.path.exists(path):
        raise BagError(f'{path}: no such file or directory')
    if os.path.isfile(path):
        return [path]
    listed = []
    meta = os.path.join(path, METADATA_FILENAME)
    if os.path.isfile(meta):
        try:
            listed = [os.path.join(path, p) for p in BagMetadata.read(path).relative_file_paths]
        except Exception:  # noqa: BLE001 - a broken metadata.yaml: fall back to the files
            listed = []
    files = [f for f in listed if os.path.isfile(f)]
    files += [os.path.join(path, f) for f in mcap_names(path)
              if os.path.join(path, f) not in files]
    if not files:
        raise BagError(f'{path}: no .mcap files in this directory')
    return files


class Bag:
    """Iterates the messages of a bag; after iterating, ``reports`` tells what was read."""

    def __init__(self, path: str):
        self.path = path
        self.files = bag_files(path)
        self.reports: list[FileReport] = []
        self.channels: dict[str, Channel] = {}   # by topic, over all files

    def messages(self, topics=None) -> Iterator[Message]:
        wanted = None if topics is None else set(topics)
        self.reports = []
        for path in self.files:
            mcap = McapFile(path, wanted)
            self.reports.append(mcap.report)
            try:
                yield from mcap.messages()
            finally:
                for channel in mcap.channels.values():
                    self.channels.setdefault(channel.topic, channel)

    def read_all(self, topics=None) -> list[Message]:
        return list(self.messages(topics))

    @property
    def complete(self) -> bool:
        return bool(self.reports) and all(r.complete for r in self.reports)

    def metadata_records(self) -> list[tuple[str, dict]]:
        seen, out = set(), []
        for report in self.reports:
            for name, data in report.metadata_records:
                key = (name, tuple(sorted(data.items())))
                if name != ROSBAG2_RECORD and key not in seen:
                    seen.add(key)
                    out.append((name, data))
        return out

    def recovery_note(self) -> str:
        """One line per file that was not closed properly; '' when every file was."""
        lines = []
        for r in self.reports:
            if r.complete and not r.bad_chunks:
                continue
            state = 'closed properly' if r.complete else 'not closed (no footer)'
            lines.append(
                f'{os.path.basename(r.path)}: {state}; recovered {r.messages} messages from '
                f'the first {r.good_bytes} of {r.size} bytes'
                + (f', skipped {r.bad_chunks} corrupt chunk(s): {"; ".join(r.chunk_errors)}'
                   if r.bad_chunks else '')
                + (f' ({r.stop_reason})' if r.stop_reason else ''))
        return '\n'.join(lines)


# --- one pass over a bag, for every reader of a run ---------------------------------------------

def leaf_of(topic: str) -> str:
    return topic.rsplit('/', 1)[-1]


@dataclass
class BagScan:
    """What one pass over a bag gives the readers of a run (analysis, the bandit summaries,
    ``learn``, ``rerun``): every topic's count, span and sequence numbers, the messages of the
    topics they keep, and what each fold gathered while the messages went by."""
    path: str
    topics: dict[str, TopicStats]          # every topic of the bag, with its type
    kept: dict[str, list[Message]]         # by topic: the messages of the kept leaves
    folds: dict[str, object]               # by topic: the fold of its leaf, fed every message
    recovery: str                          # Bag.recovery_note()
    complete: bool
    metadata: list[tuple[str, dict]]

    def of(self, namespace: str, leaf: str) -> tuple[str, str, list[Message]]:
        """(topic, type name, kept messages) of the namespace's ``leaf`` topic."""
        topic = contract.qualified(namespace, leaf)
        stats = self.topics.get(topic)
        return topic, stats.type if stats else '', self.kept.get(topic, [])


def scan(path: str, keep=(), folds=None) -> BagScan:
    """Reads the bag at ``path`` once: keeps the messages of the topics whose leaf name is in
    ``keep``, and feeds each message of a topic whose leaf is in ``folds`` (leaf -> factory
    of an object with ``add(log_time, data)``) to that topic's fold."""
    bag, keep, folds = Bag(path), frozenset(keep), folds or {}
    topics: dict[str, TopicStats] = {}
    kept: dict[str, list[Message]] = {}
    folded: dict[str, object] = {}
    try:
        for message in bag.messages():
            stats = topics.get(message.topic)
            if stats is None:
                stats = topics[message.topic] = TopicStats(message.topic)
            stats.add(message.log_time, message.sequence)
            leaf = leaf_of(message.topic)
            if leaf in keep:
                kept.setdefault(message.topic, []).append(message)
            if leaf in folds:
                fold = folded.get(message.topic)
                if fold is None:
                    fold = folded[message.topic] = folds[leaf]()
                fold.add(message.log_time, message.data)
    except OSError as exc:
        raise BagError(f'{path}: {exc.strerror or exc}') from None
    if not bag.reports or not any(r.messages for r in bag.reports):
        note = bag.recovery_note()
        raise BagError(f'{path}: no messages could be read' + (f' ({note})' if note else ''))
    for topic, stats in topics.items():
        channel = bag.channels.get(topic)
        stats.type = channel.schema.name if channel and channel.schema else ''
    return BagScan(path, topics, kept, folded, bag.recovery_note(), bag.complete,
                   bag.metadata_records())


# ------------------------------------------------------------------------------------------------
# Per-topic facts of a recording: counts, time spans, silences, publisher sequence gaps.

# A silence on a topic is a recording gap when longer than both of these.
GAP_SECONDS = 1.0
GAP_FACTOR = 20.0
# Topics of these types mark events (a lifecycle transition, a parameter change, a log line),
# not a stream: their silences are no gaps (a node's transitions at start-up and at the stop
# are the whole run apart).
EVENT_TYPES = ('lifecycle_msgs/msg/TransitionEvent', 'rcl_interfaces/msg/ParameterEvent',
               'rcl_interfaces/msg/Log')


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


# ------------------------------------------------------------------------------------------------
# ``ros2 bag reindex BAG``: rebuilds ``BAG/metadata.yaml`` from the bag's ``.mcap``
# files, like ``ros2 bag reindex`` (after a crash, or after ``recover``).

def mcap_files(bag_dir: str) -> list[str]:
    """The directory's ``.mcap`` files in split order; any metadata.yaml is ignored: it is
    what gets rebuilt."""
    if not os.path.isdir(bag_dir):
        raise BagError(f'{bag_dir}: not a bag directory')
    names = mcap_names(bag_dir)
    if not names:
        raise BagError(f'{bag_dir}: no .mcap files in this directory')
    return names


def reindex(bag_dir: str) -> tuple[BagMetadata, list[str]]:
    """Writes metadata.yaml (atomically); returns it and a note per damaged file."""
    builder, notes = MetadataBuilder(), []
    for name in mcap_files(bag_dir):
        report = builder.add_file(McapFile(os.path.join(bag_dir, name)), name)
        if not report.complete or report.bad_chunks:
            notes.append(f'{name} is damaged ({report.stop_reason or "corrupt chunks"}): '
                         f'indexed the {report.messages} messages that can be read; '
                         f'run recover {bag_dir} to repair it')
    builder.metadata.write(bag_dir)
    return builder.metadata, notes
