"""std_msgs ``Float64MultiArray`` / ``Int64MultiArray`` as serialized CDR bytes, without
building message objects: what the nodes' hot path sends and takes.

rclpy publishes ``bytes`` as a pre-serialized message and a ``raw=True`` subscription hands them
over as received; building and taking ``MultiArrayLayout`` / ``MultiArrayDimension`` objects
costs more than the rest of a step. The layout (XCDR1, little endian, alignment counted from
the end of the 4-byte encapsulation header)::

    00 01 00 00                         encapsulation: CDR_LE
    u32 dims                            layout.dim, a sequence
      u32 len, label bytes, NUL, pad4   each MultiArrayDimension: label (string) ...
      u32 size, u32 stride              ... size, stride
    u32 data_offset
    u32 count, pad8                     data, a sequence of float64 / int64
    count * 8 bytes

A test checks both directions against ``rclpy.serialization`` for every shape we send.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

ENCAPSULATION_LE = b'\x00\x01\x00\x00'
_U32 = struct.Struct('<I')
_U32X2 = struct.Struct('<II')
HEADER_BYTES = 4


class CdrError(ValueError):
    """Bytes that are not a serialized MultiArray we can read."""


@dataclass(frozen=True)
class ArrayMessage:
    """A MultiArray's layout and data, as a numpy view of the message's own buffer."""
    labels: tuple[str, ...]
    sizes: tuple[int, ...]
    strides: tuple[int, ...]
    data_offset: int
    data: np.ndarray


def _pad(position: int, alignment: int) -> int:
    """Padding to put ``position`` (counted from the start of the buffer) on ``alignment``,
    counted from the end of the encapsulation header."""
    return (-(position - HEADER_BYTES)) % alignment


@lru_cache(maxsize=256)
def _prefix(labels: tuple[str, ...], sizes: tuple[int, ...], strides: tuple[int, ...],
            data_offset: int, count: int) -> bytes:
    out = bytearray(ENCAPSULATION_LE)
    out += _U32.pack(len(labels))
    for label, size, stride in zip(labels, sizes, strides):
        text = label.encode('utf-8') + b'\x00'
        out += _U32.pack(len(text)) + text
        out += b'\x00' * _pad(len(out), 4)
        out += _U32X2.pack(size, stride)
    out += _U32.pack(data_offset) + _U32.pack(count)
    out += b'\x00' * _pad(len(out), 8)
    return bytes(out)


def encode(labels: tuple[str, ...], sizes: tuple[int, ...], strides: tuple[int, ...],
           data_offset: int, data: np.ndarray) -> bytes:
    """The serialized message; ``data`` is float64 (Float64MultiArray) or int64."""
    data = np.ascontiguousarray(data)
    return _prefix(tuple(labels), tuple(int(s) for s in sizes), tuple(int(s) for s in strides),
                   int(data_offset), int(data.size)) + data.tobytes()


def decode(buffer: bytes, dtype, max_count: int | None = None) -> ArrayMessage:
    """Parses ``buffer``; the data is a read-only view of it. ``max_count`` refuses a message
    with more values than the receiver could use before anything is copied."""
    view = memoryview(buffer)
    end = len(view)
    if end < HEADER_BYTES + 4 or bytes(view[:4]) != ENCAPSULATION_LE:
        raise CdrError('not little-endian CDR' if end >= 4 else 'too short for CDR')
    pos = HEADER_BYTES

    def u32() -> int:
        nonlocal pos
        if pos + 4 > end:
            raise CdrError('message ends inside its layout')
        value = _U32.unpack_from(view, pos)[0]
        pos += 4
        return value

    dims = u32()
    if dims > 16:
        raise CdrError(f'{dims} layout dimensions')
    labels, sizes, strides = [], [], []
    for _ in range(dims):
        length = u32()
        if length == 0 or pos + length > end:
            raise CdrError('a dimension label runs past the message')
        raw = bytes(view[pos:pos + length])
        if raw[-1:] != b'\x00':
            raise CdrError('a dimension label is not NUL-terminated')
        try:
            labels.append(raw[:-1].decode('utf-8'))
        except UnicodeDecodeError:
            raise CdrError('a dimension label is not UTF-8') from None
        pos += length
        pos += _pad(pos, 4)
        sizes.append(u32())
        strides.append(u32())
    data_offset = u32()
    count = u32()
    if max_count is not None and count > max_count:
        raise CdrError(f'{count} values, more than the {max_count} accepted')
    pos += _pad(pos, 8)
    if pos + 8 * count != end:
        raise CdrError(f'{count} values announced, {max(end - pos, 0)} bytes present')
    data = np.frombuffer(buffer, dtype=dtype, count=count, offset=pos)
    return ArrayMessage(tuple(labels), tuple(sizes), tuple(strides), data_offset, data)


def from_message(msg) -> ArrayMessage:
    """The same view of a message object (tools and tests hand those over)."""
    typecode = getattr(msg.data, 'typecode', None)
    dtype = np.int64 if typecode == 'q' or type(msg).__name__ == 'Int64MultiArray' \
        else np.float64
    data = np.frombuffer(msg.data, dtype=dtype) if typecode in ('d', 'q') \
        else np.asarray(msg.data, dtype=dtype)
    dims = msg.layout.dim
    return ArrayMessage(tuple(d.label for d in dims), tuple(int(d.size) for d in dims),
                        tuple(int(d.stride) for d in dims), int(msg.layout.data_offset), data)
