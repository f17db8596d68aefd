"""ROS 2 node recording a run into a rosbag2-compatible MCAP bag (``ros2 run rl_bag recorder``).

A thin adapter around :class:`rl_bag.writer.BagWriter`: serialized subscriptions (``raw=True``:
the bytes go to the file as received, never decoded), log time = the middleware's receive
time, publish time = the publisher's source timestamp, as ``ros2 bag record`` does on Jazzy.

* Topics: every topic of the node's namespace by default, or ``topics`` / ``regex``. The
  contract's topics are subscribed at start-up (see :mod:`rl_bag.run_topics`), others as
  discovered, with rosbag2's rule for the subscription QoS (reliable / transient_local only
  when every publisher offers it) and a deep history.
* The subscriptions are polled (every ``poll_period``, taking all that waits) instead of
  waking the executor per message, so recording at full lock-step speed costs little CPU.
* A timer flushes (closes the MCAP chunk and fsyncs) every ``flush_period`` <= 1 s: a SIGKILL
  loses at most that much.
* The run's metadata (git commit, host, package versions, every node's parameters, the env
  description) goes into MCAP metadata records.
"""
from __future__ import annotations

import argparse
import json
import os
import re
import sys
import time
from dataclasses import dataclass

from rcl_interfaces.srv import GetParameters, ListParameters
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rl_bag import cdr
from rl_bag.metadata import TopicInfo
from rl_bag.discovery import use_fast_announcements
from rl_bag.msgdefs import DefinitionSource
from rl_bag.qos import adapt_request_to_offers
from rl_bag.ros_qos import from_rclpy, import_message_type
from rl_bag.run_info import (DESCRIPTION_RECORD, PACKAGES_RECORD, PARAMETERS_RECORD,
                             RECORDER_STATS_RECORD, RUN_RECORD, packages_record, run_record)
from rl_bag.run_topics import RUN_TOPICS
from rl_bag.subscriptions import PolledGroup, TopicSelection, never_called, take_serialized
from rl_bag.writer import BagWriter, WriterOptions
from rl_msgs_py import contract
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_runtime.node_main import run_node
from rl_runtime.ros_params import declare_config, reject_unknown_parameters

# Messages taken from one subscription per poll before moving on to the next.
DRAIN_LIMIT = 5000
PARAMETER_QUERY_TIMEOUT = 30.0
RESEND_AFTER = 1.0


@dataclass(frozen=True)
class RecorderConfig(ValidatedConfig):
    output: str = param('', 'Bag directory to create, as ros2 bag record -o (it must not '
                            'exist); empty: rosbag2_YYYY_MM_DD-HH_MM_SS in the working '
                            'directory.')
    topics: tuple[str, ...] = param((), 'Topics to record (relative names resolve in the '
                                        "node's namespace). With topics and regex both empty "
                                        'every topic of the namespace is recorded.')
    regex: str = param('', 'Also record every topic whose full name matches this regular '
                           'expression (searched, as ros2 bag record --regex).')
    exclude_regex: str = param('^/(rosout|parameter_events)$',
                               'Topics matching this are not recorded unless listed in '
                               'topics; the default leaves out the graph-wide logging and '
                               'parameter-event topics.')
    max_bag_size: int = param(0, 'Split the bag into a new file when the current one reaches '
                                 'this many bytes (0: never).', low=0, high=2**62)
    max_bag_duration: float = param(0.0, 'Split the bag into a new file after this many '
                                         'seconds of messages in the current one (0: never).',
                                    low=0.0, high=10.0**9)
    compression: str = param('zstd', 'Chunk compression.', choices=('zstd', 'none'))
    flush_period: float = param(0.5, 'Seconds between flushes to disk; a crash loses at most '
                                     'this much.', low=0.01, high=1.0)
    poll_period: float = param(0.02, 'Seconds between takes of everything waiting on the '
                                     'subscriptions (they hold depth messages meanwhile).',
                               low=0.001, high=0.5)
    discovery_period: float = param(0.2, 'Seconds between looks for new topics and nodes.',
                                    low=0.01, high=60.0)
    depth: int = param(10000, 'History depth of every subscription: how many messages may '
                              'wait while the recorder is busy before any is lost.',
                       low=1, high=1_000_000)
    ready_file: str = param('', 'File written once the recorder is subscribed to the '
                                "contract's topics: a start-up handshake for launchers.")
    git_dir: str = param('', 'Directory whose git commit is stored in the run metadata; '
                             'empty: the working directory.')

    def validate(self) -> None:
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ConfigError(name, f'not a regular expression: {exc}') from None


def default_bag_name() -> str:
    return time.strftime('rosbag2_%Y_%m_%d-%H_%M_%S')


def _receive_time(item) -> int:
    return item[2].get('received_timestamp') or 0


class _Topic:
    """One recorded topic: its subscription and what was seen on it."""

    def __init__(self, name: str, type_name: str):
        self.name = name
        self.type_name = type_name
        self.subscription = None
        self.latched = False
        self.channel_ready = False
        self.publishers = 0
        self.count = 0
        self.last_log_time = 0
        self.first_sequence = None
        self.last_sequence = None
        self.sequence_gaps = 0      # messages missing between two received ones
        self.reordered = 0          # receive times that went backwards (clamped)


class RecorderNode(Node):

    def __init__(self):
        super().__init__('recorder')
        self.config = declare_config(self, RecorderConfig)
        reject_unknown_parameters(self)
        cfg = self.config
        self.bag_dir = cfg.output or default_bag_name()
        try:
            self.writer = BagWriter(self.bag_dir, WriterOptions(
                max_file_size=cfg.max_bag_size,
                max_file_duration=int(cfg.max_bag_duration * 1e9),
                compression=cfg.compression))
        except (OSError, ValueError) as exc:
            raise ConfigError('output' if isinstance(exc, OSError) else 'max_bag_size',
                              str(exc)) from None
        self.definitions = DefinitionSource()
        self.writer.add_metadata(RUN_RECORD, run_record(cfg.git_dir or None, cfg.as_dict(),
                                                        sys.argv))
        self.writer.add_metadata(PACKAGES_RECORD, packages_record())

        self.selection = TopicSelection(
            self.get_namespace(), frozenset(self.resolve_topic_name(t) for t in cfg.topics),
            re.compile(cfg.regex) if cfg.regex else None,
            re.compile(cfg.exclude_regex) if cfg.exclude_regex else None)
        self.topics: dict[str, _Topic] = {}
        self.polled = PolledGroup()
        self.matched = None             # what the ready file last said
        self.nodes_seen: set[str] = set()
        self.parameter_queries: dict[str, dict] = {}
        self.description_topic = self.resolve_topic_name(contract.TOPIC_DESCRIPTION)
        self.description_text = None

        for relative, (type_name, qos) in RUN_TOPICS.items():
            name = self.resolve_topic_name(relative)
            if self.selected(name):
                latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                self.subscribe(name, type_name, reliable=True, latched=latched)
        self.create_timer(cfg.poll_period, self.on_poll)
        self.create_timer(cfg.flush_period, self.on_flush)
        self.create_timer(cfg.discovery_period, self.on_discovery)
        self.on_discovery()
        self.writer.flush()
        self.update_ready_file()
        self.get_logger().info(
            f'recording to {self.bag_dir}/ ({len(self.topics)} topics subscribed at start-up; '
            f'flush every {cfg.flush_period:g} s)')

    # --- which topics ---------------------------------------------------------------------

    def in_namespace(self, name: str) -> bool:
        return self.selection.in_namespace(name)

    def selected(self, name: str) -> bool:
        return self.selection.selected(name)

    def subscribe(self, name: str, type_name: str, reliable: bool, latched: bool) -> None:
        try:
            msg_type = import_message_type(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warn(f'cannot record {name}: type {type_name} is not installed',
                                   once=True)
            return
        topic = _Topic(name, type_name)
        topic.latched = latched
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.config.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        self.topics[name] = topic
        topic.subscription = self.create_subscription(
            msg_type, name, never_called, qos, raw=True, callback_group=self.polled)

    def ensure_channel(self, topic: _Topic) -> None:
        """Creates the topic's MCAP channel with the QoS its publishers offer right now."""
        if topic.channel_ready:
            return
        infos = self.get_publishers_info_by_topic(topic.name)
        hashes = [str(i.topic_type_hash) for i in infos if str(i.topic_type_hash) != 'INVALID']
        types = {i.topic_type for i in infos}
        if types and topic.type_name not in types:
            self.get_logger().warn(f'{topic.name}: publishers use {sorted(types)}, recording '
                                   f'as {topic.type_name}')
        self.writer.add_topic(
            TopicInfo(topic.name, topic.type_name, 'cdr',
                      [from_rclpy(i.qos_profile) for i in infos],
                      hashes[0] if hashes else self.definitions.type_hash(topic.type_name)),
            self.definitions.get(topic.type_name))
        topic.publishers = len(infos)
        topic.channel_ready = True

    # --- the hot path -----------------------------------------------------------------------

    def on_poll(self) -> None:
        """Takes everything waiting on every subscription. Polling, not a callback per
        message: the executor wakes up poll_period apart whatever the message rate, and each
        wake-up records a whole batch, so the recorder costs little CPU at full speed. The
        batch is written in receive-time order, so the file is in log-time order."""
        batch = []
        for topic in self.topics.values():
            batch.extend(self.take(topic, DRAIN_LIMIT))
        batch.sort(key=_receive_time)
        for topic, data, info in batch:
            self.record(topic, data, info)

    @staticmethod
    def take(topic: _Topic, limit: int | None = None) -> list:
        return [(topic, data, info) for data, info in take_serialized(topic.subscription, limit)]

    def record(self, topic: _Topic, data: bytes, info: dict) -> None:
        if not topic.channel_ready:
            self.ensure_channel(topic)
        log_time = info.get('received_timestamp') or time.time_ns()
        if log_time < topic.last_log_time:
            # A repaired (resent) sample can carry a later receive time than its successor;
            # keep log times monotonic per topic, as readers expect.
            log_time = topic.last_log_time
            topic.reordered += 1
        topic.last_log_time = log_time
        sequence = info.get('publication_sequence_number') or 0
        if sequence and topic.publishers <= 1:
            if topic.first_sequence is None:
                topic.first_sequence = sequence
            elif sequence > topic.last_sequence + 1:
                topic.sequence_gaps += sequence - topic.last_sequence - 1
            topic.last_sequence = sequence
        self.writer.write(topic.name, data, log_time, info.get('source_timestamp') or 0,
                          sequence)
        topic.count += 1
        if topic.name == self.description_topic:
            self.record_description(topic.name, data)

    def record_description(self, name: str, data: bytes) -> None:
        try:
            text = cdr.string(data)
        except cdr.CdrError:
            return
        if text != self.description_text:
            self.description_text = text
            self.writer.add_metadata(DESCRIPTION_RECORD, {'topic': name, 'description': text})

    # --- timers ---------------------------------------------------------------------------------

    def on_flush(self) -> None:
        self.writer.flush()

    def on_discovery(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.topics or not self.selected(name) or not types:
                continue
            infos = self.get_publishers_info_by_topic(name)
            if not infos:
                continue  # nothing to record yet (and no QoS to match)
            offered = adapt_request_to_offers(from_rclpy(i.qos_profile) for i in infos)
            self.subscribe(name, types[0], reliable=offered.reliability == 'reliable',
                           latched=offered.latched)
        for topic in self.topics.values():
            if not topic.channel_ready and self.count_publishers(topic.name):
                self.ensure_channel(topic)
            elif topic.channel_ready and topic.publishers == 1 and \
                    self.count_publishers(topic.name) > 1:
                topic.publishers = 2  # sequence numbers now interleave; stop checking them
        self.discover_nodes()
        self.update_ready_file()

    def update_ready_file(self) -> None:
        """The ready file says the recorder is subscribed, and how many publishers each
        subscription has matched: a launcher starts the next node once the previous one's
        topics are matched, so no first message is missed."""
        if not self.config.ready_file:
            return
        matched = {name: t.subscription.get_publisher_count() for name, t in self.topics.items()}
        if matched != self.matched:
            self.matched = matched
            write_ready_file(self.config.ready_file, self.bag_dir, matched)

    # --- every node's parameters -----------------------------------------------------------------

    def discover_nodes(self) -> None:
        """Asks each new node of the namespace for all its parameters, without ever blocking:
        each discovery tick moves every query one step (list the names, then get each value).
        A request unanswered for RESEND_AFTER is sent again: a service may answer before its
        reply writer has matched our client (discovery is asymmetric), and that reply is lost."""
        me = self.get_fully_qualified_name()
        now = time.monotonic()
        for name, ns in self.get_node_names_and_namespaces():
            fqn = ns.rstrip('/') + '/' + name
            if fqn == me or fqn in self.nodes_seen or fqn in self.parameter_queries \
                    or not self.in_namespace(fqn):
                continue
            self.parameter_queries[fqn] = {
                'list': self.create_client(ListParameters, fqn + '/list_parameters'),
                'get': self.create_client(GetParameters, fqn + '/get_parameters'),
                'since': now, 'names': None, 'requests': {}}
        for fqn, query in list(self.parameter_queries.items()):
            if now - query['since'] > PARAMETER_QUERY_TIMEOUT:
                self.get_logger().warn(f'no parameters recorded for {fqn}: it did not answer')
                self.end_query(fqn)
                continue
            if query['names'] is None:
                wanted, client = {None: ListParameters.Request()}, query['list']
            else:
                wanted = {n: GetParameters.Request(names=[n]) for n in query['names']}
                client = query['get']
            if not client.service_is_ready():
                continue
            for key, request in wanted.items():
                sent = query['requests'].get(key)
                if sent is None or (not sent[1].done() and now - sent[0] > RESEND_AFTER):
                    query['requests'][key] = (now, client.call_async(request))
            self.collect_parameters(fqn)

    def collect_parameters(self, fqn: str) -> None:
        query = self.parameter_queries[fqn]
        requests = query['requests']
        if query['names'] is None:
            listed = requests.get(None)
            if listed is not None and listed[1].done() and listed[1].result() is not None:
                query['names'] = list(listed[1].result().result.names)
                query['requests'] = {}
            return
        answers = {n: requests.get(n) for n in query['names']}
        if not all(a is not None and a[1].done() for a in answers.values()):
            return
        values = {}
        for name, (_, future) in answers.items():
            answer = future.result()
            # A parameter declared without a value makes rclpy answer with nothing.
            values[name] = (parameter_value_to_python(answer.values[0])
                            if answer is not None and answer.values else None)
        self.writer.add_metadata(PARAMETERS_RECORD, {
            'node': fqn, 'parameters': json.dumps(values, sort_keys=True, default=list)})
        self.end_query(fqn)

    def end_query(self, fqn: str) -> None:
        query = self.parameter_queries.pop(fqn)
        self.nodes_seen.add(fqn)
        for client in (query['list'], query['get']):
            self.destroy_client(client)

    # --- shutdown -------------------------------------------------------------------------------

    def drain(self) -> None:
        for topic in self.topics.values():
            try:
                for _, data, info in self.take(topic):
                    self.record(topic, data, info)
            except Exception:  # noqa: BLE001 - the context may already be gone
                continue

    def stats(self) -> dict:
        return {t.name: {'count': t.count, 'first_sequence': t.first_sequence,
                         'last_sequence': t.last_sequence, 'sequence_gaps': t.sequence_gaps,
                         'reordered': t.reordered, 'publishers': t.publishers}
                for t in self.topics.values()}

    def close(self) -> None:
        if self.writer.closed:
            return
        self.drain()
        stats = self.stats()
        self.writer.add_metadata(RECORDER_STATS_RECORD,
                                 {'topics': json.dumps(stats, sort_keys=True)})
        metadata = self.writer.close()
        gaps = sum(s['sequence_gaps'] for s in stats.values())
        self.get_logger().info(
            f'closed {self.bag_dir}/: {metadata.message_count} messages on '
            f'{sum(1 for s in stats.values() if s["count"])} topics in '
            f'{len(metadata.files)} file(s); {gaps} messages missing between received ones')


def write_ready_file(path: str, bag_dir: str, matched: dict) -> None:
    tmp = path + '.tmp'
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    with open(tmp, 'w', encoding='utf-8') as f:
        json.dump({'bag': os.path.abspath(bag_dir), 'pid': os.getpid(), 'matched': matched}, f)
    os.replace(tmp, path)


# --- command line: ros2 bag record-like options on top of the ROS parameters ---------------

def ros_arguments(argv: list[str]) -> list[str]:
    """Turns ``[-o NAME] [-e REGEX] [-b BYTES] [-d SECONDS] [topics...]`` into ``-p`` overrides;
    anything from ``--ros-args`` on is passed through unchanged."""
    cut = argv.index('--ros-args') if '--ros-args' in argv else len(argv)
    own, ros = argv[:cut], argv[cut:]
    parser = argparse.ArgumentParser(prog='recorder', description=(
        'Record topics to a rosbag2-compatible MCAP bag. Options map onto ROS parameters; '
        'pass others with --ros-args -p name:=value.'))
    parser.add_argument('topics', nargs='*', help='topics to record (default: the namespace)')
    parser.add_argument('-o', '--output', help='bag directory to create')
    parser.add_argument('-e', '--regex', help='record topics matching this regex')
    parser.add_argument('-x', '--exclude-regex', help='do not record topics matching this')
    parser.add_argument('-b', '--max-bag-size', type=int, help='split at this many bytes')
    parser.add_argument('-d', '--max-bag-duration', type=float, help='split after seconds')
    parser.add_argument('--compression', choices=('zstd', 'none'))
    parser.add_argument('--ready-file', help='written once subscribed')
    args = parser.parse_args(own)
    overrides = []
    if args.topics:
        overrides += ['-p', 'topics:=' + json.dumps(args.topics)]
    for key in ('output', 'regex', 'exclude_regex', 'compression', 'ready_file'):
        value = getattr(args, key)
        if value is not None:
            overrides += ['-p', f'{key}:={json.dumps(value)}']
    for key in ('max_bag_size', 'max_bag_duration'):
        value = getattr(args, key)
        if value is not None:
            overrides += ['-p', f'{key}:={value}']
    if not overrides:
        return ros
    return ['--ros-args', *overrides, *ros[1:]] if ros else ['--ros-args', *overrides]


def main(args=None) -> int:
    argv = sys.argv[1:] if args is None else list(args)
    ros_args = ros_arguments(argv)
    use_fast_announcements()  # before rclpy.init creates the participant
    return run_node(RecorderNode, 'recorder', [sys.argv[0], *ros_args])


if __name__ == '__main__':
    raise SystemExit(main())
