"""A node's hot subscriptions, taken as bytes and drained straight from a small wait set.

rclpy's executors rebuild their wait set in Python on every wake-up, over every entity of the
node (an env node has a dozen services, timers and QoS event handlers): 300-800 us per message
on the lock-step path, more than everything else a step does. Here the lock-step subscriptions
are created with ``raw=True`` in a callback group the executor never runs (:class:`HotGroup`);
:func:`spin` waits on one wait set holding them and the handles of the node's other entities,
takes *every* queued message of a ready hot subscription and hands the serialized bytes to its
callback, and calls into the executor only when one of the other entities is ready (a timer,
a service request, a description): rarely, and never per lock-step message.
"""
from __future__ import annotations

from rclpy.callback_groups import CallbackGroup
from rclpy.executors import (ConditionReachedException, ExternalShutdownException,
                             ShutdownException, TimeoutException)
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy

# The longest a wait blocks: how late a signal (handled between waits) may be noticed.
WAIT_NS = 100_000_000
# Executor callbacks run per wake-up at most (the rest at the next one).
SLOW_PATH_LIMIT = 32


class HotGroup(CallbackGroup):
    """Subscriptions in this group are taken by :func:`spin`, never by the executor."""

    def can_execute(self, entity) -> bool:
        return False

    def beginning_execution(self, entity) -> bool:
        return False

    def ending_execution(self, entity) -> None:
        pass


def create_hot_subscription(node, msg_type, topic: str, callback, qos):
    """A subscription whose ``callback(data: bytes)`` :func:`spin` calls for every message,
    serialized as received (decode with the contract's ``*_raw``-aware codecs)."""
    group = getattr(node, '_rl_hot_group', None)
    if group is None:
        group = node._rl_hot_group = HotGroup()
    return node.create_subscription(msg_type, topic, callback, qos, raw=True,
                                    callback_group=group)


class _Entities:
    """The handles the hot wait set holds, rebuilt after the slow path ran (callbacks may
    create entities)."""

    def __init__(self, node, executor):
        hot_group = getattr(node, '_rl_hot_group', None)
        subscriptions = list(node.subscriptions)
        self.hot = [s for s in subscriptions if s.callback_group is hot_group]
        self.slow_subscriptions = [s for s in subscriptions if s.callback_group is not hot_group]
        self.timers = list(node.timers)
        self.services = list(node.services)
        self.clients = list(node.clients)
        self.guards = list(node.guards) + [executor._guard]  # noqa: SLF001 - executor.wake()
        self.hot_by_pointer = {s.handle.pointer: s for s in self.hot}
        self.wait_set = _rclpy.WaitSet(
            len(self.hot) + len(self.slow_subscriptions), len(self.guards), len(self.timers),
            len(self.clients), len(self.services), 0, node.context.handle)

    def wait(self) -> tuple[list, bool]:
        """Blocks until something is ready; returns (ready hot subscriptions, slow work?)."""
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
        ws.wait(WAIT_NS)
        ready = ws.get_ready_entities('subscription')
        hot = [self.hot_by_pointer[p] for p in ready if p in self.hot_by_pointer]
        slow = len(ready) > len(hot) or bool(
            ws.get_ready_entities('timer') or ws.get_ready_entities('service')
            or ws.get_ready_entities('client') or ws.get_ready_entities('guard_condition'))
        return hot, slow


def drain(subscription) -> int:
    """Hands every message queued on ``subscription`` to its callback; returns how many."""
    taken = 0
    handle, msg_type, callback = subscription.handle, subscription.msg_type, \
        subscription.callback
    while True:
        with handle:
            message = handle.take_message(msg_type, True)
        if message is None:
            return taken
        callback(message[0])
        taken += 1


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


def spin(node, executor) -> None:
    """Spins ``node`` (already added to ``executor``) until the context shuts down."""
    context = node.context
    entities = _Entities(node, executor)
    while context.ok():
        hot, slow = entities.wait()
        for subscription in hot:
            drain(subscription)
        if slow:
            try:
                run_slow_path(executor)
            except ExternalShutdownException:
                return
            entities = _Entities(node, executor)
