"""A node's hot subscriptions, taken as bytes and drained straight from a small wait set.

rclpy's executors rebuild their wait set in Python on every wake-up, over every entity of the
node (an env node has a dozen services, timers and QoS event handlers): 300-800 us per message
on the lock-step path, more than everything else a step does. Here the lock-step subscriptions
are created with ``raw=True`` in a callback group the executor never runs (:class:`HotGroup`);
:func:`spin` waits on one wait set holding them and the handles of the node's other entities,
takes the queued messages of a ready hot subscription (up to DRAIN_LIMIT per wake-up, so a
flood cannot starve the timers) and hands the serialized bytes to its callback, and calls into
the executor only when one of the other entities is ready (a service request, a client's
answer): rarely, and never per lock-step message. Timers (plain callbacks, in our nodes) are
run directly when ready: the executor's pass costs milliseconds.
"""
from __future__ import annotations

import time

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             ShutdownException, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

from rl_runtime import writer_ids

# The longest a wait blocks: how late a signal (handled between waits) may be noticed.
WAIT_NS = 100_000_000
# Executor callbacks run per wake-up at most (the rest at the next one).
SLOW_PATH_LIMIT = 32
# Messages taken from one hot subscription per wake-up at most: a flood that arrives faster
# than it is taken must not starve the timers (diagnostics, republishing) and services.
DRAIN_LIMIT = 256


class HotGroup(CallbackGroup):
    """Subscriptions in this group are never run by the executor: the node's own hot group
    (``create_hot_subscription``) is drained by :func:`spin`; other instances are polled by
    their owner (the recorder, the live-view bridge)."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def create_hot_subscription(node, msg_type, topic: str, callback, qos, *,
                            with_writer: bool = False, max_bytes: int | None = None):
    """A subscription whose ``callback(data: bytes)`` :func:`spin` calls for every message,
    serialized as received (decode with the contract's ``*_raw``-aware codecs).
    ``with_writer``: ``callback(data, gid)`` with the publisher's GID (None where the
    middleware gives none; see :mod:`rl_runtime.writer_ids`). ``max_bytes``: a longer message
    is handed over as ``b''`` without being copied into Python, and a participant that floods
    them is ignored by DDS (where the middleware allows; :func:`ignored_participants`)."""
    group = getattr(node, '_rl_hot_group', None)
    if group is None:
        group = node._rl_hot_group = HotGroup()
    subscription = node.create_subscription(msg_type, topic, callback, qos, raw=True,
                                            callback_group=group)
    if with_writer or max_bytes is not None:
        subscription._rl_writer_take = writer_ids.writer_take(
            subscription, max_bytes, writer_ids.dds_participant(node))
        subscription._rl_with_writer = with_writer
    return subscription


def takes_writers(subscription) -> bool:
    """Whether ``subscription``'s callback gets each message's writer GID (the middleware
    hands it over)."""
    return getattr(subscription, '_rl_writer_take', None) is not None


def lost_messages(subscription, participant: bytes | None) -> tuple[int, int]:
    """(messages of ``participant``'s writers, of all other writers) that the middleware
    dropped before ``subscription`` took them (see :class:`writer_ids.WriterTake`); (0, 0)
    where it does not take writers."""
    take = getattr(subscription, '_rl_writer_take', None)
    if take is None:
        return 0, 0
    own = sum(n for gid, n in take.lost.items()
              if gid[:writer_ids.GUID_PREFIX_BYTES] == participant)
    return own, sum(take.lost.values()) - own


def take_only_from(subscription, participant: bytes | None,
                   max_bytes: int | None = None) -> None:
    """Messages of ``subscription`` (created ``with_writer``) from any participant but
    ``participant`` (a GUID prefix; None: any), and messages longer than ``max_bytes`` (None:
    any length), reach its callback as ``b''``, with their GID, and are not copied into Python;
    another participant that floods the longer ones is ignored by DDS."""
    take = getattr(subscription, '_rl_writer_take', None)
    if take is not None:
        take.only_from, take.max_bytes = participant, max_bytes


def spare_participants(node, spared) -> None:
    """``spared(prefix) -> bool``: the participants DDS must never be told to ignore for
    ``node``, however they flood (see :class:`writer_ids.DdsParticipant`)."""
    dds = writer_ids.dds_participant(node)
    if dds is not None:
        dds.spared = spared


def graph_participants(endpoints) -> set[bytes]:
    """The participants (GUID prefixes) of ``get_*_info_by_topic`` endpoints."""
    return {writer_ids.participant(bytes(info.endpoint_gid)) for info in endpoints}


def ignored_participants(node) -> int:
    """How many participants DDS ignores for ``node`` (floods of oversized messages); each
    newly ignored one is logged once, with why (call it from a timer, never per message)."""
    dds = getattr(node, '_rl_dds_participant', None)
    if not dds:
        return 0
    reported = node.__dict__.setdefault('_rl_ignored_reported', set())
    for prefix, reason in dds.ignored.items():
        if prefix not in reported:
            reported.add(prefix)
            node.get_logger().warn(f'ignoring DDS participant {prefix.hex()} from now on: '
                                   f'{reason}')
    return len(dds.ignored)


class _Entities:
    """The handles the hot wait set holds, rebuilt after the slow path ran (callbacks may
    create entities)."""

    def __init__(self, node, executor):
        hot_group = getattr(node, '_rl_hot_group', None)
        subscriptions = list(node.subscriptions)
        self.hot = [s for s in subscriptions if s.callback_group is hot_group]
        # As the executor: a subscription whose group never executes (one its node polls by
        # itself, as the recorder does) is not waited on, or every message would wake us.
        self.slow_subscriptions = [s for s in subscriptions if s.callback_group is not hot_group
                                   and s.callback_group.can_execute(s)]
        self.timers = list(node.timers)
        self.services = list(node.services)
        self.clients = list(node.clients)
        # Not the executor's own guard: it wakes the executor for tasks our nodes never
        # create, and would cost an extra pass through the executor after every timer.
        self.guards = list(node.guards)
        self.hot_by_pointer = {s.handle.pointer: s for s in self.hot}
        self.wait_set = _rclpy.WaitSet(
            len(self.hot) + len(self.slow_subscriptions), len(self.guards), len(self.timers),
            len(self.clients), len(self.services), 0, node.context.handle)

    def wait(self, timeout_ns: int = WAIT_NS) -> tuple[list, list, bool]:
        """Blocks until something is ready; returns (ready hot subscriptions, ready timers,
        other work for the executor?)."""
        ws = self.wait_set
        ws.clear_entities()
        for s in self.hot:
            ws.add_subscription(s.handle)
        for s in self.slow_subscriptions:
            ws.add_subscription(s.handle)
        for t in self.timers:
            ws.add_timer(t.handle)
        for c in self.clients:
            ws.add_client(c.handle)
        for s in self.services:
            ws.add_service(s.handle)
        for g in self.guards:
            ws.add_guard_condition(g.handle)
        ws.wait(timeout_ns)
        ready = ws.get_ready_entities('subscription')
        hot = [self.hot_by_pointer[p] for p in ready if p in self.hot_by_pointer]
        timers_ready = ws.get_ready_entities('timer')
        timers = [t for t in self.timers if t.handle.pointer in timers_ready] \
            if timers_ready else []
        other = len(ready) > len(hot) or bool(
            ws.get_ready_entities('service') or ws.get_ready_entities('client')
            or ws.get_ready_entities('guard_condition'))
        return hot, timers, other


def fire(timer) -> None:
    """Runs a ready timer's callback as the executor would (resetting the timer first), without
    the executor's pass over every entity of the node: a plain callback, called at once."""
    try:
        with timer.handle:
            if not timer.handle.is_timer_ready():
                return
            timer.handle.call_timer()
    except InvalidHandle:   # destroyed meanwhile
        return
    timer.callback()


class HotStats:
    """What the hot path did for a node: messages taken and the time its callbacks took
    (the node's own work per message, for diagnostics and the benchmark's breakdown)."""

    def __init__(self):
        self.messages = 0
        self.busy_ns = 0


def stats(node) -> HotStats:
    found = getattr(node, '_rl_hot_stats', None)
    if found is None:
        found = node._rl_hot_stats = HotStats()
    return found


def drain(subscription, counters: HotStats | None = None, limit: int = DRAIN_LIMIT) -> int:
    """Hands the messages queued on ``subscription`` to its callback, at most ``limit`` (the
    rest at the next wake-up); returns how many."""
    taken = 0
    handle, msg_type, callback = subscription.handle, subscription.msg_type, \
        subscription.callback
    with_writer = getattr(subscription, '_rl_with_writer', False)
    writer_take = getattr(subscription, '_rl_writer_take', None)
    clock = time.perf_counter_ns
    while taken < limit:
        if writer_take is not None:
            message = writer_take.take()
        else:
            with handle:
                message = handle.take_message(msg_type, True)
        if message is None:
            break
        start = clock()
        if with_writer:
            callback(message[0], message[1] if writer_take is not None else None)
        else:
            callback(message[0])
        if counters is not None:
            counters.busy_ns += clock() - start
        taken += 1
    if counters is not None:
        counters.messages += taken
    return taken


def run_slow_path(executor, limit: int = SLOW_PATH_LIMIT) -> int:
    """Runs the executor's ready callbacks without waiting; returns how many ran."""
    ran = 0
    while ran < limit:
        try:
            handler, _, _ = executor.wait_for_ready_callbacks(timeout_sec=0)
        except (TimeoutException, ShutdownException, ConditionReachedException):
            break
        handler()
        if handler.exception() is not None:
            raise handler.exception()
        ran += 1
    return ran


class Spinner:
    """Spins one node: its hot subscriptions drained as bytes, the rest through ``executor``
    (which must hold the node). :meth:`spin_once` for monitors that spin a while at a time."""

    def __init__(self, node, executor):
        self.node, self.executor = node, executor
        self.counters = stats(node)
        self.entities = _Entities(node, executor)

    def spin_once(self, timeout_ns: int = WAIT_NS) -> None:
        hot, timers, other = self.entities.wait(timeout_ns)
        for subscription in hot:
            drain(subscription, self.counters)
        for timer in timers:
            fire(timer)
        if other:
            run_slow_path(self.executor)
        if timers or other:   # callbacks may have created entities
            self.entities = _Entities(self.node, self.executor)


def spin(node, executor) -> None:
    """Spins ``node`` (already added to ``executor``) until the context shuts down."""
    context = node.context
    try:
        spinner = Spinner(node, executor)
        while context.ok():
            spinner.spin_once()
    except ExternalShutdownException:
        return
    except Exception:  # noqa: BLE001 - rcl refuses a wait set once the context is shut down
        if context.ok():
            raise
