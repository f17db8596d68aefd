"""Writes a bag directory exactly as ``ros2 bag record -s mcap -o NAME`` (Jazzy) lays it out.

``NAME/NAME_0.mcap`` (then ``NAME_1.mcap``... when splitting by size or duration) and
``NAME/metadata.yaml``. Each MCAP file has profile ``ros2``; one schema per type (encoding
``ros2msg``, the full definition text), one channel per topic (encoding ``cdr``, metadata
``offered_qos_profiles`` and ``topic_type_hash``), zstd-compressed chunks with message indexes,
a ``rosbag2`` metadata record with ``serialized_metadata``, and the summary section.

Crash tolerance: :meth:`BagWriter.flush` closes the chunk in progress and fsyncs, so a file
killed at any moment is a valid MCAP data section up to the last flush (no footer). The
reader in :mod:`rl_bag.reader` recovers such files.

A full disk (any OSError writing the bag): :class:`BagWriter` raises :class:`BagCutShort` once,
after closing the bag at what is on disk: the file is cut after its last whole record and sealed
with summary and footer in place (:mod:`rl_bag.mcap_file`), ``metadata.yaml`` rebuilt from the files;
the room for that is kept from the start in a reserve file beside the bag's files
(``WriterOptions.reserve_size``), freed first. What the writer held in memory (the chunk in
progress: what arrived since the last flush) is lost. Pure: no rclpy.
"""
from __future__ import annotations

import contextlib
import errno
import os
from dataclasses import dataclass, field

from mcap.writer import CompressionType, LIBRARY_IDENTIFIER, Writer

from rl_bag import __name__ as _package
from rl_bag.mcap_file import BagError, FileReport, McapFile, seal
from rl_bag.metadata import BagMetadata, FileInfo, MetadataBuilder, ROSBAG2_RECORD, TopicInfo
from rl_bag.reader import mcap_files, reindex
from rl_runtime.msgdefs import MessageDefinition
from rl_runtime.qos_profiles import serialize_profiles


PROFILE = 'ros2'
LIBRARY = f'{_package} 0.1.0; {LIBRARY_IDENTIFIER}'
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'none': CompressionType.NONE}
# rosbag2 refuses split sizes below what one chunk may reach; so do we.
MIN_SPLIT_SIZE = 64 * 1024
# The bag's room to close on a full disk (summary, metadata.yaml), freed when it closes.
RESERVE_NAME = '.reserve'
# The exit status of a program whose bag was cut short (sysexits' EX_IOERR).
EXIT_BAG_CUT_SHORT = 74


class BagCutShort(Exception):
    """The bag could not be extended (a full disk) and was closed at what was on disk; the
    message says, in one sentence, what was kept and what still needs doing."""


class BagExistsError(FileExistsError):
    pass


@dataclass(frozen=True)
class WriterOptions:
    max_file_size: int = 0         # bytes per file; 0: never split by size
    max_file_duration: int = 0     # ns of log time per file; 0: never split by duration
    compression: str = 'zstd'      # zstd (rosbag2's zstd_fast/zstd_small presets) or none
    chunk_size: int = 768 * 1024   # libmcap's default, which rosbag2 keeps
    reserve_size: int = 1024 * 1024   # bytes kept to close the bag on a full disk; 0: none
    custom_data: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.compression not in COMPRESSIONS:
            raise ValueError(f'compression must be one of {", ".join(COMPRESSIONS)}')
        if self.max_file_size and self.max_file_size < MIN_SPLIT_SIZE:
            raise ValueError(f'max_file_size must be 0 or at least {MIN_SPLIT_SIZE} bytes')
        if self.max_file_size < 0 or self.max_file_duration < 0 or self.chunk_size <= 0 \
                or self.reserve_size < 0:
            raise ValueError('sizes and durations must be positive')


class _McapFile:
    """One open ``NAME_i.mcap``: the mcap writer plus our schema/channel ids."""

    def __init__(self, path: str, options: WriterOptions):
        self.path = path
        self.stream = open(path, 'xb')
        self.writer = Writer(self.stream, chunk_size=options.chunk_size,
                             compression=COMPRESSIONS[options.compression])
        self.writer.start(profile=PROFILE, library=LIBRARY)
        self.schema_ids: dict[str, int] = {}
        self.channel_ids: dict[str, int] = {}

    @property
    def size(self) -> int:
        return self.stream.tell()

    def add_topic(self, topic: TopicInfo, definition: MessageDefinition) -> None:
        if topic.name in self.channel_ids:
            return
        schema_id = self.schema_ids.get(topic.type)
        if schema_id is None:
            schema_id = self.writer.register_schema(
                name=topic.type, encoding=definition.encoding,
                data=definition.text.encode('utf-8'))
            self.schema_ids[topic.type] = schema_id
        self.channel_ids[topic.name] = self.writer.register_channel(
            topic=topic.name, message_encoding=topic.serialization_format, schema_id=schema_id,
            metadata={'offered_qos_profiles': serialize_profiles(topic.offered_qos_profiles),
                      'topic_type_hash': topic.type_description_hash})

    def flush(self, fsync: bool) -> None:
        self.writer.flush()
        if fsync:
            os.fsync(self.stream.fileno())

    def close(self) -> None:
        self.writer.finish()
        self.stream.flush()
        os.fsync(self.stream.fileno())
        self.stream.close()

    def abandon(self) -> None:
        """Closes the file without writing what the writer still buffers: its descriptor
        is pointed at /dev/null first, so the buffered bytes cannot land after a seal."""
        if self.stream.closed:
            return
        null = os.open(os.devnull, os.O_WRONLY)
        try:
            os.dup2(null, self.stream.fileno())
        finally:
            os.close(null)
        with contextlib.suppress(OSError, ValueError):
            self.stream.close()


class BagWriter:
    """A rosbag2 bag directory being written. Not thread-safe: call from one thread."""

    def __init__(self, bag_dir: str, options: WriterOptions | None = None):
        self.options = options or WriterOptions()
        self.bag_dir = os.path.normpath(bag_dir)
        self.name = os.path.basename(self.bag_dir)
        if os.path.exists(self.bag_dir):
            raise BagExistsError(f"bag directory already exists ({self.bag_dir}), "
                                 "can't overwrite an existing bag")
        os.makedirs(self.bag_dir)
        self.metadata = BagMetadata(custom_data=dict(self.options.custom_data))
        self.topics: dict[str, TopicInfo] = {}
        self.definitions: dict[str, MessageDefinition] = {}
        self.run_metadata: list[tuple[str, dict]] = []  # repeated into every split file
        self.closed = False
        self.cut_short = ''            # why the bag was cut short ('' : it was not)
        self.messages_given = 0     # write() calls, kept or not
        self._file: _McapFile | None = None
        self._reserve = os.path.join(self.bag_dir, RESERVE_NAME)
        _allocate(self._reserve, self.options.reserve_size)
        try:
            self._open_file()
        except OSError:
            _remove(self._reserve)
            raise

    # --- files ---------------------------------------------------------------------------

    def _open_file(self) -> None:
        index = len(self.metadata.files)
        relative = f'{self.name}_{index}.mcap'
        self._file = _McapFile(os.path.join(self.bag_dir, relative), self.options)
        self.metadata.relative_file_paths.append(relative)
        self.metadata.files.append(FileInfo(relative))
        # As rosbag2: the bag-so-far metadata goes into each file when it is opened...
        self._write_rosbag2_record()
        for topic in self.topics.values():
            self._file.add_topic(topic, self.definitions[topic.type])
        for name, data in self.run_metadata:
            self._file.writer.add_metadata(name, data)
        self._file.flush(fsync=True)

    def _close_file(self) -> None:
        # ...and the finished metadata when it is closed.
        self._finalize_metadata()
        self._write_rosbag2_record()
        self._file.close()
        self._file = None

    def _write_rosbag2_record(self) -> None:
        self._finalize_metadata()
        self._file.writer.add_metadata(ROSBAG2_RECORD,
                                       {'serialized_metadata': self.metadata.serialized()})

    def _finalize_metadata(self) -> None:
        self.metadata.topics = list(self.topics.values())
        self.metadata.message_count = sum(t.message_count for t in self.topics.values())

    def _should_split(self, log_time: int) -> bool:
        current = self.metadata.files[-1]
        if self.options.max_file_size and self._file.size >= self.options.max_file_size:
            return True
        return bool(self.options.max_file_duration and current.message_count
                    and log_time - current.starting_time > self.options.max_file_duration)

    # --- the API ---------------------------------------------------------------------------

    def add_topic(self, topic: TopicInfo, definition: MessageDefinition) -> None:
        if topic.name in self.topics:
            return
        self.topics[topic.name] = topic
        self.definitions.setdefault(topic.type, definition)
        with self._writing():
            self._file.add_topic(topic, self.definitions[topic.type])

    def has_topic(self, name: str) -> bool:
        return name in self.topics

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int = 0,
              sequence: int = 0) -> None:
        info = self.topics[topic]
        if self.closed:
            raise self._refusal()
        self.messages_given += 1
        try:   # (what _writing does, without a generator per message)
            if self._should_split(log_time):
                self._close_file()
                self._open_file()
            self._file.writer.add_message(
                channel_id=self._file.channel_ids[topic], log_time=log_time, data=data,
                publish_time=publish_time, sequence=sequence & 0xFFFF_FFFF)
        except OSError as exc:
            raise self._failed(exc) from None
        info.message_count += 1
        self.metadata.files[-1].add_message(log_time)
        self.metadata.add_message(log_time)

    def add_metadata(self, name: str, data: dict) -> None:
        """A run metadata record (MCAP Metadata), repeated into each later split file."""
        data = {str(k): str(v) for k, v in data.items()}
        self.run_metadata.append((name, data))
        with self._writing():
            self._file.writer.add_metadata(name, data)

    def flush(self, fsync: bool = True) -> None:
        """Closes the chunk in progress and puts everything on disk."""
        if not self.closed:
            with self._writing():
                self._file.flush(fsync)

    @property
    def current_file(self) -> str:
        return self._file.path if self._file else ''

    def close(self) -> BagMetadata:
        if self.closed:
            return self.metadata
        with self._writing():
            self._close_file()
            _remove(self._reserve)
            self.metadata.write(self.bag_dir)
        self.closed = True
        return self.metadata

    # --- a full disk ----------------------------------------------------------------------

    @contextlib.contextmanager
    def _writing(self):
        """Any OSError inside closes the bag at what is on disk and raises BagCutShort."""
        if self.closed:
            raise self._refusal()
        try:
            yield
        except OSError as exc:
            raise self._failed(exc) from None

    def _refusal(self) -> BagCutShort:
        return BagCutShort(self.cut_short or f'{self.bag_dir}: the bag is closed')

    def _failed(self, exc: OSError) -> BagCutShort:
        self.cut_short = self._cut_short(exc)
        return BagCutShort(self.cut_short)

    def _cut_short(self, exc: OSError) -> str:
        """Seals the last file, rebuilds metadata.yaml; the sentence for a person."""
        self.closed = True
        names = self.metadata.relative_file_paths
        path = self._file.path if self._file else \
            os.path.join(self.bag_dir, names[-1]) if names else ''
        if self._file is not None:
            self._file.abandon()
            self._file = None
        _remove(self._reserve)
        what = f'{self.bag_dir}: cannot write {os.path.basename(path) or "the bag"} ' \
               f'({exc.strerror or exc})'
        try:
            if os.path.exists(path) and not McapFile(path).closed():
                seal(path)
        except BagError:      # not even a whole header: a file that holds nothing
            os.remove(path)
        except (OSError, ValueError) as seal_exc:
            return f'{what}; could not write its summary either ({seal_exc}): run ' \
                   f'recover {self.bag_dir} on a disk with room, then reindex'
        try:
            metadata, _ = reindex(self.bag_dir)
        except (OSError, ValueError, BagError) as meta_exc:
            return f'{what}; closed it after its last whole chunk, but metadata.yaml could ' \
                   f'not be written ({meta_exc}): run reindex {self.bag_dir}'
        self.metadata = metadata
        lost = self.messages_given - metadata.message_count
        return f'{what}; closed the bag after its last whole chunk: {metadata.message_count} ' \
               f'messages kept in {len(metadata.files)} file(s), the {lost} received since ' \
               f'the last flush lost'


def _allocate(path: str, size: int) -> None:
    """A file of ``size`` bytes whose blocks are really taken (not a sparse hole)."""
    if not size:
        return
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, size)
        except OSError as exc:
            if exc.errno not in (errno.EOPNOTSUPP, errno.EINVAL):
                raise
            os.write(fd, bytes(size))
    except OSError:
        os.close(fd)
        os.remove(path)
        raise
    os.close(fd)


def _remove(path: str) -> None:
    with contextlib.suppress(FileNotFoundError):
        os.remove(path)


# ------------------------------------------------------------------------------------------------
# ``ros2 bag recover BAG``: repairs, in place, the files of a bag cut off by a crash.
#
# Each ``.mcap`` of the bag that was not closed properly (no summary, no footer: a recorder killed
# with SIGKILL, or one that could not even seal its file on a full disk) is rewritten as a
# complete MCAP: every message of its readable chunks with its schemas, channels (QoS and type
# hash as recorded) and metadata records, a ``rosbag2`` record that tells what the bag now holds,
# the summary and the footer, so every reader (rosbags, mcap's seeking reader, ros2 bag) reads
# it. The damaged original stays beside it as ``NAME.mcap.damaged``, a name no reader picks up;
# files closed properly are left as they are. ``reindex BAG`` then rebuilds metadata.yaml.
#
# A copy that cannot be written (a full disk) is removed again: that file is left exactly as it
# was, and one line says so (exit status 1). A killed recorder's reserve file (``.reserve``, its
# room to close the bag) is deleted first: that room is what the copy needs.

DAMAGED_SUFFIX = '.damaged'


def damaged_name(path: str) -> str:
    """``NAME.mcap.damaged`` (``.damaged.2``, ... when taken): no reader lists it."""
    candidate, n = path + DAMAGED_SUFFIX, 1
    while os.path.exists(candidate):
        n += 1
        candidate = f'{path}{DAMAGED_SUFFIX}.{n}'
    return candidate


class _Copy:
    """The rewritten file: schemas and channels copied as recorded, registered on first use."""

    def __init__(self, stream, source: McapFile):
        options = WriterOptions()
        self.writer = Writer(stream, chunk_size=options.chunk_size,
                             compression=COMPRESSIONS[options.compression])
        self.writer.start(profile=source.report.profile or PROFILE, library=LIBRARY)
        self.source = source
        self.schema_ids: dict[int, int] = {}
        self.channel_ids: dict[str, int] = {}

    def channel_id(self, topic: str) -> int:
        if topic not in self.channel_ids:
            channel = next(c for c in self.source.channels.values() if c.topic == topic)
            schema_id = 0
            if channel.schema is not None:
                if channel.schema.id not in self.schema_ids:
                    self.schema_ids[channel.schema.id] = self.writer.register_schema(
                        channel.schema.name, channel.schema.encoding, channel.schema.data)
                schema_id = self.schema_ids[channel.schema.id]
            self.channel_ids[topic] = self.writer.register_channel(
                topic, channel.message_encoding, schema_id, dict(channel.metadata))
        return self.channel_ids[topic]

    def write(self, message) -> None:
        self.writer.add_message(channel_id=self.channel_id(message.topic),
                                log_time=message.log_time, data=message.data,
                                publish_time=message.publish_time, sequence=message.sequence)


def rewrite(path: str, builder: MetadataBuilder, relative_path: str) -> tuple[FileReport, str]:
    """Rewrites one damaged file in place; returns its report and where the original went."""
    source = McapFile(path)
    tmp = path + '.recovering'
    if os.path.exists(tmp):
        os.remove(tmp)      # left by a recover that was itself interrupted
    try:
        report = _write_copy(tmp, source, builder, relative_path)
        damaged = damaged_name(path)
        os.link(path, damaged)      # the original is never absent, nor is NAME.mcap
    except OSError as exc:
        with contextlib.suppress(FileNotFoundError):
            os.remove(tmp)          # no partial copy: the damaged file stays as it was
        raise BagError(f'{path}: cannot write its repaired copy ({exc.strerror or exc}); '
                       f'nothing was changed: free some space, or copy the bag to a disk '
                       f'with room and recover it there') from None
    os.replace(tmp, path)
    directory = os.open(os.path.dirname(os.path.abspath(path)), os.O_RDONLY)
    try:
        os.fsync(directory)
    finally:
        os.close(directory)
    return report, damaged


def _write_copy(tmp: str, source: McapFile, builder: MetadataBuilder, relative_path: str):
    with open(tmp, 'xb') as stream:
        copy = _Copy(stream, source)
        report = builder.add_file(source, relative_path, copy.write)
        for channel in source.channels.values():
            copy.channel_id(channel.topic)          # topics that kept no message
        for name, data in report.metadata_records:
            if name != ROSBAG2_RECORD:
                copy.writer.add_metadata(name, data)
        copy.writer.add_metadata(ROSBAG2_RECORD,
                                 {'serialized_metadata': builder.metadata.serialized()})
        copy.writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    return report


def recover(path: str) -> list[str]:
    """Repairs every damaged file of a bag directory (or the one ``.mcap`` given); one line
    per file says what was done."""
    if os.path.isfile(path):
        bag_dir, names = os.path.dirname(path) or '.', [os.path.basename(path)]
    else:
        bag_dir, names = path, mcap_files(path)
    builder, lines = MetadataBuilder(), []
    with contextlib.suppress(FileNotFoundError):
        os.remove(os.path.join(bag_dir, RESERVE_NAME))   # a killed recorder's: room to work
    for name in names:
        file_path = os.path.join(bag_dir, name)
        if McapFile(file_path).closed():
            report = builder.add_file(McapFile(file_path), name)
            lines.append(f'{name}: closed properly, left as it is' + (
                f' ({report.bad_chunks} corrupt chunk(s), which every reader here skips: '
                f'{"; ".join(report.chunk_errors)})' if report.bad_chunks else ''))
            continue
        report, damaged = rewrite(file_path, builder, name)
        skipped = f', {report.bad_chunks} corrupt chunk(s) skipped' if report.bad_chunks else ''
        lines.append(
            f'{name}: not closed ({report.stop_reason or "its summary is unreadable"}); rewrote it complete with the '
            f'{report.messages} messages of its first {report.good_bytes} of {report.size} '
            f'bytes{skipped}, plus summary and footer; the original is kept as '
            f'{os.path.basename(damaged)}')
    return lines
