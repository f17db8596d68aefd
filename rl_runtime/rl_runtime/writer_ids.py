"""Which DDS participant published a message: what rclpy 7.1 does not tell a subscriber.

rcl hands every taken message over with its publisher's GID (``rmw_message_info_t``), but
rclpy's ``take_message`` drops it. :class:`WriterTake` takes serialized messages through rcl
itself (ctypes, the same call rclpy makes) and returns ``(bytes, gid)``. With an RTPS middleware
(Fast DDS, Cyclone DDS, Connext) a GID is the writer's GUID, whose first 12 bytes, the GUID
prefix, name the participant: the process (ROS context) that created the writer. So a
subscriber can tell the env node's state writer from anybody else's, whatever the messages
say: :func:`participant` is what the agent binds an env run to.

A participant that floods a subscription with messages longer than any valid one (a
subscription's ``max_bytes``) is ignored by DDS itself after IGNORE_OVERSIZED_AFTER of them
(:class:`DdsParticipant`, Fast DDS's ``DomainParticipant::ignore_participant``): its traffic is
then dropped where it is received, before reassembly, history or any copy, so a full-rate flood
of megabyte messages costs its first few only. A valid node never sends one.

This identifies writers as DDS assigns them; it does not authenticate them (a crafted RTPS
packet can claim any GUID prefix: only DDS Security does that, see docs/security.md). Where
the ctypes binding is not available, :func:`writer_take` returns None and callers accept
every writer: :func:`require` makes a node say so at start-up (or refuse to start, where the
user asked for the binding), and :data:`UNBOUND` is the warning its diagnostics carry. Where
ignoring is not available (another middleware), floods are refused and counted, message by
message.
"""
from __future__ import annotations

import ctypes
import os

from rl_core.config import ConfigError

# RTPS middlewares: GIDs are GUIDs, whose 12-byte prefix is the participant.
RTPS_MIDDLEWARES = ('rmw_fastrtps_cpp', 'rmw_fastrtps_dynamic_cpp', 'rmw_cyclonedds_cpp',
                    'rmw_connextdds')
GUID_PREFIX_BYTES = 12
GID_BYTES = 16                       # RMW_GID_STORAGE_SIZE in Jazzy
RCL_RET_OK = 0
RCL_RET_SUBSCRIPTION_TAKE_FAILED = 401
# Messages longer than any valid one after which their participant is ignored by DDS: a valid
# node sends none, and a flood is cut off after these.
IGNORE_OVERSIZED_AFTER = 10
# Participants whose oversized messages are counted at most (a crafted stack can claim a new
# GUID prefix per message; beyond this the counts start over).
MAX_TRACKED = 1024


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


REQUIRE_PARAMETER = 'require_writer_ids'
REQUIRE_DOC = ('Refuse to start when the middleware gives no writer ids, so that the binding '
               'to the peer\'s DDS participant (docs/security.md) cannot hold; false: start, '
               'say so at ERROR level and warn in every diagnostics message.')
UNBOUND = ('no writer ids from this middleware: messages of every DDS participant are '
           'accepted (docs/security.md)')


def available() -> bool:
    """Whether subscriptions can take each message's writer (the ctypes binding to rcl)."""
    return _libraries() is not None


def require(logger, required: bool) -> bool:
    """At a node's start: whether writers can be told apart. When they cannot, raises a
    ConfigError naming REQUIRE_PARAMETER if ``required``, else logs it at ERROR level."""
    if available():
        return True
    if required:
        raise ConfigError(REQUIRE_PARAMETER, UNBOUND)
    logger.error(UNBOUND)
    return False


class _InstanceHandle(ctypes.Structure):               # Fast DDS 2.x InstanceHandle_t
    _fields_ = [('value', ctypes.c_uint8 * 16), ('has_been_set', ctypes.c_bool)]


# Fast DDS 2.x (Jazzy's rmw_fastrtps_cpp), C++ functions by their mangled names.
_GET_PARTICIPANT = '_ZN16rmw_fastrtps_cpp22get_domain_participantEP10rmw_node_s'
_IGNORE_PARTICIPANT = ('_ZN8eprosima7fastdds3dds17DomainParticipant18ignore_participantERKNS_'
                       '8fastrtps4rtps16InstanceHandle_tE')
_PARTICIPANT_GUID = '_ZNK8eprosima7fastdds3dds17DomainParticipant4guidEv'
PARTICIPANT_ENTITY_ID = bytes((0, 0, 1, 0xC1))        # ENTITYID_RTPSParticipant
RETCODE_OK = 0


class DdsParticipant:
    """A node's DDS participant, for what rclpy does not offer: :meth:`ignore` another
    participant (irreversibly: every message of it is dropped on arrival, in every subscription
    of this process). ``ignored``: the participants ignored, each with the reason given.
    ``spared(prefix)``: the node's rule for participants never to ignore (those that take part
    in its run: ignoring one by mistake could stop the run for good)."""

    def __init__(self, node, functions):
        rcl, get_participant, self._ignore, guid = functions
        with node.handle:
            rmw_node = rcl.rcl_node_get_rmw_handle(node.handle.pointer)
        self.pointer = get_participant(rmw_node) if rmw_node else None
        if not self.pointer:
            raise OSError('no DDS participant')
        self.own_prefix = ctypes.string_at(guid(self.pointer), GUID_PREFIX_BYTES)
        self.ignored: dict[bytes, str] = {}
        self.spared = lambda prefix: False

    def ignore(self, prefix: bytes, reason: str) -> bool:
        """Ignores the participant with GUID prefix ``prefix``; False when it is spared, our
        own, or DDS refused."""
        if prefix in self.ignored:
            return True
        if prefix == self.own_prefix or self.spared(prefix):
            return False
        handle = _InstanceHandle()
        ctypes.memmove(handle.value, prefix + PARTICIPANT_ENTITY_ID, 16)
        handle.has_been_set = True
        if self._ignore(self.pointer, ctypes.byref(handle)) != RETCODE_OK:
            return False
        self.ignored[prefix] = reason
        return True


_DDS_FUNCTIONS = None


def _dds_functions():
    """(rcl, get_domain_participant, ignore_participant, guid) of Fast DDS 2.x, or None."""
    global _DDS_FUNCTIONS
    if _DDS_FUNCTIONS is None:
        try:
            from rclpy.utilities import get_rmw_implementation_identifier
            libraries = _libraries()
            if get_rmw_implementation_identifier() != 'rmw_fastrtps_cpp' or not libraries:
                raise OSError('not rmw_fastrtps_cpp')
            rcl = libraries[0]
            rcl.rcl_node_get_rmw_handle.argtypes = [ctypes.c_void_p]
            rcl.rcl_node_get_rmw_handle.restype = ctypes.c_void_p
            rmw = ctypes.CDLL('librmw_fastrtps_cpp.so', mode=os.RTLD_NOLOAD)
            get_participant = getattr(rmw, _GET_PARTICIPANT)
            get_participant.argtypes, get_participant.restype = [ctypes.c_void_p], ctypes.c_void_p
            fastdds = ctypes.CDLL('libfastrtps.so.2.14', mode=os.RTLD_NOLOAD)
            ignore = getattr(fastdds, _IGNORE_PARTICIPANT)
            ignore.argtypes = [ctypes.c_void_p, ctypes.POINTER(_InstanceHandle)]
            ignore.restype = ctypes.c_uint32
            guid = getattr(fastdds, _PARTICIPANT_GUID)
            guid.argtypes, guid.restype = [ctypes.c_void_p], ctypes.c_void_p
            _DDS_FUNCTIONS = (rcl, get_participant, ignore, guid)
        except (OSError, AttributeError, ImportError):
            _DDS_FUNCTIONS = False
    return _DDS_FUNCTIONS or None


def dds_participant(node) -> DdsParticipant | None:
    """The node's :class:`DdsParticipant` (one per node object), or None where the middleware
    is not Fast DDS 2.x."""
    found = getattr(node, '_rl_dds_participant', None)
    if found is None:
        functions = _dds_functions()
        try:
            found = DdsParticipant(node, functions) if functions else False
        except OSError:
            found = False
        node._rl_dds_participant = found
    return found or None


class WriterTake:
    """``take()`` -> ``(serialized bytes, publisher gid)`` or None when nothing is queued.
    A message longer than ``max_bytes``, or written by a participant other than ``only_from``
    (a GUID prefix; None: any), comes as ``b''`` (what every decoder refuses as malformed)
    without being copied into Python: a flood of oversized or foreign messages costs the copy
    out of the middleware only, not a fresh megabyte-sized bytes object each.

    ``lost``: per writer GID, how many of its messages the middleware dropped before they
    could be taken (gaps in the writer's sequence numbers after its first message taken: the
    reader's history overflowed, or the writer no longer held them to repair a loss). A
    KEEP_LAST reader drops silently: no "message lost" event is raised for it.

    With ``dds`` (the node's :class:`DdsParticipant`), a participant other than ``only_from``
    that sent IGNORE_OVERSIZED_AFTER messages longer than ``max_bytes`` is ignored by DDS."""

    def __init__(self, subscription, libraries, max_bytes: int | None = None,
                 dds: DdsParticipant | None = None):
        self.rcl, self.rcutils = libraries
        self.handle = subscription.handle
        self.topic = subscription.topic_name
        self.max_bytes = max_bytes
        self.only_from: bytes | None = None
        self.dds = dds
        self.oversized: dict[bytes, int] = {}   # per participant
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
            if self.max_bytes is not None and length > self.max_bytes:
                self._count_oversized(gid[:GUID_PREFIX_BYTES])
                return b'', gid
            if self.only_from is not None and gid[:GUID_PREFIX_BYTES] != self.only_from:
                return b'', gid
            return ctypes.string_at(self.message.buffer, length), gid
        if ret != RCL_RET_SUBSCRIPTION_TAKE_FAILED:
            self.rcutils.rcutils_reset_error()
            raise RuntimeError(f'rcl_take_serialized_message failed ({ret})')
        return None

    def _count_oversized(self, prefix: bytes) -> None:
        if len(self.oversized) >= MAX_TRACKED:
            self.oversized.clear()
        count = self.oversized[prefix] = self.oversized.get(prefix, 0) + 1
        if count == IGNORE_OVERSIZED_AFTER and self.dds is not None \
                and prefix != self.only_from:
            self.dds.ignore(prefix, f'{count} messages on {self.topic} longer than any valid '
                                    f'one ({self.max_bytes} bytes)')

    def __del__(self):
        rcutils = getattr(self, 'rcutils', None)
        if rcutils is not None:
            rcutils.rcutils_uint8_array_fini(ctypes.byref(self.message))


def writer_take(subscription, max_bytes: int | None = None,
                dds: DdsParticipant | None = None) -> WriterTake | None:
    """A :class:`WriterTake` for a ``raw=True`` subscription, or None where GIDs are not
    available (another middleware, no ctypes binding)."""
    libraries = _libraries()
    return None if libraries is None else WriterTake(subscription, libraries, max_bytes, dds)


def participant(gid: bytes | None) -> bytes | None:
    """The participant (GUID prefix) of a writer's GID; None for an unknown writer."""
    return None if gid is None else gid[:GUID_PREFIX_BYTES]
