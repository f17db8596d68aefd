"""ROS 2 node forwarding a namespace's topics to Foxglove over WebSocket (``foxglove_bridge``).

``scripts/ros2 run rl_viz foxglove_bridge --ros-args -r __ns:=/demo`` serves
``ws://127.0.0.1:8765`` with the Foxglove SDK's server (subprotocol ``foxglove.sdk.v1``):

* Every topic of the node's namespace that has a publisher (and every topic named in
  ``topics``) becomes a Foxglove channel: encoding ``cdr``, schema the type's full ``ros2msg``
  definition as rosbag2 stores it (:mod:`rl_bag.msgdefs`), so Foxglove decodes every message
  from the schema alone. A topic that leaves the graph is unadvertised.
* A topic is subscribed only while a Foxglove client is subscribed to its channel, with
  ``raw=True`` (the CDR bytes are forwarded as received, never decoded) and rosbag2's QoS rule
  (reliable / transient local only if every publisher is). So the bridge costs the run's nodes
  nothing for the topics nobody watches, and it never holds a publisher back: it only reads,
  with keep-last histories.
* Subscriptions are polled every ``poll_period`` (a batch at a time, no wake-up per message).
  A volatile topic forwards at most ``max_rate`` messages a second (the newest ones); a latched
  topic forwards everything and keeps its history, which it replays to every client that
  subscribes later, as DDS does for a late subscriber.
"""
from __future__ import annotations

import re
import time
from collections import deque
from dataclasses import dataclass, replace

import foxglove
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy

from rl_bag.msgdefs import ENCODING_UNKNOWN, DefinitionSource
from rl_bag.qos import adapt_request_to_offers
from rl_bag.run_topics import RUN_TOPICS
from rl_bag.decode import import_message_type
from rl_bag.ros_qos import from_rclpy, to_rclpy
from rl_bag.take_loop import PolledGroup, never_called, take_serialized
from rl_bag.topic_selection import TopicSelection, namespace_pattern
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_msgs_py import contract
from rl_runtime.node_main import run_node
from rl_runtime.ros_params import declare_config, reject_unknown_parameters
from rl_viz.forwarding import LatchedHistory, RateLimit, log_time
from rl_viz.origin_guard import OriginGuard

MESSAGE_ENCODING = 'cdr'
# The history depth of the contract's latched topics, by relative name: DDS does not announce a
# remote publisher's depth, and a late client should get what a late ROS subscriber gets.
LATCHED_DEPTHS = {
    **{name: qos.depth for name, (_, qos) in RUN_TOPICS.items()
       if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL},
    **{name: contract.TOPICS[name][1].depth for name in (
        contract.TOPIC_MAP, contract.TOPIC_POLICY_MARKERS, contract.TOPIC_BANDIT_MARKERS,
        contract.TOPIC_ACTION_COUNTS, contract.TOPIC_ARM_VALUES)},
}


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
    depth: int = param(10, 'History depth of the subscriptions of volatile topics: how many '
                           'messages may wait between two polls.', low=1, high=100000)
    latched_depth: int = param(1, 'Messages of a latched topic outside the contract kept for '
                                  'clients that subscribe late (DDS does not tell a '
                                  "publisher's depth; the contract's latched topics use "
                                  'theirs).', low=1, high=100000)
    poll_period: float = param(0.02, 'Seconds between takes of what waits on the '
                                     'subscriptions, and between handlings of the clients\' '
                                     'subscribe requests.', low=0.001, high=1.0)
    discovery_period: float = param(0.5, 'Seconds between looks for new and vanished topics.',
                                    low=0.05, high=60.0)

    def validate(self) -> None:
        if not self.host:
            raise ConfigError('host', 'must not be empty')
        try:
            re.compile(self.exclude_regex)
        except re.error as exc:
            raise ConfigError('exclude_regex', f'not a regular expression: {exc}') from None


class _Requests:
    """The server's listener: the SDK calls it on its own threads, so it only queues what the
    clients asked for; the node handles the queue on its executor (deque appends and pops are
    atomic)."""

    def __init__(self):
        self.queue: deque[tuple[str, int, int]] = deque()

    def on_subscribe(self, client, channel) -> None:
        self.queue.append(('subscribe', client.id, channel.id))

    def on_unsubscribe(self, client, channel) -> None:
        self.queue.append(('unsubscribe', client.id, channel.id))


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
        self.config = declare_config(self, BridgeConfig)
        reject_unknown_parameters(self)
        cfg = self.config
        namespace = self.get_namespace()
        self.selection = TopicSelection(
            namespace, frozenset(self.resolve_topic_name(t) for t in cfg.topics),
            namespace_pattern(namespace),
            re.compile(cfg.exclude_regex) if cfg.exclude_regex else None)
        self.definitions = DefinitionSource()
        self.latched_depths = {self.resolve_topic_name(name): depth
                               for name, depth in LATCHED_DEPTHS.items()}
        self.topics: dict[str, _Forwarded] = {}
        self.by_channel: dict[int, _Forwarded] = {}
        self.unforwardable: set[str] = set()
        self.polled = PolledGroup()
        self.requests = _Requests()
        # A context of our own: nothing else in this process logs to the server's clients.
        # This process opens no other sink, which keeps each client's id equal to its sink id
        # (see replay).
        self.foxglove_context = foxglove.Context()
        # The SDK serves on a loopback port of its own; clients reach it through the guard,
        # which refuses a web page's handshake whose Origin is not allowed (origin_guard).
        self.server = foxglove.start_server(
            name=f'rl_ros2 {namespace}', host='127.0.0.1', port=0,
            server_listener=self.requests, context=self.foxglove_context)
        try:
            self.guard = OriginGuard(cfg.host, cfg.port, self.server.port, cfg.allowed_origins,
                                     self.on_refused_origin)
        except OSError as exc:
            self.server.stop()
            # (a name that does not resolve: a getaddrinfo error, whose codes are negative)
            raise ConfigError('host' if (exc.errno or 0) < 0 else 'port',
                              f'cannot serve on {cfg.host}:{cfg.port}: {exc}') from None
        self.create_timer(cfg.poll_period, self.on_poll)
        self.create_timer(cfg.discovery_period, self.on_discovery)
        self.on_discovery()
        self.get_logger().info(
            f'Foxglove bridge on ws://{cfg.host}:{self.guard.port} for {namespace} '
            f'({len(self.topics)} topics so far)')

    # --- channels -----------------------------------------------------------------------------

    def on_discovery(self) -> None:
        graph = dict(self.get_topic_names_and_types())
        for name, topic in list(self.topics.items()):
            if topic.type_name not in graph.get(name, ()):
                self.unadvertise(topic)
        for name, types in graph.items():
            if name in self.topics or name in self.unforwardable or not types \
                    or not self.selection.selected(name) or not self.count_publishers(name):
                continue
            self.advertise(name, types[0])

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
        self.get_logger().info(f'{topic.name} left the graph: unadvertised')
        self.unsubscribe(topic)
        topic.channel.close()
        del self.topics[topic.name]
        del self.by_channel[topic.channel.id()]

    # --- subscriptions, while a client watches ------------------------------------------------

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
            depth = self.config.depth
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
        now = time.monotonic()
        for topic in self.topics.values():
            if topic.subscription is None:
                continue
            batch = take_serialized(topic.subscription)
            if topic.limit is not None and batch:
                batch = batch[len(batch) - topic.limit.admit(len(batch), now):]
            for data, info in batch:
                stamp = log_time(info)
                if topic.history is not None:
                    topic.history.add(data, stamp)
                topic.channel.log(data, log_time=stamp)
                topic.forwarded += 1

    def on_refused_origin(self, origin: str | None) -> None:
        """(on the guard's thread) The first refusal is logged; the rest only counted."""
        if self.guard.refused == 1:
            self.get_logger().warn(f'refused a WebSocket handshake from origin {origin!r}: '
                                   'not in allowed_origins (further refusals are counted)')

    def close(self) -> None:
        self.guard.close()
        self.server.stop()
        if self.guard.refused:
            self.get_logger().info(f'{self.guard.refused} handshakes refused by origin')
        counts = ', '.join(f'{t.name} {t.forwarded}' for t in self.topics.values()
                           if t.forwarded)
        self.get_logger().info(f'stopped; messages forwarded: {counts or "none"}')


def main(args=None) -> int:
    return run_node(FoxgloveBridge, 'foxglove_bridge', args, lambda values: [BridgeConfig])


if __name__ == '__main__':
    raise SystemExit(main())
