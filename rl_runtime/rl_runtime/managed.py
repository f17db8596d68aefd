"""Managed nodes: ROS 2's node lifecycle (rclpy.lifecycle) over a node that builds everything
from its parameters, as Nav2's and ros2_control's nodes do, so that a run can be paused,
reconfigured and resumed without restarting its processes.

  configure   ``build()``: everything the node makes from its parameters, read again
  activate    the node serves (with ``autostart``, both at start, as before): the messages
              held while it was inactive are taken, in order, as if they arrived now
  deactivate  it stops serving and keeps every state it has: the lock-step messages
              (subscriptions made with :meth:`ManagedNode.held_while_inactive`) are held
  cleanup     ``close()`` if the node has one, then every publisher, subscription, timer,
              service and client ``build()`` created is destroyed
  shutdown    as cleanup, from any state

Transitions are published on ``~/transition_event`` and driven through ``~/change_state``
(``scripts/ros2 lifecycle``). The parameters of the node's config are not read-only to rclpy:
this layer refuses a change to one that needs a rebuild unless the node is unconfigured (set
them between cleanup and configure); runtime parameters change in any state.
"""
from __future__ import annotations

import dataclasses
from collections import deque

from lifecycle_msgs.msg import State
from rcl_interfaces.msg import SetParametersResult
from rclpy.lifecycle import LifecycleNodeMixin, LifecycleState, TransitionCallbackReturn
from rclpy.node import Node

from rl_core.config import ConfigError
from rl_runtime.node_main import flush_publishers

AUTOSTART_DOC = ('Configure and activate at start (the node serves at once, as a plain node); '
                 'false: start unconfigured and wait for the lifecycle transitions '
                 '(~/change_state, scripts/ros2 lifecycle set NODE configure).')
SUCCESS, FAILURE = TransitionCallbackReturn.SUCCESS, TransitionCallbackReturn.FAILURE
# Messages held while inactive: one per lane and stream is what a peer sends before it waits
# for the answer (or a republish of it); the rest is a bound against a flood.
HELD_CALLS = 1024
ENTITY_KINDS = (('publishers', 'destroy_publisher'), ('subscriptions', 'destroy_subscription'),
                ('timers', 'destroy_timer'), ('services', 'destroy_service'),
                ('clients', 'destroy_client'), ('guards', 'destroy_guard_condition'))


def built_parameters(*config_classes) -> set[str]:
    """The parameters of these configs that only a configure takes in: all but the runtime
    ones."""
    return {f.name for cls in config_classes for f in dataclasses.fields(cls)
            if not f.metadata.get('runtime')}


class ManagedNode(LifecycleNodeMixin, Node):
    """A lifecycle node. Subclasses give ``build()``; ``rebuild_parameters`` names the
    parameters that only a configure takes in; :attr:`active` tells their timers whether to
    act."""

    def __init__(self, node_name: str, **kwargs):
        Node.__init__(self, node_name, **kwargs)
        LifecycleNodeMixin.__init__(self, enable_communication_interface=True)
        self.active = False
        self.rebuild_parameters: set[str] = set()
        self._built: dict[str, list] = {}
        self._configure_error: Exception | None = None
        self._held_calls: deque = deque(maxlen=HELD_CALLS)
        self.held_dropped = 0    # messages dropped from the held ones during this pause
        self.add_on_set_parameters_callback(self._guard_rebuild_parameters)

    def build(self) -> None:
        """Everything the node makes from its parameters (what configure does)."""
        raise NotImplementedError

    def held_while_inactive(self, callback):
        """``callback`` (a lock-step subscription's), called at once while the node is
        active; otherwise held, and called on activate."""
        def call(*args):
            if self.active:
                return callback(*args)
            if len(self._held_calls) == HELD_CALLS:
                self.held_dropped += 1
                if self.held_dropped == 1:   # one line per pause, not one per message
                    self.get_logger().warn(f'inactive: more than {HELD_CALLS} messages '
                                           f'held; the oldest are dropped (counted)')
            self._held_calls.append((callback, args))
        return call

    def configured(self) -> bool:
        """Whether what ``build()`` makes exists (configured, not cleaned up)."""
        return bool(self._built)

    def unconfigured(self) -> bool:
        return self._state_machine.current_state[0] == State.PRIMARY_STATE_UNCONFIGURED

    # --- start ---

    def start_lifecycle(self, autostart: bool) -> None:
        """With ``autostart``: configure and activate now; what failed the configure is raised
        (a bad parameter's ConfigError: the node stops at start-up naming it, as a plain node
        does)."""
        if not autostart:
            self.get_logger().info('unconfigured: waiting for the configure transition')
            return
        self.trigger_configure()
        if self._configure_error is not None:
            raise self._configure_error
        self.trigger_activate()

    # --- transitions ---

    def on_configure(self, state: LifecycleState) -> TransitionCallbackReturn:
        before = {kind: set(getattr(self, kind)) for kind, _ in ENTITY_KINDS}
        self._configure_error = None
        try:
            self.build()
        except Exception as exc:  # noqa: BLE001 - the transition fails; autostart raises it
            self._configure_error = exc
            self.get_logger().error(f'configure failed: {exc}' if isinstance(exc, ConfigError)
                                    else f'configure failed: {exc!r}')
            self._destroy_built({kind: [e for e in getattr(self, kind)
                                        if e not in before[kind]] for kind, _ in ENTITY_KINDS})
            return FAILURE
        self._built = {kind: [e for e in getattr(self, kind) if e not in before[kind]]
                       for kind, _ in ENTITY_KINDS}
        return SUCCESS

    def on_activate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = True
        while self._held_calls and self.active:
            callback, args = self._held_calls.popleft()
            callback(*args)
        return SUCCESS

    def on_deactivate(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self.held_dropped = 0
        return SUCCESS

    def on_cleanup(self, state: LifecycleState) -> TransitionCallbackReturn:
        self._tear_down()
        return SUCCESS

    def on_shutdown(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._tear_down()
        return SUCCESS

    def on_error(self, state: LifecycleState) -> TransitionCallbackReturn:
        self.active = False
        self._tear_down()
        return SUCCESS

    def _tear_down(self) -> None:
        self._held_calls.clear()   # for what the build being destroyed served
        if self._built:
            close = getattr(self, 'close', None)
            if close is not None:
                close()
            # What it published last (close's final statistics) reaches its readers first.
            flush_publishers(self, publishers=self._built.get('publishers', ()))
            self._destroy_built(self._built)
            self._built = {}

    def _destroy_built(self, built: dict[str, list]) -> None:
        for kind, destroy in ENTITY_KINDS:
            for entity in built.get(kind, ()):
                getattr(self, destroy)(entity)

    def _guard_rebuild_parameters(self, parameters) -> SetParametersResult:
        if self.unconfigured():
            return SetParametersResult(successful=True)
        for parameter in parameters:
            if parameter.name in self.rebuild_parameters:
                return SetParametersResult(successful=False, reason=(
                    f"parameter '{parameter.name}' is built into the node: it changes only "
                    f"while the node is unconfigured (lifecycle set NODE deactivate, cleanup; "
                    f"then configure)"))
        return SetParametersResult(successful=True)
