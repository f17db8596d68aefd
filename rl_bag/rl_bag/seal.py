"""Closes, in place, an MCAP file its writer can no longer extend (a full disk: the write that
failed may have left part of a record). Pure: no rclpy.

:func:`seal` keeps every whole record of the data section (a chunk counts only when it
decompresses and its CRC matches), cuts off what follows, and appends what the writer's
``finish()`` would have: data end, the summary (schemas, channels, statistics, chunk and
metadata indexes, summary offsets) and the footer, so every reader (rosbags, mcap's seeking
reader, ros2 bag) reads the file through its index. Unlike ``recover``, which writes a complete
copy beside the damaged file, it needs room only for the summary.
"""
from __future__ import annotations

import os
import struct
import zlib
from collections import Counter
from dataclasses import dataclass

from mcap.opcode import Opcode
from mcap.data_stream import RecordBuilder
from mcap.records import (Channel, Chunk, ChunkIndex, DataEnd, Footer, Header, Message,
                          MessageIndex, Metadata, MetadataIndex, Schema, Statistics,
                          SummaryOffset)
from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

from rl_bag.mcap_file import _READ_ERRORS, MAGIC, BagError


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
        self.channels: dict[int, Channel] = {}
        self.chunk_indexes: list[ChunkIndex] = []
        self.metadata_indexes: list[MetadataIndex] = []
        self.counts: Counter = Counter()
        self.times: list[int] = []       # first and last log time seen

    def add_definition(self, record) -> None:
        if isinstance(record, Schema) and record.id != 0:
            self.schemas.setdefault(record.id, record)
        elif isinstance(record, Channel):
            self.channels.setdefault(record.id, record)

    def add_message(self, message: Message) -> None:
        self.counts[message.channel_id] += 1
        self.times = [min(self.times[0], message.log_time), max(self.times[1], message.log_time)] \
            if self.times else [message.log_time, message.log_time]

    def add_chunk(self, chunk: Chunk, start: int, end: int) -> None:
        records = list(breakup_chunk(chunk, validate_crc=True))   # raises when corrupt
        for record in records:
            if isinstance(record, Message):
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
            elif isinstance(record, Message):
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
