"""ROS 2 node forwarding a namespace's topics to Foxglove over WebSocket (``foxglove_bridge``).

``scripts/ros2 run rl_viz foxglove_bridge --ros-args -r __ns:=/demo`` serves
``ws://127.0.0.1:8765``: the Foxglove WebSocket protocol with subprotocol ``foxglove.sdk.v1``
(today's Foxglove app) or ``foxglove.websocket.v1`` (older Foxglove Studio and Lichtblick
builds, ``@foxglove/ws-protocol``'s default); any other offer gets HTTP 400 naming these two
(:mod:`rl_viz.handshake`, :mod:`rl_viz.front_door`). Behind that door runs the Foxglove SDK's
server, on a loopback port of its own.

* Every topic of the node's namespace that has a publisher (and every topic named in
  ``topics``) becomes a Foxglove channel: encoding ``cdr``, schema the type's full ``ros2msg``
  definition as rosbag2 stores it (:mod:`rl_runtime.msgdefs`), so Foxglove decodes every message
  from the schema alone. A topic whose last publisher left is unadvertised, also while a client
  watches it (the bridge's own subscription keeps the topic in the graph).
* A topic is subscribed only while a Foxglove client is subscribed to its channel, with
  ``raw=True`` (the CDR bytes are forwarded as received, never decoded). A latched topic is
  subscribed reliable and transient local if every publisher is (rosbag2's rule), forwards
  everything and keeps its history, which it replays to every client that subscribes later,
  as DDS does for a late subscriber. A volatile one is subscribed best effort, so its
  publishers never resend to the bridge or wait for its acknowledgements, and forwards at most
  ``max_rate`` messages a second (the newest ones); the contract's per-step topics
  (``HOT_TOPICS``) keep the newest message only and are taken only when one may be forwarded.
  Subscriptions are polled every ``poll_period`` while any exists (a batch at a time, no
  wake-up per message), and the clients' requests with them; until then the requests are
  looked at every 0.1 s.
* Capabilities ``parameters`` (and ``parametersSubscribe``) and ``services``: the parameters of
  the namespace's nodes (``/demo/agent_node.mode``) and its services (``/demo/reset``), so a
  user switches ``mode`` or calls ``reset`` from Foxglove's Parameters and Service Call panels
  (:mod:`rl_viz.ros_control`).
* Capability ``connectionGraph``: while a client has subscribed to it, which nodes publish and
  subscribe each topic of the namespace and which provide each service (Foxglove's Topic Graph
  panel), looked at with the channels and sent when it changes.
"""
from __future__ import annotations

import re
import socket
import time
from collections import deque
from dataclasses import dataclass, replace

import foxglove
from foxglove.websocket import ConnectionGraph
from rclpy.node import Node, NodeNameNonExistentError
from rcl_interfaces.msg import ParameterEvent
from rclpy.qos import DurabilityPolicy, QoSProfile

from rl_core.config import ConfigError, ValidatedConfig, param
from rl_msgs_py import contract
from rl_runtime.hot_path import HotGroup
from rl_runtime.msgdefs import DefinitionSource, ENCODING_UNKNOWN
from rl_runtime.node_main import run_node
from rl_runtime.qos_profiles import adapt_request_to_offers, from_rclpy, to_rclpy
from rl_runtime.ros_params import declare_configs
from rl_runtime.serialized import import_message_type, never_called, take_serialized
from rl_runtime.topic_selection import TopicSelection, namespace_pattern
from rl_viz.forwarding import LatchedHistory, RateLimit, log_time
from rl_viz.front_door import FrontDoor
from rl_viz.handshake import SUPPORTED_SUBPROTOCOLS
from rl_viz.origin_guard import origin_check
from rl_viz.ros_control import (HIDDEN_SERVICE_TYPES, SERVICE_ENCODING, AdvertisedService,
                                CallFailed, ParameterAccess, foxglove_name, service_call,
                                service_definitions, to_foxglove)

MESSAGE_ENCODING = 'cdr'
# The history depth of the contract's latched topics, by relative name: DDS does not announce a
# remote publisher's depth, and a late client should get what a late ROS subscriber gets.
LATCHED_DEPTHS = {
    **{name: qos.depth for name, (_, qos) in contract.TOPICS.items()
       if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL},
    **{name: contract.TOPICS[name][1].depth for name in (
        contract.TOPIC_MAP, contract.TOPIC_POLICY_MARKERS, contract.TOPIC_BANDIT_MARKERS,
        contract.TOPIC_ACTION_COUNTS, contract.TOPIC_ARM_VALUES)},
}


# The contract's per-step topics, by relative name: each message is the newest state of a
# stream many times a second faster than a viewer looks (max_rate). Their subscriptions keep
# the newest message only, taken only when one may be forwarded.
HOT_TOPICS = (contract.TOPIC_STATE, contract.TOPIC_REWARD, contract.TOPIC_ACTION,
              contract.TOPIC_REGRET, contract.TOPIC_A3C_GRADIENTS)


# Seconds between looks at the clients' requests while nothing is subscribed.
IDLE_REQUEST_PERIOD = 0.1


@dataclass(frozen=True)
class BridgeConfig(ValidatedConfig):
    host: str = param('127.0.0.1', 'Address the WebSocket server listens on; the default takes '
                                   'clients of this machine only (0.0.0.0: every interface).')
    port: int = param(8765, 'WebSocket port (0: any free one, logged at start-up).',
                      low=0, high=65535)
    allowed_origins: tuple[str, ...] = param(
        (), 'Web page origins (scheme://host[:port], e.g. https://app.foxglove.dev) whose '
            'WebSocket handshakes are served; a handshake with any other Origin header is '
            'refused (403). Clients that send none (not a browser) are served.')
    topics: tuple[str, ...] = param((), 'Topics to forward besides those of the namespace '
                                        "(relative names resolve in the node's namespace).")
    exclude_regex: str = param('^/(rosout|parameter_events)$',
                               'Topics matching this are not forwarded unless listed in '
                               'topics.')
    max_rate: float = param(30.0, 'Messages a second forwarded at most on each volatile topic '
                                  '(the newest ones; latched topics are forwarded whole); 0: '
                                  'no limit.', low=0.0, high=100000.0)
    depth: int = param(10, 'History depth of the subscriptions of volatile topics but the '
                           "contract's per-step ones (state, reward, action, regret, "
                           'a3c_gradients: the newest only): how many messages may wait '
                           'between two polls.', low=1, high=100000)
    latched_depth: int = param(1, 'Messages of a latched topic outside the contract kept for '
                                  'clients that subscribe late (DDS does not tell a '
                                  "publisher's depth; the contract's latched topics use "
                                  'theirs).', low=1, high=100000)
    poll_period: float = param(0.02, 'Seconds between takes of what waits on the '
                                     'subscriptions, while any exists (the clients\' subscribe '
                                     'requests are handled then, and every 0.1 s otherwise); '
                                     'while only volatile topics are subscribed, 1 / max_rate '
                                     'if that is longer.',
                               low=0.001, high=1.0)
    discovery_period: float = param(0.5, 'Seconds between looks for new and vanished topics '
                                         'and services.', low=0.05, high=60.0)
    call_timeout: float = param(3.0, "Seconds a client's parameter get or set, or service "
                                     'call, waits for the node that serves it.',
                                low=0.1, high=60.0)

    def validate(self) -> None:
        if not self.host:
            raise ConfigError('host', 'must not be empty')
        try:
            re.compile(self.exclude_regex)
        except re.error as exc:
            raise ConfigError('exclude_regex', f'not a regular expression: {exc}') from None


class _Requests:
    """The server's listener: the SDK calls it on its own threads. Subscriptions are only
    queued, for the node to handle on its executor (deque appends and pops are atomic);
    parameter requests are answered here, waiting for the nodes' parameter services (the
    executor completes those calls)."""

    def __init__(self):
        self.queue: deque[tuple[str, int, int]] = deque()
        self.parameters: ParameterAccess | None = None
        self.on_refused_set = lambda refusals: None
        self.watched: set[str] = set()    # parameter names some client subscribed to
        self.graph_watched = False         # some client subscribed to the connection graph

    def on_subscribe(self, client, channel) -> None:
        self.queue.append(('subscribe', client.id, channel.id))

    def on_unsubscribe(self, client, channel) -> None:
        self.queue.append(('unsubscribe', client.id, channel.id))

    def on_get_parameters(self, client, param_names, request_id=None):
        return self.parameters.get(list(param_names)) if self.parameters else []

    def on_set_parameters(self, client, parameters, request_id=None):
        if self.parameters is None:
            return []
        _, refusals = self.parameters.set(list(parameters))
        if refusals:
            self.on_refused_set(refusals)
        # Every parameter asked about, as it now is (the protocol's answer).
        return self.parameters.get([p.name for p in parameters])

    def on_parameters_subscribe(self, param_names) -> None:
        self.watched.update(param_names)

    def on_parameters_unsubscribe(self, param_names) -> None:
        self.watched.difference_update(param_names)

    def on_connection_graph_subscribe(self) -> None:   # the first client's
        self.graph_watched = True

    def on_connection_graph_unsubscribe(self) -> None:  # the last client's
        self.graph_watched = False


class _Forwarded:
    """One topic advertised as a Foxglove channel."""

    def __init__(self, name: str, type_name: str, channel: foxglove.Channel):
        self.name = name
        self.type_name = type_name
        self.channel = channel
        self.subscription = None
        self.clients: set[int] = set()
        self.history: LatchedHistory | None = None   # latched topics
        self.limit: RateLimit | None = None          # volatile topics
        self.forwarded = 0


class FoxgloveBridge(Node):

    def __init__(self):
        super().__init__('foxglove_bridge')
        self.config, = declare_configs(self, lambda values: [BridgeConfig])
        cfg = self.config
        namespace = self.get_namespace()
        self.selection = TopicSelection(
            namespace, frozenset(self.resolve_topic_name(t) for t in cfg.topics),
            namespace_pattern(namespace),
            re.compile(cfg.exclude_regex) if cfg.exclude_regex else None)
        self.definitions = DefinitionSource()
        self.latched_depths = {self.resolve_topic_name(name): depth
                               for name, depth in LATCHED_DEPTHS.items()}
        self.hot_topics = {self.resolve_topic_name(name) for name in HOT_TOPICS}
        self.topics: dict[str, _Forwarded] = {}
        self.by_channel: dict[int, _Forwarded] = {}
        self.unforwardable: set[str] = set()
        self.polled = HotGroup()
        self.requests = _Requests()
        self.offered_services: dict[str, AdvertisedService] = {}
        self.graph_sent = None   # the connection graph last published, while one is watched
        # A context of our own: nothing else in this process logs to the server's clients.
        # This process opens no other sink, which keeps each client's id equal to its sink id
        # (see replay).
        self.foxglove_context = foxglove.Context()
        self.server = self.start_server(namespace)
        self.front_door = self.open_front_door()
        self.start_control()
        # The poll timer runs only while a topic is subscribed; until then a slower one looks
        # at the clients' requests.
        self.poll_timer = self.create_timer(cfg.poll_period, self.on_poll)
        self.poll_timer.cancel()
        self.request_timer = self.create_timer(max(cfg.poll_period, IDLE_REQUEST_PERIOD),
                                               self.on_requests)
        self.create_timer(cfg.discovery_period, self.on_discovery)
        self.on_discovery()
        self.get_logger().info(
            f'Foxglove bridge on ws://{cfg.host}:{self.front_door.port} for {namespace} '
            f'(Foxglove WebSocket protocol, subprotocol {" or ".join(SUPPORTED_SUBPROTOCOLS)}; '
            f'{len(self.topics)} topics, {len(self.offered_services)} services so far)')

    # --- the server and its front door --------------------------------------------------------

    def start_server(self, namespace: str) -> foxglove.WebSocketServer:
        """The SDK's server, on a loopback port of its own: clients reach it through the
        front door."""
        return foxglove.start_server(
            name=f'rl_ros2 {namespace}', host='127.0.0.1', port=0,
            server_listener=self.requests, context=self.foxglove_context,
            capabilities=[foxglove.Capability.Parameters, foxglove.Capability.Services,
                          foxglove.Capability.ConnectionGraph],
            supported_encodings=[SERVICE_ENCODING])

    def open_front_door(self) -> FrontDoor:
        cfg = self.config
        try:
            return FrontDoor(cfg.host, cfg.port, self.server.port,
                             checks=[origin_check(cfg.allowed_origins)],
                             on_refusal=self.on_handshake_refused)
        except OSError as exc:
            self.server.stop()
            # A name that does not resolve is the host's fault; a bind error the port's.
            name = 'host' if isinstance(exc, socket.gaierror) else 'port'
            raise ConfigError(name, f'cannot serve on {cfg.host}:{cfg.port}: '
                                    f'{exc.strerror or exc}') from None

    def on_handshake_refused(self, reason: str) -> None:
        """Once per reason (the front door counts every refusal)."""
        self.get_logger().warn(f'refused a WebSocket client: {reason}')

    # --- channels -----------------------------------------------------------------------------

    def on_discovery(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for name, topic in list(self.topics.items()):
            if self.is_gone(topic, graph):
                self.unadvertise(topic)
        for name, types in graph.items():
            if name in self.topics or name in self.unforwardable or not types \
                    or not self.selection.selected(name) or not self.count_publishers(name):
                continue
            self.advertise(name, types[0])
        self.discover_services()
        self.publish_connection_graph(graph)

    def publish_connection_graph(self, graph: dict) -> None:
        """The namespace's topics with the nodes that publish and subscribe them, and its
        services with the nodes that provide them (the bridge itself left out), to the clients
        that watch the graph, when it changed. Nodes are named by their full names, as the
        ROS ``foxglove_bridge`` names them."""
        if not self.requests.graph_watched:
            self.graph_sent = None      # a client subscribing later gets it anew
            return
        own = self.get_fully_qualified_name()

        def named(endpoints) -> frozenset:
            return frozenset(n for n in (contract.qualified(e.node_namespace, e.node_name)
                                         for e in endpoints) if n != own)
        topics = [name for name in graph if self.selection.selected(name)]
        published = {t: named(self.get_publishers_info_by_topic(t)) for t in topics}
        subscribed = {t: named(self.get_subscriptions_info_by_topic(t)) for t in topics}
        provided: dict[str, set] = {}
        for node in self.nodes_of_namespace():
            namespace, _, name = node.rpartition('/')
            try:
                services = self.get_service_names_and_types_by_node(name, namespace or '/')
            except NodeNameNonExistentError:   # it left since the graph was looked at
                continue
            for service, _ in services:
                if self.selection.selected(service):
                    provided.setdefault(service, set()).add(node)
        now = ({t: n for t, n in published.items() if n},
               {t: n for t, n in subscribed.items() if n},
               {s: frozenset(n) for s, n in provided.items()})
        if now == self.graph_sent:
            return
        connections = ConnectionGraph()
        for topic, nodes in now[0].items():
            connections.set_published_topic(topic, sorted(nodes))
        for topic, nodes in now[1].items():
            connections.set_subscribed_topic(topic, sorted(nodes))
        for service, nodes in now[2].items():
            connections.set_advertised_service(service, sorted(nodes))
        self.server.publish_connection_graph(connections)
        self.graph_sent = now

    def is_gone(self, topic: _Forwarded, graph: dict) -> bool:
        """Its type left the graph, or its last publisher did (the bridge's own subscription
        keeps the topic in the graph while a client watches)."""
        return topic.type_name not in graph.get(topic.name, ()) or \
            not self.count_publishers(topic.name)

    def advertise(self, name: str, type_name: str) -> None:
        definition = self.definitions.get(type_name)
        try:
            import_message_type(type_name)
        except (ImportError, AttributeError, ValueError):
            definition = replace(definition, encoding=ENCODING_UNKNOWN)
        if definition.encoding == ENCODING_UNKNOWN:
            self.unforwardable.add(name)
            self.get_logger().warn(f'not forwarding {name}: type {type_name} is not installed')
            return
        channel = foxglove.Channel(
            name, message_encoding=MESSAGE_ENCODING, context=self.foxglove_context,
            schema=foxglove.Schema(name=type_name, encoding=definition.encoding,
                                   data=definition.text.encode('utf-8')))
        topic = _Forwarded(name, type_name, channel)
        self.topics[name] = topic
        self.by_channel[channel.id()] = topic
        self.get_logger().info(f'advertised {name} [{type_name}] as channel {channel.id()}')

    def unadvertise(self, topic: _Forwarded) -> None:
        self.get_logger().info(f'{topic.name} has no publisher: unadvertised')
        self.unsubscribe(topic)
        topic.channel.close()
        del self.topics[topic.name]
        del self.by_channel[topic.channel.id()]

    # --- subscriptions, while a client watches ------------------------------------------------

    def on_requests(self) -> None:
        if self.requests.queue:
            self.handle_requests()
            self.poll_while_subscribed()

    def poll_while_subscribed(self) -> None:
        """The poll timer while a topic is subscribed (it handles the requests too), the
        slower request timer otherwise: one timer wakes the bridge at a time."""
        subscribed = [t for t in self.topics.values() if t.subscription is not None]
        if subscribed:
            period = int(1e9 * self.poll_period(subscribed))
            if self.poll_timer.timer_period_ns != period:
                self.poll_timer.timer_period_ns = period
        if subscribed and self.poll_timer.is_canceled():
            self.poll_timer.reset()
            self.request_timer.cancel()
        elif not subscribed and not self.poll_timer.is_canceled():
            self.poll_timer.cancel()
            self.request_timer.reset()

    def poll_period(self, subscribed: list[_Forwarded]) -> float:
        """``poll_period``; ``1 / max_rate`` if longer and every subscribed topic is a
        rate-limited one (a volatile topic): a poll between two that each forward one message
        a topic would forward nothing, and a poll is most of what watching costs the
        bridge."""
        rate = self.config.max_rate
        if rate > 0 and all(t.limit is not None for t in subscribed):
            return max(self.config.poll_period, 1.0 / rate)
        return self.config.poll_period

    def handle_requests(self) -> None:
        queue = self.requests.queue
        while queue:
            verb, client_id, channel_id = queue.popleft()
            topic = self.by_channel.get(channel_id)
            if topic is None:
                continue
            if verb == 'subscribe':
                if topic.subscription is None:
                    self.subscribe(topic)
                else:
                    self.replay(topic, client_id)
                topic.clients.add(client_id)
            else:
                topic.clients.discard(client_id)
                if not topic.clients:
                    self.unsubscribe(topic)

    def subscribe(self, topic: _Forwarded) -> None:
        offers = [i.qos_profile for i in self.get_publishers_info_by_topic(topic.name)]
        request = adapt_request_to_offers(from_rclpy(p) for p in offers)
        if request.latched:
            depth = self.latched_depths.get(topic.name, self.config.latched_depth)
            topic.history, topic.limit = LatchedHistory(depth), None
        else:
            # A viewer may miss a position: best effort spares the publishers every resend
            # and acknowledgement for the bridge.
            request = replace(request, reliability='best_effort')
            hot = topic.name in self.hot_topics and self.config.max_rate > 0
            depth = 1 if hot else self.config.depth
            topic.history, topic.limit = None, RateLimit(self.config.max_rate, time.monotonic())
        topic.subscription = self.create_subscription(
            import_message_type(topic.type_name), topic.name, never_called,
            to_rclpy(replace(request, history='keep_last', depth=depth)), raw=True,
            callback_group=self.polled)
        self.get_logger().info(f'forwarding {topic.name} ({request.reliability}, '
                               f'{request.durability}, depth {depth})')

    def replay(self, topic: _Forwarded, client_id: int) -> None:
        """A latched topic's history, to one client that subscribed after it arrived. The
        Python SDK gives a client's id, not its sink id; both come from process-wide counters
        that start at 1 and advance together once per WebSocket connection, and this process
        has no other sink, so they are the same number (tests/test_foxglove_bridge.py checks a
        late client gets the history)."""
        if topic.history is not None:
            for data, stamp in topic.history.messages:
                topic.channel.log(data, log_time=stamp, sink_id=client_id)

    def unsubscribe(self, topic: _Forwarded) -> None:
        if topic.subscription is not None:
            self.destroy_subscription(topic.subscription)
            topic.subscription, topic.history, topic.limit = None, None, None
            topic.clients.clear()
            self.get_logger().info(f'no client watches {topic.name}: unsubscribed')

    # --- the hot path ---------------------------------------------------------------------------

    def on_poll(self) -> None:
        self.handle_requests()
        self.poll_while_subscribed()
        now = time.monotonic()
        for topic in self.topics.values():
            if topic.subscription is None or (topic.limit is not None
                                                and not topic.limit.ready(now)):
                continue   # nothing to forward yet: what waits stays in the middleware
            batch = take_serialized(topic.subscription)
            if topic.limit is not None and batch:
                batch = batch[len(batch) - topic.limit.admit(len(batch), now):]
            for data, info in batch:
                stamp = log_time(info)
                if topic.history is not None:
                    topic.history.add(data, stamp)
                topic.channel.log(data, log_time=stamp)
                topic.forwarded += 1

    # --- parameters and services ---------------------------------------------------------------

    def start_control(self) -> None:
        self.requests.on_refused_set = self.on_refused_set
        self.requests.parameters = ParameterAccess(self, self.nodes_of_namespace,
                                                   self.config.call_timeout)
        self.create_subscription(ParameterEvent, '/parameter_events', self.on_parameter_event,
                                 QoSProfile(depth=100))

    def nodes_of_namespace(self) -> list[str]:
        own = self.get_fully_qualified_name()
        names = [contract.qualified(ns, name)
                 for name, ns in self.get_node_names_and_namespaces()]
        return sorted({n for n in names if n != own and self.selection.selected(n)})

    def on_refused_set(self, refusals: list[str]) -> None:
        for line in refusals:
            self.get_logger().warn(f'a client\'s parameter change was refused: {line}')
        self.server.publish_status('parameters not set: ' + '; '.join(refusals),
                                   foxglove.StatusLevel.Warning)

    def on_parameter_event(self, event: ParameterEvent) -> None:
        """Changes to parameters a client watches, to the clients."""
        watched = self.requests.watched
        if not watched:
            return
        changed = [to_foxglove(foxglove_name(event.node, p.name), p.value)
                   for p in list(event.new_parameters) + list(event.changed_parameters)
                   if foxglove_name(event.node, p.name) in watched]
        if changed:
            self.server.publish_parameter_values(changed)

    def discover_services(self) -> None:
        """Services of the namespace with a server (the bridge's own clients keep a name in
        the graph after its server left)."""
        live = {name: types[0] for name, types in self.get_service_names_and_types()
                if types and self.selection.selected(name)
                and types[0] not in HIDDEN_SERVICE_TYPES and self.count_services(name)}
        gone = [name for name, s in self.offered_services.items()
                if live.get(name) != s.type_name]
        if gone:
            self.server.remove_services(gone)
            for name in gone:
                self.destroy_client(self.offered_services.pop(name).client)
                self.get_logger().info(f'service {name} has no server: unadvertised')
        for name, type_name in live.items():
            if name not in self.offered_services and name not in self.unforwardable:
                self.advertise_service(name, type_name)

    def advertise_service(self, name: str, type_name: str) -> None:
        try:
            srv = import_message_type(type_name)
            request_text, response_text = service_definitions(type_name, self.definitions)
        except (ImportError, AttributeError, ValueError, CallFailed) as exc:
            self.unforwardable.add(name)
            self.get_logger().warn(f'not offering service {name} [{type_name}]: {exc}')
            return
        service = AdvertisedService(name, type_name, self.create_client(srv, name))

        def schema(part: str, text: str) -> foxglove.MessageSchema:
            return foxglove.MessageSchema(encoding=SERVICE_ENCODING, schema=foxglove.Schema(
                name=f'{type_name}_{part}', encoding='ros2msg', data=text.encode('utf-8')))
        self.server.add_services([foxglove.Service(
            name, schema=foxglove.ServiceSchema(
                type_name, request=schema('Request', request_text),
                response=schema('Response', response_text)),
            handler=lambda request: self.call_service(service, request))])
        self.offered_services[name] = service
        self.get_logger().info(f'offered service {name} [{type_name}]')

    def call_service(self, service: AdvertisedService, request) -> bytes:
        """A client's call (on an SDK thread); an exception is the client's failure message."""
        service.calls += 1
        try:
            return service_call(service, request.payload, self.config.call_timeout)
        except CallFailed as exc:
            service.failures += 1
            if service.failures == 1:   # once per service; the count is in the last log line
                self.get_logger().warn(f'a client\'s call failed: {exc}')
            raise

    def close(self) -> None:
        self.front_door.close()
        self.server.stop()
        door = self.front_door
        self.get_logger().info(
            'clients: ' + (', '.join(f'{n} {p}' for p, n in sorted(door.accepted.items()))
                           or 'none') +
            (f'; refused {sum(door.refused.values())}' if door.refused else '') +
            ''.join(f'; {s.name} called {s.calls} times ({s.failures} failed)'
                    for s in self.offered_services.values() if s.calls))
        counts = ', '.join(f'{t.name} {t.forwarded}' for t in self.topics.values()
                           if t.forwarded)
        self.get_logger().info(f'stopped; messages forwarded: {counts or "none"}')


def main(args=None) -> int:
    return run_node(FoxgloveBridge, 'foxglove_bridge', args, lambda values: [BridgeConfig])


if __name__ == '__main__':
    raise SystemExit(main())
