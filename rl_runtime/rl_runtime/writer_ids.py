"""Which DDS participant published a message: what rclpy 7.1 does not tell a subscriber.

rcl hands every taken message over with its publisher's GID (``rmw_message_info_t``), but
rclpy's ``take_message`` drops it. :class:`WriterTake` takes serialized messages through rcl
itself (ctypes, the same call rclpy makes) and returns ``(bytes, gid)``. With an RTPS middleware
(Fast DDS, Cyclone DDS, Connext) a GID is the writer's GUID, whose first 12 bytes, the GUID
prefix, name the participant: the process (ROS context) that created the writer. So a
subscriber can tell the env node's state writer from anybody else's, whatever the messages
say: :func:`participant` is what the agent binds an env run to.

This identifies writers as DDS assigns them; it does not authenticate them (a crafted RTPS
packet can claim any GUID prefix: only DDS Security does that, see docs/security.md). Where
the ctypes binding is not available, :func:`writer_take` returns None and callers accept
every writer, as before.
"""
from __future__ import annotations

import ctypes
import os

# RTPS middlewares: GIDs are GUIDs, whose 12-byte prefix is the participant.
RTPS_MIDDLEWARES = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp', 'rmw_cyclonedds_cpp',
                    'rmw_connextdds')
GUID_PREFIX_BYTES = 12
GID_BYTES = 16                       # RMW_GID_STORAGE_SIZE in Jazzy
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401


class _Allocator(ctypes.Structure):
    _fields_ = [('allocate', ctypes.c_void_p), ('deallocate', ctypes.c_void_p),
                ('reallocate', ctypes.c_void_p), ('zero_allocate', ctypes.c_void_p),
                ('state', ctypes.c_void_p)]


class _SerializedMessage(ctypes.Structure):          # rcutils_uint8_array_t
    _fields_ = [('buffer', ctypes.c_void_p), ('buffer_length', ctypes.c_size_t),
                ('buffer_capacity', ctypes.c_size_t), ('allocator', _Allocator)]


class _Gid(ctypes.Structure):                          # rmw_gid_t
    _fields_ = [('implementation_identifier', ctypes.c_char_p),
                ('data', ctypes.c_uint8 * GID_BYTES)]


class _MessageInfo(ctypes.Structure):                  # rmw_message_info_t
    _fields_ = [('source_timestamp', ctypes.c_int64), ('received_timestamp', ctypes.c_int64),
                ('publication_sequence_number', ctypes.c_uint64),
                ('reception_sequence_number', ctypes.c_uint64),
                ('publisher_gid', _Gid), ('from_intra_process', ctypes.c_bool)]


_LIBS = None


def _libraries():
    """(rcl, rcutils) as rclpy loaded them, or None."""
    global _LIBS
    if _LIBS is None:
        try:
            from rclpy.impl.implementation_singleton import rclpy_implementation  # noqa: F401
            from rclpy.utilities import get_rmw_implementation_identifier
            if get_rmw_implementation_identifier() not in RTPS_MIDDLEWARES:
                raise OSError('not an RTPS middleware')
            rcl = ctypes.CDLL('librcl.so', mode=os.RTLD_NOLOAD)
            rcutils = ctypes.CDLL('librcutils.so', mode=os.RTLD_NOLOAD)
            rcl.rcl_take_serialized_message.argtypes = [
                ctypes.c_void_p, ctypes.POINTER(_SerializedMessage),
                ctypes.POINTER(_MessageInfo), ctypes.c_void_p]
            rcl.rcl_take_serialized_message.restype = ctypes.c_int
            rcutils.rcutils_get_default_allocator.restype = _Allocator
            rcutils.rcutils_uint8_array_init.argtypes = [
                ctypes.POINTER(_SerializedMessage), ctypes.c_size_t,
                ctypes.POINTER(_Allocator)]
            rcutils.rcutils_uint8_array_fini.argtypes = [ctypes.POINTER(_SerializedMessage)]
            rcutils.rcutils_reset_error.argtypes = []
            _LIBS = (rcl, rcutils)
        except (OSError, AttributeError, ImportError):
            _LIBS = False
    return _LIBS or None


class WriterTake:
    """``take()`` -> ``(serialized bytes, publisher gid)`` or None when nothing is queued.
    A message longer than ``max_bytes``, or written by a participant other than ``only_from``
    (a GUID prefix; None: any), comes as ``b''`` (what every decoder refuses as malformed)
    without being copied into Python: a flood of oversized or foreign messages costs the copy
    out of the middleware only, not a fresh megabyte-sized bytes object each.

    ``lost``: per writer GID, how many of its messages the middleware dropped before they
    could be taken (gaps in the writer's sequence numbers after its first message taken: the
    reader's history overflowed, or the writer no longer held them to repair a loss). A
    KEEP_LAST reader drops silently: no "message lost" event is raised for it."""

    def __init__(self, subscription, libraries, max_bytes: int | None = None):
        self.rcl, self.rcutils = libraries
        self.handle = subscription.handle
        self.max_bytes = max_bytes
        self.only_from: bytes | None = None
        self.last_sequence: dict[bytes, int] = {}
        self.lost: dict[bytes, int] = {}
        self.message = _SerializedMessage()
        self.info = _MessageInfo()
        allocator = self.rcutils.rcutils_get_default_allocator()
        if self.rcutils.rcutils_uint8_array_init(ctypes.byref(self.message), 4096,
                                                 ctypes.byref(allocator)) != RCL_RET_OK:
            raise MemoryError('rcutils_uint8_array_init failed')
        self._take = self.rcl.rcl_take_serialized_message
        self._message_ref = ctypes.byref(self.message)
        self._info_ref = ctypes.byref(self.info)

    def take(self):
        with self.handle:
            ret = self._take(self.handle.pointer, self._message_ref, self._info_ref, None)
        if ret == RCL_RET_OK:
            gid = bytes(self.info.publisher_gid.data)
            sequence = self.info.publication_sequence_number
            last = self.last_sequence.get(gid)
            self.last_sequence[gid] = sequence
            if last is not None and sequence > last + 1:
                self.lost[gid] = self.lost.get(gid, 0) + sequence - last - 1
            length = self.message.buffer_length
            if (self.max_bytes is not None and length > self.max_bytes) or (
                    self.only_from is not None and gid[:GUID_PREFIX_BYTES] != self.only_from):
                return b'', gid
            return ctypes.string_at(self.message.buffer, length), gid
        if ret != RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            self.rcutils.rcutils_reset_error()
            raise RuntimeError(f'rcl_take_serialized_message failed ({ret})')
        return None

    def __del__(self):
        rcutils = getattr(self, 'rcutils', None)
        if rcutils is not None:
            rcutils.rcutils_uint8_array_fini(ctypes.byref(self.message))


def writer_take(subscription, max_bytes: int | None = None) -> WriterTake | None:
    """A :class:`WriterTake` for a ``raw=True`` subscription, or None where GIDs are not
    available (another middleware, no ctypes binding)."""
    libraries = _libraries()
    return None if libraries is None else WriterTake(subscription, libraries, max_bytes)


def participant(gid: bytes | None) -> bytes | None:
    """The participant (GUID prefix) of a writer's GID; None for an unknown writer."""
    return None if gid is None else gid[:GUID_PREFIX_BYTES]
