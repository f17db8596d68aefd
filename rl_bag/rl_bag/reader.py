"""Reads bags straight from the files, including files cut off by a crash. Pure: no rclpy.

A linear scan of the MCAP records, trusting nothing: every length is checked against the
file, every chunk is decompressed and CRC-checked on its own, and the scan stops cleanly at the
first record that is cut off or makes no sense. So a recording killed with SIGKILL (no summary,
no footer, maybe half a chunk at the end) yields every message up to its last flush, and a
corrupt file gives a :class:`BagError` with a clear message instead of a traceback.
"""
from __future__ import annotations

import mmap
import os
import re
import struct
import zlib
from dataclasses import dataclass, field
from typing import Iterator

import zstandard

from rl_bag.metadata import METADATA_FILENAME, ROSBAG2_RECORD, BagMetadata

MAGIC = b'\x89MCAP0\r\n'
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, \
    0x05, 0x06
OP_METADATA, OP_DATA_END = 0x0C, 0x0F
KNOWN_OPCODES = set(range(0x01, 0x11))
# A record longer than this is taken as corruption rather than allocated.
MAX_RECORD = 1 << 32

_U16, _U32, _U64 = struct.Struct('<H'), struct.Struct('<I'), struct.Struct('<Q')
_MESSAGE_HEAD = struct.Struct('<HIQQ')
_CHUNK_HEAD = struct.Struct('<QQQI')
_RECORD_HEAD = struct.Struct('<BQ')
_zstd = zstandard.ZstdDecompressor()


class BagError(Exception):
    """A bag that cannot be read at all; the message says why, for a person."""


class _Corrupt(Exception):
    pass


_SKIPPED = object()


@dataclass(frozen=True)
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass(frozen=True)
class Channel:
    id: int
    topic: str
    message_encoding: str
    schema: Schema | None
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
    messages: int = 0
    chunks: int = 0
    bad_chunks: int = 0
    stop_reason: str = ''           # why the scan ended before the footer ('' if it did not)
    chunk_errors: list = field(default_factory=list)
    metadata_records: list = field(default_factory=list)   # (name, dict)

    @property
    def recovered(self) -> bool:
        return not self.complete


# --- little readers over a bytes-like buffer -----------------------------------------------------

def _string(buf, pos: int, end: int) -> tuple[str, int]:
    if pos + 4 > end:
        raise _Corrupt('string length past the record end')
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    if pos + n > end:
        raise _Corrupt('string past the record end')
    try:
        return bytes(buf[pos:pos + n]).decode('utf-8'), pos + n
    except UnicodeDecodeError as exc:
        raise _Corrupt(f'invalid UTF-8 in a string: {exc.reason}') from None


def _bytes(buf, pos: int, end: int, width=_U32) -> tuple[bytes, int]:
    if pos + width.size > end:
        raise _Corrupt('byte array length past the record end')
    (n,) = width.unpack_from(buf, pos)
    pos += width.size
    if pos + n > end:
        raise _Corrupt('byte array past the record end')
    return bytes(buf[pos:pos + n]), pos + n


def _string_map(buf, pos: int, end: int) -> tuple[dict, int]:
    if pos + 4 > end:
        raise _Corrupt('map length past the record end')
    (n,) = _U32.unpack_from(buf, pos)
    pos += 4
    stop = pos + n
    if stop > end:
        raise _Corrupt('map past the record end')
    out = {}
    while pos < stop:
        key, pos = _string(buf, pos, stop)
        value, pos = _string(buf, pos, stop)
        out[key] = value
    return out, pos


class _FileScanner:
    """Scans one MCAP file; yields :class:`Message` and fills its :class:`FileReport`."""

    def __init__(self, path: str, topics: set | None):
        self.path = path
        self.topics = topics
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.report = FileReport(path=path, size=os.path.getsize(path))
        self.in_summary = False

    def _schema(self, buf, pos, end):
        if pos + 2 > end:
            raise _Corrupt('schema record too short')
        (sid,) = _U16.unpack_from(buf, pos)
        name, pos = _string(buf, pos + 2, end)
        encoding, pos = _string(buf, pos, end)
        data, pos = _bytes(buf, pos, end)
        if sid != 0:
            self.schemas.setdefault(sid, Schema(sid, name, encoding, data))

    def _channel(self, buf, pos, end):
        if pos + 4 > end:
            raise _Corrupt('channel record too short')
        cid, sid = struct.unpack_from('<HH', buf, pos)
        topic, pos = _string(buf, pos + 4, end)
        encoding, pos = _string(buf, pos, end)
        meta, pos = _string_map(buf, pos, end)
        if cid not in self.channels:
            self.channels[cid] = Channel(cid, topic, encoding, self.schemas.get(sid), meta)

    def _message(self, buf, pos, end):
        """The message, or _SKIPPED when its topic is not wanted."""
        if pos + _MESSAGE_HEAD.size > end:
            raise _Corrupt('message record too short')
        cid, seq, log_time, pub_time = _MESSAGE_HEAD.unpack_from(buf, pos)
        channel = self.channels.get(cid)
        if channel is None:
            raise _Corrupt(f'message on channel {cid} before that channel was defined')
        if self.topics is not None and channel.topic not in self.topics:
            return _SKIPPED
        return Message(channel.topic, log_time, pub_time, seq,
                       bytes(buf[pos + _MESSAGE_HEAD.size:end]))

    def _chunk_records(self, buf, pos, end) -> bytes:
        if pos + _CHUNK_HEAD.size > end:
            raise _Corrupt('chunk record too short')
        _, _, size, crc = _CHUNK_HEAD.unpack_from(buf, pos)
        compression, pos = _string(buf, pos + _CHUNK_HEAD.size, end)
        if pos + 8 > end:
            raise _Corrupt('chunk records length past the record end')
        (n,) = _U64.unpack_from(buf, pos)
        pos += 8
        if pos + n > end:
            raise _Corrupt('chunk records past the record end')
        raw = buf[pos:pos + n]
        if compression == 'zstd':
            try:
                data = _zstd.decompress(raw, max_output_size=size)
            except zstandard.ZstdError as exc:
                raise _Corrupt(f'zstd chunk does not decompress: {exc}') from None
        elif compression == '':
            data = bytes(raw)
        else:
            raise _Corrupt(f'unsupported chunk compression {compression!r}')
        if len(data) != size:
            raise _Corrupt(f'chunk decompresses to {len(data)} bytes, header says {size}')
        if crc and zlib.crc32(data) != crc:
            raise _Corrupt('chunk CRC mismatch')
        return data

    def _records(self, buf, start: int, end: int) -> Iterator[tuple[int, int, int]]:
        """(opcode, body start, body end) of each whole record in buf[start:end]."""
        pos = start
        while pos < end:
            if end - pos < _RECORD_HEAD.size:
                raise _Corrupt(f'record header cut off at byte {pos}')
            opcode, length = _RECORD_HEAD.unpack_from(buf, pos)
            if opcode not in KNOWN_OPCODES:
                raise _Corrupt(f'unknown record opcode 0x{opcode:02x} at byte {pos}')
            body = pos + _RECORD_HEAD.size
            if length > MAX_RECORD or body + length > end:
                raise _Corrupt(f'record (opcode 0x{opcode:02x}) at byte {pos} is cut off')
            yield opcode, body, body + length
            pos = body + length

    def _inner(self, data: bytes) -> tuple[list[Message], int]:
        """The wanted messages of a chunk and how many messages it held."""
        out, count = [], 0
        for opcode, pos, end in self._records(data, 0, len(data)):
            if opcode == OP_MESSAGE:
                msg = self._message(data, pos, end)
                count += 1
                if msg is not _SKIPPED:
                    out.append(msg)
            elif opcode == OP_SCHEMA:
                self._schema(data, pos, end)
            elif opcode == OP_CHANNEL:
                self._channel(data, pos, end)
        return out, count

    def scan(self) -> Iterator[Message]:
        report = self.report
        if report.size == 0:
            raise BagError(f'{self.path}: the file is empty')
        with open(self.path, 'rb') as f:
            buf = mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ)
        try:
            if report.size < len(MAGIC) or buf[:len(MAGIC)] != MAGIC:
                raise BagError(f'{self.path}: not an MCAP file (bad magic bytes)')
            report.good_bytes = len(MAGIC)
            yield from self._scan(buf)
        finally:
            buf.close()

    def _scan(self, buf) -> Iterator[Message]:
        report, size = self.report, self.report.size
        records = self._records(buf, len(MAGIC), size)
        first = True
        while True:
            try:
                item = next(records, None)
                if item is None:
                    if first:
                        raise BagError(f'{self.path}: no MCAP header record (the file ends '
                                       'right after the magic bytes)')
                    report.stop_reason = report.stop_reason or 'file ends without a footer'
                    return
                opcode, pos, end = item
                if first and opcode != OP_HEADER:
                    raise BagError(f'{self.path}: not an MCAP file (no header record)')
                first = False
                messages = ()
                if opcode == OP_HEADER:
                    report.profile, p = _string(buf, pos, end)
                    report.library, _ = _string(buf, p, end)
                elif opcode == OP_FOOTER:
                    if buf[end:end + len(MAGIC)] != MAGIC:
                        raise _Corrupt('footer not followed by the closing magic bytes')
                    report.good_bytes = end + len(MAGIC)
                    report.complete = True
                    report.stop_reason = ''
                    return
                elif self.in_summary:
                    pass  # summary repeats what the data section held
                elif opcode == OP_DATA_END:
                    self.in_summary = True
                elif opcode == OP_SCHEMA:
                    self._schema(buf, pos, end)
                elif opcode == OP_CHANNEL:
                    self._channel(buf, pos, end)
                elif opcode == OP_MESSAGE:
                    msg = self._message(buf, pos, end)
                    report.messages += 1
                    messages = () if msg is _SKIPPED else (msg,)
                elif opcode == OP_METADATA:
                    name, p = _string(buf, pos, end)
                    data, _ = _string_map(buf, p, end)
                    report.metadata_records.append((name, data))
                elif opcode == OP_CHUNK:
                    report.chunks += 1
                    try:
                        messages, count = self._inner(self._chunk_records(buf, pos, end))
                        report.messages += count
                    except _Corrupt as exc:
                        # The chunk's framing is intact, so skip just this chunk.
                        report.bad_chunks += 1
                        report.chunk_errors.append(f'chunk at byte {pos}: {exc}')
                        messages = ()
                report.good_bytes = end
            except _Corrupt as exc:
                if first:
                    raise BagError(f'{self.path}: not a readable MCAP file ({exc})') from None
                report.stop_reason = str(exc)
                return
            yield from messages


# --- bags: a directory or one file ---------------------------------------------------------------

_INDEX = re.compile(r'_(\d+)\.mcap$')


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
    found = sorted((f for f in os.listdir(path) if f.endswith('.mcap')),
                   key=lambda f: (int(m.group(1)) if (m := _INDEX.search(f)) else -1, f))
    files = [f for f in listed if os.path.isfile(f)]
    files += [os.path.join(path, f) for f in found if os.path.join(path, f) not in files]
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
            scanner = _FileScanner(path, wanted)
            self.reports.append(scanner.report)
            try:
                yield from scanner.scan()
            finally:
                for channel in scanner.channels.values():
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
