"""Reads one MCAP file with the ``mcap`` library, trusting nothing. Pure: no rclpy.

A file that ends with a footer and a readable summary is read through the library's seeking
reader (:func:`mcap.reader.make_reader`): the summary gives channels, metadata and the chunk
index, and each chunk is then read, decompressed and CRC-checked on its own, so one corrupt
chunk costs only its own messages. Any other file, a recording killed with SIGKILL (no summary,
no footer, maybe half a chunk) or one whose summary is damaged, is read by a linear scan with
the library's :class:`~mcap.stream_reader.StreamReader`, which stops cleanly at the first record
that is cut off or makes no sense: every message up to the last complete chunk is read.
A file that is no MCAP at all raises :class:`BagError` with a sentence for a person.
"""
from __future__ import annotations

import os
import struct
import zlib
from collections import Counter
from dataclasses import dataclass, field
from typing import BinaryIO, Iterator

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import (Channel as McapChannel, Chunk, ChunkIndex, DataEnd, Footer, Header,
                          Message as McapMessage, MessageIndex, Metadata, MetadataIndex, Schema,
                          Statistics, SummaryOffset)
from mcap.stream_reader import CRCValidationError, MAGIC_SIZE, StreamReader, breakup_chunk


MAGIC = b'\x89MCAP0\r\n'
# What can go wrong parsing bytes that are cut off or garbled, whatever the library raises.
_READ_ERRORS = (McapError, struct.error, ValueError, zstandard.ZstdError, MemoryError,
                KeyError, OverflowError)


class BagError(Exception):
    """A bag that cannot be read at all; the message says why, for a person."""


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    message_encoding: str
    schema: Schema | None        # mcap's record: name, encoding, data
    metadata: dict


@dataclass(frozen=True)
class Message:
    topic: str
    log_time: int
    publish_time: int
    sequence: int
    data: bytes


@dataclass
class FileReport:
    path: str
    size: int
    profile: str = ''
    library: str = ''
    complete: bool = False          # the footer was reached: the file was closed properly
    good_bytes: int = 0             # end offset of the last record that was read whole
    messages: int = 0               # messages in the chunks that were read
    chunks: int = 0
    bad_chunks: int = 0
    stop_reason: str = ''           # why the scan ended before the footer ('' if it did not)
    chunk_errors: list = field(default_factory=list)
    metadata_records: list = field(default_factory=list)   # (name, dict)


def describe_error(exc: BaseException) -> str:
    """A short reason for a parse failure, in words rather than a library's class name."""
    if isinstance(exc, (EndOfFile, struct.error)):
        return 'cut off'
    if isinstance(exc, CRCValidationError):
        return 'CRC mismatch'
    if isinstance(exc, zstandard.ZstdError):
        return f'zstd data does not decompress ({exc})'
    if isinstance(exc, UnicodeDecodeError):
        return f'invalid UTF-8 in a string ({exc.reason})'
    return str(exc) or type(exc).__name__


class McapFile:
    """One MCAP file; :meth:`messages` yields its messages and fills :attr:`report`."""

    def __init__(self, path: str, topics: set | None = None):
        self.path = path
        self.topics = topics
        self.report = FileReport(path=path, size=os.path.getsize(path))
        self.channels: dict[int, Channel] = {}
        self._schemas: dict[int, Schema] = {}

    # --- what both paths share --------------------------------------------------------------

    def _add_schema(self, schema: Schema) -> None:
        if schema.id != 0:
            self._schemas.setdefault(schema.id, schema)

    def _add_channel(self, channel: McapChannel) -> None:
        if channel.id not in self.channels:
            self.channels[channel.id] = Channel(
                channel.id, channel.topic, channel.message_encoding,
                self._schemas.get(channel.schema_id), dict(channel.metadata))

    def _wanted(self, record: McapMessage) -> Message | None:
        channel = self.channels.get(record.channel_id)
        if channel is None:
            raise McapError(f'message on channel {record.channel_id} before that channel '
                            'was defined')
        if self.topics is not None and channel.topic not in self.topics:
            return None
        return Message(channel.topic, record.log_time, record.publish_time, record.sequence,
                       bytes(record.data))

    def _chunk_messages(self, chunk: Chunk, offset: int) -> list[Message]:
        """The wanted messages of one chunk; a corrupt chunk is counted and yields none."""
        report = self.report
        report.chunks += 1
        try:
            records = breakup_chunk(chunk, validate_crc=True)
            out, count = [], 0
            for record in records:
                if isinstance(record, Schema):
                    self._add_schema(record)
                elif isinstance(record, McapChannel):
                    self._add_channel(record)
                elif isinstance(record, McapMessage):
                    count += 1
                    message = self._wanted(record)
                    if message is not None:
                        out.append(message)
        except _READ_ERRORS as exc:
            report.bad_chunks += 1
            report.chunk_errors.append(f'chunk at byte {offset}: {describe_error(exc)}')
            return []
        report.messages += count
        return out

    # --- reading ------------------------------------------------------------------------

    def messages(self) -> Iterator[Message]:
        with open(self.path, 'rb') as f:
            summary = self._open(f)
            if summary is not None:
                yield from self._indexed(f, summary)
            else:
                yield from self._linear(f)

    def closed(self) -> bool:
        """Whether the file was closed properly: it ends with a footer and a readable summary
        (then it is read through its index, else by the linear recovery scan)."""
        with open(self.path, 'rb') as f:
            return self._open(f) is not None

    def _open(self, f: BinaryIO):
        """Checks the magic; the summary of a properly closed file, else None."""
        size = self.report.size
        if size == 0:
            raise BagError(f'{self.path}: the file is empty')
        if size < MAGIC_SIZE:
            raise BagError(f'{self.path}: only {size} bytes: too short to be an MCAP file '
                           '(truncated?)')
        if f.read(MAGIC_SIZE) != MAGIC:
            raise BagError(f'{self.path}: not an MCAP file (bad magic bytes)')
        f.seek(-MAGIC_SIZE, os.SEEK_END)
        closed = f.read(MAGIC_SIZE) == MAGIC and size > 2 * MAGIC_SIZE
        f.seek(0)
        return self._read_summary(f) if closed else None

    def _read_summary(self, f: BinaryIO):
        """The summary of a properly closed file, or None (then the linear scan reads it)."""
        try:
            reader = make_reader(f)
            header = reader.get_header()
            summary = reader.get_summary()
            if summary is None or not summary.chunk_indexes:
                return None   # no chunk index to read by (none, or unchunked messages): scan
            metadata = [(m.name, dict(m.metadata)) for m in reader.iter_metadata()]
        except _READ_ERRORS:
            return None
        self.report.profile, self.report.library = header.profile, header.library
        self.report.metadata_records = metadata
        for schema in summary.schemas.values():
            self._add_schema(schema)
        for channel in summary.channels.values():
            self._add_channel(channel)
        return summary

    def _indexed(self, f: BinaryIO, summary) -> Iterator[Message]:
        report = self.report
        wanted_ids = None if self.topics is None else {
            c.id for c in self.channels.values() if c.topic in self.topics}
        for index in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            if wanted_ids is not None and index.message_index_offsets and \
                    not wanted_ids & set(index.message_index_offsets):
                continue   # the chunk holds none of the topics asked for
            f.seek(index.chunk_start_offset)
            try:
                chunk = next(StreamReader(f, skip_magic=True, emit_chunks=True,
                                          record_size_limit=report.size).records)
                if not isinstance(chunk, Chunk):
                    raise McapError(f'the chunk index points at a {type(chunk).__name__}')
            except (*_READ_ERRORS, StopIteration) as exc:
                report.chunks += 1
                report.bad_chunks += 1
                report.chunk_errors.append(f'chunk at byte {index.chunk_start_offset}: '
                                           f'{describe_error(exc)}')
                continue
            yield from self._chunk_messages(chunk, index.chunk_start_offset)
        report.complete = True
        report.good_bytes = report.size

    def _linear(self, f: BinaryIO) -> Iterator[Message]:
        """Record by record from the start; stops at the first record that is cut off or
        garbled. A chunk whose framing is intact but whose content is corrupt is skipped."""
        report = self.report
        f.seek(MAGIC_SIZE)
        records = StreamReader(f, skip_magic=True, emit_chunks=True,
                               record_size_limit=report.size).records
        report.good_bytes = MAGIC_SIZE
        first, in_summary = True, False
        while True:
            start = f.tell()
            try:
                record = next(records)
            except (*_READ_ERRORS, StopIteration) as exc:
                if first:
                    if isinstance(exc, EndOfFile) and start == MAGIC_SIZE:
                        raise BagError(f'{self.path}: no MCAP header record (the file ends '
                                       'right after the magic bytes)') from None
                    raise BagError(f'{self.path}: not a readable MCAP file (the first record '
                                   f'is {describe_error(exc)})') from None
                if isinstance(exc, (EndOfFile, StopIteration)) and start == report.size:
                    report.stop_reason = 'file ends without a footer'
                else:
                    report.stop_reason = f'record at byte {start} is {describe_error(exc)}'
                return
            if first and not isinstance(record, Header):
                raise BagError(f'{self.path}: not an MCAP file (no header record)')
            first = False
            messages = ()
            if isinstance(record, Header):
                report.profile, report.library = record.profile, record.library
            elif isinstance(record, Footer):
                if f.read(MAGIC_SIZE) != MAGIC:
                    report.stop_reason = 'footer not followed by the closing magic bytes'
                    return
                report.complete, report.stop_reason = True, ''
                report.good_bytes = f.tell()
                return
            elif in_summary:
                pass    # the summary repeats what the data section held
            elif isinstance(record, DataEnd):
                in_summary = True
            elif isinstance(record, Schema):
                self._add_schema(record)
            elif isinstance(record, McapChannel):
                self._add_channel(record)
            elif isinstance(record, Chunk):
                messages = self._chunk_messages(record, start)
            elif isinstance(record, McapMessage):
                try:
                    message = self._wanted(record)
                except McapError as exc:
                    report.stop_reason = f'record at byte {start}: {exc}'
                    return
                report.messages += 1
                messages = () if message is None else (message,)
            elif isinstance(record, Metadata):
                report.metadata_records.append((record.name, dict(record.metadata)))
            report.good_bytes = f.tell()
            yield from messages


# ------------------------------------------------------------------------------------------------
# Closes, in place, an MCAP file its writer can no longer extend (a full disk: the write that
# failed may have left part of a record). Pure: no rclpy.
#
# :func:`seal` keeps every whole record of the data section (a chunk counts only when it
# decompresses and its CRC matches), cuts off what follows, and appends what the writer's
# ``finish()`` would have: data end, the summary (schemas, channels, statistics, chunk and
# metadata indexes, summary offsets) and the footer, so every reader (rosbags, mcap's seeking
# reader, ros2 bag) reads the file through its index. Unlike ``recover``, which writes a complete
# copy beside the damaged file, it needs room only for the summary.

@dataclass(frozen=True)
class Sealed:
    path: str
    messages: int       # messages the sealed file holds
    chunks: int
    kept_bytes: int     # the data section kept, from the start of the file
    cut_bytes: int      # what followed it and was cut off (part of a record, an old summary)


class _DataSection:
    """What the summary lists, gathered record by record."""

    def __init__(self):
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, McapChannel] = {}
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.counts: Counter = Counter()
        self.times: list[int] = []       # first and last log time seen

    def add_definition(self, record) -> None:
        if isinstance(record, Schema) and record.id != 0:
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, McapChannel):
            self.channels.setdefault(record.id, record)

    def add_message(self, message: McapMessage) -> None:
        self.counts[message.channel_id] += 1
        self.times = [min(self.times[0], message.log_time), max(self.times[1], message.log_time)] \
            if self.times else [message.log_time, message.log_time]

    def add_chunk(self, chunk: Chunk, start: int, end: int) -> None:
        records = list(breakup_chunk(chunk, validate_crc=True))   # raises when corrupt
        for record in records:
            if isinstance(record, McapMessage):
                self.add_message(record)
            else:
                self.add_definition(record)
        self.chunk_indexes.append(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=start, chunk_length=end - start, message_index_offsets={},
            message_index_length=0, compression=chunk.compression,
            compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size))

    def add_message_index(self, start: int, end: int, channel_id: int) -> None:
        """A message index that follows its chunk (or the indexes before it) directly."""
        last = self.chunk_indexes[-1] if self.chunk_indexes else None
        if last is not None and \
                last.chunk_start_offset + last.chunk_length + last.message_index_length == start:
            last.message_index_offsets[channel_id] = start
            last.message_index_length += end - start

    def summary(self, summary_start: int) -> tuple[bytes, int]:
        """(the summary section's bytes, the offset of its summary offsets)."""
        builder, offsets = RecordBuilder(), []

        def group(opcode, records) -> None:
            first = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + first,
                                         group_length=builder.count - first))

        start, end = self.times or (0, 0)
        group(Opcode.SCHEMA, self.schemas.values())
        group(Opcode.CHANNEL, self.channels.values())
        group(Opcode.STATISTICS, [Statistics(
            message_count=sum(self.counts.values()), schema_count=len(self.schemas),
            channel_count=len(self.channels), attachment_count=0,
            metadata_count=len(self.metadata_indexes), chunk_count=len(self.chunk_indexes),
            message_start_time=start, message_end_time=end,
            channel_message_counts=dict(self.counts))])
        group(Opcode.CHUNK_INDEX, self.chunk_indexes)
        group(Opcode.METADATA_INDEX, self.metadata_indexes)
        offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        return builder.end(), offset_start


def _scan(f, size: int, path: str) -> tuple[_DataSection, int]:
    """(what the whole records of the data section hold, where the last one ends)."""
    section = _DataSection()
    if f.read(MAGIC_SIZE) != MAGIC:
        raise BagError(f'{path}: not an MCAP file (bad magic bytes)')
    records = StreamReader(f, skip_magic=True, emit_chunks=True, record_size_limit=size).records
    good, first = MAGIC_SIZE, True
    while True:
        start = f.tell()
        try:
            record = next(records)
            if first and not isinstance(record, Header):
                raise BagError(f'{path}: not an MCAP file (no header record)')
            first = False
            end = f.tell()
            if isinstance(record, (DataEnd, Footer)):
                break       # a summary written before: it is rewritten from what is kept
            if isinstance(record, Chunk):
                section.add_chunk(record, start, end)
            elif isinstance(record, MessageIndex):
                section.add_message_index(start, end, record.channel_id)
            elif isinstance(record, McapMessage):
                section.add_message(record)
            elif isinstance(record, Metadata):
                section.metadata_indexes.append(MetadataIndex(offset=start, length=end - start,
                                                              name=record.name))
            else:
                section.add_definition(record)
        except (*_READ_ERRORS, StopIteration):
            break           # cut off or garbled: the data section ends before it
        good = end
    if first:
        raise BagError(f'{path}: no whole MCAP header record: nothing to keep')
    return section, good


def seal(path: str) -> Sealed:
    """Cuts ``path`` after its last whole record and appends summary and footer. An OSError
    while writing them (no room even for those) leaves the file cut at its data section, which
    ``recover`` rewrites complete on a disk with room."""
    with open(path, 'rb') as f:
        size = os.fstat(f.fileno()).st_size
        section, good = _scan(f, size, path)
    builder = RecordBuilder()
    DataEnd(data_section_crc=0).write(builder)   # 0: no data CRC (the chunks have theirs)
    summary_start = good + builder.count
    summary, offset_start = section.summary(summary_start)
    crc = zlib.crc32(struct.pack('<BQQQ', Opcode.FOOTER, 8 + 8 + 4, summary_start,
                                 offset_start), zlib.crc32(summary))
    tail = RecordBuilder()
    Footer(summary_start=summary_start, summary_offset_start=offset_start,
           summary_crc=crc).write(tail)
    data = builder.end() + summary + tail.end() + MAGIC
    fd = os.open(path, os.O_WRONLY)
    try:
        os.ftruncate(fd, good)      # first: the bytes cut off make room for the summary
        try:
            written = 0
            while written < len(data):
                written += os.pwrite(fd, data[written:], good + written)
            os.fsync(fd)
        except OSError:
            os.ftruncate(fd, good)
            raise
    finally:
        os.close(fd)
    return Sealed(path, sum(section.counts.values()), len(section.chunk_indexes), good,
                  size - good)
