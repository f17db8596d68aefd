"""Decodes the few CDR messages the analysis needs, straight from recorded bytes. Pure.

Plain CDR (XCDR1) as ROS 2 serialises it: a 4-byte encapsulation header (``00 01`` little
endian, ``00 00`` big endian), then fields aligned to their size counted from after the header.
Only std_msgs String / Float64MultiArray / Int64MultiArray and diagnostic_msgs DiagnosticArray
are needed; a malformed buffer raises :class:`CdrError`.
"""
from __future__ import annotations

import struct
from dataclasses import dataclass

import numpy as np


class CdrError(ValueError):
    pass


class _Reader:
    def __init__(self, data: bytes):
        if len(data) < 4:
            raise CdrError('shorter than the CDR encapsulation header')
        kind = data[1]
        if data[0] != 0 or kind not in (0, 1):
            raise CdrError(f'unsupported CDR encapsulation {data[:2].hex()}')
        self.little = kind == 1
        self.order = '<' if self.little else '>'
        self.data = data
        self.pos = 4

    def align(self, n: int) -> None:
        self.pos += (-(self.pos - 4)) % n

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise CdrError('message ends early')
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def scalar(self, fmt: str):
        size = struct.calcsize(fmt)
        self.align(size)
        return struct.unpack(self.order + fmt, self.take(size))[0]

    def u32(self) -> int:
        return self.scalar('I')

    def string(self) -> str:
        n = self.u32()
        raw = self.take(n)
        if n == 0 or raw[-1:] != b'\0':
            raise CdrError('string without its terminating NUL')
        try:
            return raw[:-1].decode('utf-8')
        except UnicodeDecodeError as exc:
            raise CdrError(f'string is not UTF-8: {exc.reason}') from None

    def array(self, dtype: str) -> np.ndarray:
        n = self.u32()
        item = np.dtype(dtype).itemsize
        if n:
            self.align(item)
        raw = self.take(n * item)
        return np.frombuffer(raw, dtype=np.dtype(dtype).newbyteorder(self.order)).astype(dtype)


@dataclass(frozen=True)
class MultiArray:
    labels: tuple[str, ...]
    sizes: tuple[int, ...]
    strides: tuple[int, ...]
    data_offset: int
    data: np.ndarray

    def matrix(self) -> np.ndarray:
        """The data as rows x columns (the contract's dense 2-D layout)."""
        if len(self.sizes) != 2:
            raise CdrError(f'expected a 2-D layout, got {len(self.sizes)} dimensions')
        rows, cols = self.sizes
        if self.data_offset != 0 or self.data.size != rows * cols:
            raise CdrError(f'{self.data.size} values for a {rows}x{cols} layout')
        return self.data.reshape(rows, cols)


def _multi_array(data: bytes, dtype: str) -> MultiArray:
    r = _Reader(data)
    labels, sizes, strides = [], [], []
    for _ in range(r.u32()):
        labels.append(r.string())
        sizes.append(r.u32())
        strides.append(r.u32())
    offset = r.u32()
    return MultiArray(tuple(labels), tuple(sizes), tuple(strides), offset, r.array(dtype))


def float64_multi_array(data: bytes) -> MultiArray:
    return _multi_array(data, 'float64')


def int64_multi_array(data: bytes) -> MultiArray:
    return _multi_array(data, 'int64')


def string(data: bytes) -> str:
    return _Reader(data).string()


def diagnostic_array(data: bytes) -> tuple[tuple[int, int], list[dict]]:
    """``((sec, nanosec), [{'level', 'name', 'message', 'hardware_id', 'values': {k: v}}])``."""
    r = _Reader(data)
    stamp = (r.scalar('i'), r.scalar('I'))
    r.string()  # frame_id
    statuses = []
    for _ in range(r.u32()):
        level = r.scalar('B')
        name, message, hardware_id = r.string(), r.string(), r.string()
        values = {}
        for _ in range(r.u32()):
            key = r.string()
            values[key] = r.string()
        statuses.append(dict(level=level, name=name, message=message,
                             hardware_id=hardware_id, values=values))
    return stamp, statuses
