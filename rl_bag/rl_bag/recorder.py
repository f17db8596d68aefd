"""Recording a run (``ros2 bag record``): the recorder's parameters, its Fast DDS announcements,
the parameters it harvests from the run's nodes, and the recorder node."""
from __future__ import annotations

import json
import os
import re
import sys
import time
from dataclasses import dataclass

import yaml
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rl_bag.launch import default_bag_name
from rl_bag.metadata import (DESCRIPTION_RECORD, PACKAGES_RECORD, PARAMETERS_RECORD,
                             RECORDER_STATS_RECORD, RUN_RECORD, TopicInfo, packages_record,
                             run_record)
from rl_bag.writer import BagCutShort, BagWriter, WriterOptions
from rl_core.config import ConfigError, ValidatedConfig, param
from rl_core.files import write_text_atomic
from rl_msgs_py import contract
from rl_runtime.command_line import Option, parameter_overrides
from rl_runtime.hot_path import HotGroup
from rl_runtime.isolation import FAST_DDS_RMW, PROFILE_VARIABLES, uses_loopback_profile
from rl_runtime.msgdefs import DefinitionSource, share_directory
from rl_runtime.qos_profiles import Qos, adapt_request_to_offers, from_rclpy, to_rclpy
from rl_runtime.ros_params import declare_configs
from rl_runtime.serialized import (DecodeError, deserialize, import_message_type, never_called,
                                   take_serialized)
from rl_runtime.topic_selection import TopicSelection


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
    eval_per_env: int = param(0, 'The evaluation episodes the launcher samples per env: the '
                                 'first this many each env started (the demo: '
                                 '--eval-episodes / num_envs, rounded up), kept in the run '
                                 'metadata: analyze\'s headline takes the same. 0: as many '
                                 'as every env has finished.', low=0, high=2**31)
    git_dir: str = param('', 'Directory whose git commit is stored in the run metadata; '
                             'empty: the working directory.')
    qos_profile_overrides_path: str = param(
        '', 'YAML file of QoS profiles by topic name (history, depth, reliability, '
            'durability, ...: the keys of offered_qos_profiles) to subscribe those topics '
            'with, as ros2 bag record --qos-profile-overrides-path; empty: none.')

    def validate(self) -> None:
        for name in ('regex', 'exclude_regex'):
            try:
                re.compile(getattr(self, name))
            except re.error as exc:
                raise ConfigError(name, f'not a regular expression: {exc}') from None


def qos_overrides(path: str, depth: int) -> dict[str, Qos]:
    """The profiles of a QoS overrides file by topic name (a profile without a depth gets
    ``depth``). Raises :class:`ConfigError` naming qos_profile_overrides_path."""
    name = 'qos_profile_overrides_path'
    if not path:
        return {}
    try:
        with open(path, encoding='utf-8') as f:
            document = yaml.safe_load(f) or {}
        if not isinstance(document, dict) or not all(
                isinstance(t, str) and isinstance(p, dict) for t, p in document.items()):
            raise ValueError('expected a mapping of topic names to QoS profiles')
        return {topic: Qos.from_node({'depth': depth, **profile})
                for topic, profile in document.items()}
    except (OSError, yaml.YAMLError, ValueError, TypeError) as exc:
        raise ConfigError(name, f'{path}: {exc}') from None


# ------------------------------------------------------------------------------------------------
# Fast DDS participant announcements for the recorder and the player.
#
# A DDS participant learns of another one from that one's announcements. Fast DDS sends a few at
# start-up, then one every 3 s; a node started while the recorder already runs may therefore
# publish for seconds before it knows the recorder, and those messages never reach the bag. The
# recorder (and player) announce every 50 ms instead (config/recorder_fastdds.xml), so any node
# started after them finds them before it publishes. Only our own process is affected, and only
# when no other Fast DDS profile or RMW is configured, or the one configured is rl_runtime's
# loopback profile (then config/recorder_fastdds_loopback.xml: the same, announcing every 50 ms).

def use_fast_announcements(environ=os.environ) -> str:
    """Points Fast DDS at the recorder's profile (see config/recorder_fastdds.xml) unless
    another RMW or profile is configured; returns the profile used ('' if none)."""
    if environ.get('RMW_IMPLEMENTATION', FAST_DDS_RMW) != FAST_DDS_RMW:
        return ''
    if uses_loopback_profile(environ):
        name = 'recorder_fastdds_loopback.xml'
    elif any(environ.get(v) for v in PROFILE_VARIABLES):
        return ''
    else:
        name = 'recorder_fastdds.xml'
    share = share_directory('rl_bag')
    profile = '' if share is None else str(share / 'config' / name)
    if profile and os.path.isfile(profile):
        environ[PROFILE_VARIABLES[0]] = profile
        return profile
    return ''


# ------------------------------------------------------------------------------------------------
# Every node's parameters for the run metadata, asked for without ever blocking the recorder.
#
# Each new node of the namespace gets an ``rclpy.parameter_client.AsyncParameterClient``; every
# discovery tick moves each query one step (list the names, then get each value, one request per
# name: a parameter declared without a value makes rclpy answer a batch with nothing). A request
# unanswered for RESEND_AFTER is sent again: a service may answer before its reply writer has
# matched our client (discovery is asymmetric), and that reply is lost.

QUERY_TIMEOUT = 30.0
RESEND_AFTER = 1.0


class _Query:

    def __init__(self, client: AsyncParameterClient, now: float):
        self.client = client
        self.since = now
        self.names: list[str] | None = None      # None until the list is answered
        self.requests: dict = {}                 # name (None: the list) -> (sent at, future)

    def send(self, now: float) -> None:
        wanted = [None] if self.names is None else self.names
        for key in wanted:
            sent = self.requests.get(key)
            if sent is None or (not sent[1].done() and now - sent[0] > RESEND_AFTER):
                future = (self.client.list_parameters() if key is None
                          else self.client.get_parameters([key]))
                self.requests[key] = (now, future)

    def collect(self) -> dict | None:
        """The parameters once every answer is in (advancing from list to get), else None."""
        if self.names is None:
            listed = self.requests.get(None)
            if listed is not None and listed[1].done() and listed[1].result() is not None:
                self.names = list(listed[1].result().result.names)
                self.requests = {}
            return {} if self.names == [] else None
        answers = [self.requests.get(n) for n in self.names]
        if not all(a is not None and a[1].done() for a in answers):
            return None
        values = {}
        for name, (_, future) in zip(self.names, answers):
            answer = future.result()
            values[name] = (parameter_value_to_python(answer.values[0])
                            if answer is not None and answer.values else None)
        return values


class ParameterHarvester:
    """Calls ``on_parameters(node name, {parameter: value})`` once per node ``in_scope``."""

    def __init__(self, node, in_scope, on_parameters):
        self.node = node
        self.in_scope = in_scope
        self.on_parameters = on_parameters
        self.done: set[str] = set()
        self.queries: dict[str, _Query] = {}

    def tick(self) -> None:
        me = self.node.get_fully_qualified_name()
        now = time.monotonic()
        for name, ns in self.node.get_node_names_and_namespaces():
            fqn = contract.qualified(ns, name)
            if fqn != me and fqn not in self.done and fqn not in self.queries \
                    and self.in_scope(fqn):
                # AsyncParameterClient has no destroy: its few clients live as long as the
                # recorder (a handful of nodes per run).
                self.queries[fqn] = _Query(AsyncParameterClient(self.node, fqn), now)
        for fqn, query in list(self.queries.items()):
            if now - query.since > QUERY_TIMEOUT:
                self.node.get_logger().warn(f'no parameters recorded for {fqn}: it did not '
                                            'answer')
                self._end(fqn)
                continue
            if not query.client.services_are_ready():
                continue
            query.send(now)
            values = query.collect()
            if values is not None:
                self.on_parameters(fqn, values)
                self._end(fqn)

    def _end(self, fqn: str) -> None:
        self.queries.pop(fqn)
        self.done.add(fqn)


# ------------------------------------------------------------------------------------------------
# ROS 2 node recording a run into a rosbag2-compatible MCAP bag (``ros2 bag record``).
#
# A thin adapter around :class:`rl_bag.writer.BagWriter`: serialized subscriptions (``raw=True``:
# the bytes go to the file as received, never decoded), log time = the middleware's receive
# time, publish time = the publisher's source timestamp, as ``ros2 bag record`` does on Jazzy.
#
# * Topics (:mod:`rl_runtime.topic_selection`): every topic of the node's namespace by default, or
#   ``topics`` / ``regex``. The contract's topics are subscribed at start-up (see
#   ``rl_msgs_py.contract.TOPICS``), others as discovered, with rosbag2's rule for the subscription
#   QoS (reliable / transient_local only when every publisher offers it) and a deep history.
# * The subscriptions are polled in batches (:mod:`rl_runtime.serialized`), not run per message.
# * A timer flushes (closes the MCAP chunk and fsyncs) every ``flush_period`` <= 1 s: a SIGKILL
#   loses at most that much. SIGINT, SIGTERM and SIGHUP close the bag properly.
# * The run's metadata (git commit, host, package versions, every node's parameters through
#   :mod:`rl_bag.recorder`, the env description) goes into MCAP metadata records.
# * A bag that cannot be extended (a full disk, any OSError on its files) ends the recording: the
#   writer closes it at what is on disk (:class:`rl_bag.writer.BagCutShort`), one line on stderr
#   says what was kept, and the recorder exits with :data:`EXIT_BAG_CUT_SHORT`.

# The recorder's hot path: every poll period it takes all that waits on each subscription
# (:func:`take_batch`) and records the batch in receive-time order. The executor thus wakes up
# ``poll_period`` apart whatever the message rate, and recording at full lock-step speed costs
# little CPU.

# Messages taken from one subscription per poll before moving on to the next.
DRAIN_LIMIT = 5000


class RecordedTopic:
    """One recorded topic: its subscription and what was seen on it."""

    def __init__(self, name: str, type_name: str, latched: bool = False):
        self.name = name
        self.type_name = type_name
        self.latched = latched
        self.subscription = None
        self.channel_ready = False
        self.publishers = 0
        self.count = 0
        self.last_log_time = 0
        self.first_sequence = None
        self.last_sequence = None
        self.sequence_gaps = 0      # messages missing between two received ones
        self.reordered = 0          # receive times that went backwards (clamped)

    def stamp(self, info: dict) -> tuple[int, int, int]:
        """(log time, publish time, sequence) of a message taken with ``info``, counting
        sequence gaps on the way."""
        log_time = info.get('received_timestamp') or time.time_ns()
        if log_time < self.last_log_time:
            # A repaired (resent) sample can carry a later receive time than its successor;
            # keep log times monotonic per topic, as readers expect.
            log_time = self.last_log_time
            self.reordered += 1
        self.last_log_time = log_time
        sequence = info.get('publication_sequence_number') or 0
        if sequence and self.publishers <= 1:
            if self.first_sequence is None:
                self.first_sequence = sequence
            elif sequence > self.last_sequence + 1:
                self.sequence_gaps += sequence - self.last_sequence - 1
            self.last_sequence = sequence
        self.count += 1
        return log_time, info.get('source_timestamp') or 0, sequence

    def stats(self) -> dict:
        return {'count': self.count, 'first_sequence': self.first_sequence,
                'last_sequence': self.last_sequence, 'sequence_gaps': self.sequence_gaps,
                'reordered': self.reordered, 'publishers': self.publishers}


def take(topic: RecordedTopic, limit: int | None = None) -> list:
    """``(topic, bytes, info)`` of every message waiting on the topic's subscription."""
    return [(topic, data, info) for data, info in take_serialized(topic.subscription, limit)]


def take_batch(topics, limit: int | None = DRAIN_LIMIT) -> list:
    """What waits on every subscription, in receive-time order (so the file is in log-time
    order)."""
    batch = []
    for topic in topics:
        batch.extend(take(topic, limit))
    batch.sort(key=lambda item: item[2].get('received_timestamp') or 0)
    return batch


class RecorderNode(Node):

    def __init__(self, overrides: dict | None = None):
        super().__init__('recorder', parameter_overrides=parameter_overrides(overrides or {}))
        self.config, = declare_configs(self, lambda values: [RecorderConfig])
        cfg = self.config
        self.bag_dir = cfg.output or default_bag_name('rosbag2')
        self.qos_overrides = {self.resolve_topic_name(topic): qos for topic, qos in
                              qos_overrides(cfg.qos_profile_overrides_path, cfg.depth).items()}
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

        self.selection = TopicSelection.make(
            self.get_namespace(), (self.resolve_topic_name(t) for t in cfg.topics),
            cfg.regex, cfg.exclude_regex)
        self.topics: dict[str, RecordedTopic] = {}
        self.polled = HotGroup()
        self.matched = None             # what the ready file last said (matched, harvested)
        self.harvester = ParameterHarvester(self, self.selection.in_namespace,
                                            self.record_parameters)
        self.description_topic = self.resolve_topic_name(contract.TOPIC_DESCRIPTION)
        self.description_text = None

        for relative, (type_name, qos) in contract.TOPICS.items():
            name = self.resolve_topic_name(relative)
            if self.selection.selected(name):
                latched = qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
                self.subscribe(name, type_name, reliable=True, latched=latched)
        self.create_timer(cfg.poll_period, self.on_poll)
        self.create_timer(cfg.flush_period, self.writer.flush)
        self.create_timer(cfg.discovery_period, self.on_discovery)
        self.on_discovery()
        self.writer.flush()
        self.update_ready_file()
        self.get_logger().info(
            f'recording to {self.bag_dir}/ ({len(self.topics)} topics subscribed at start-up; '
            f'flush every {cfg.flush_period:g} s)')

    # --- subscriptions and channels -------------------------------------------------------

    def subscribe(self, name: str, type_name: str, reliable: bool, latched: bool) -> None:
        try:
            msg_type = import_message_type(type_name)
        except (ImportError, AttributeError, ValueError):
            self.get_logger().warn(f'cannot record {name}: type {type_name} is not installed',
                                   once=True)
            return
        topic = self.topics[name] = RecordedTopic(name, type_name, latched)
        qos = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=self.config.depth,
            reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
            durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)
        if name in self.qos_overrides:
            qos = to_rclpy(self.qos_overrides[name])
        topic.subscription = self.create_subscription(
            msg_type, name, never_called, qos, raw=True, callback_group=self.polled)

    def ensure_channel(self, topic: RecordedTopic) -> None:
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

    # --- recording ------------------------------------------------------------------------

    def on_poll(self) -> None:
        for topic, data, info in take_batch(self.topics.values()):
            self.record(topic, data, info)

    def record(self, topic: RecordedTopic, data: bytes, info: dict) -> None:
        if not topic.channel_ready:
            self.ensure_channel(topic)
        log_time, publish_time, sequence = topic.stamp(info)
        self.writer.write(topic.name, data, log_time, publish_time, sequence)
        if topic.name == self.description_topic:
            self.record_description(topic.name, data)

    def record_description(self, name: str, data: bytes) -> None:
        try:
            text = deserialize(data, 'std_msgs/msg/String').data
        except DecodeError:
            return
        if text != self.description_text:
            self.description_text = text
            self.writer.add_metadata(DESCRIPTION_RECORD, {'topic': name, 'description': text})

    def record_parameters(self, node: str, values: dict) -> None:
        self.writer.add_metadata(PARAMETERS_RECORD, {
            'node': node, 'parameters': json.dumps(values, sort_keys=True, default=list)})

    # --- discovery ------------------------------------------------------------------------

    def on_discovery(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self.topics or not self.selection.selected(name) or not types:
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
        self.harvester.tick()
        self.update_ready_file()

    def update_ready_file(self) -> None:
        """The ready file says the recorder is subscribed, how many publishers each
        subscription has matched, and whose parameters it has asked for (recorded, or given up
        on): a launcher starts the next node once the previous one's topics are matched, and
        the episodes once the nodes' parameters are in the bag, so a short run loses
        neither its first messages nor its parameters."""
        if not self.config.ready_file:
            return
        matched = {name: t.subscription.get_publisher_count() for name, t in self.topics.items()}
        harvested = sorted(self.harvester.done)
        if (matched, harvested) != self.matched:
            self.matched = (matched, harvested)
            try:
                write_ready_file(self.config.ready_file, self.bag_dir, matched, harvested)
            except OSError as exc:   # its disk is full: the launcher waiting for it says so
                self.get_logger().warn(f'cannot write the ready file {self.config.ready_file}'
                                       f' ({exc.strerror or exc})', once=True)

    # --- shutdown -------------------------------------------------------------------------

    def close(self) -> None:
        """Takes what is still queued, then closes the bag (summary, footer, metadata.yaml).
        A bag cut short now (a full disk) is closed by the writer; main() says so."""
        if self.writer.closed:
            return
        try:
            for topic, data, info in take_batch(self.topics.values(), limit=None):
                self.record(topic, data, info)
        except Exception:  # noqa: BLE001 - the context may already be gone (or the disk full)
            pass
        stats = {t.name: t.stats() for t in self.topics.values()}
        try:
            self.writer.add_metadata(RECORDER_STATS_RECORD,
                                     {'topics': json.dumps(stats, sort_keys=True)})
            metadata = self.writer.close()
        except BagCutShort:
            return
        gaps = sum(s['sequence_gaps'] for s in stats.values())
        self.get_logger().info(
            f'closed {self.bag_dir}/: {metadata.message_count} messages on '
            f'{sum(1 for s in stats.values() if s["count"])} topics in '
            f'{len(metadata.files)} file(s); {gaps} messages missing between received ones')


def write_ready_file(path: str, bag_dir: str, matched: dict, parameters=()) -> None:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    write_text_atomic(path, json.dumps({'bag': os.path.abspath(bag_dir), 'pid': os.getpid(),
                                        'matched': matched, 'parameters': list(parameters)}))


# ros2 bag record's options, each onto its parameter.
OPTIONS = (
    Option('topics', metavar='TOPIC'),
    Option('topics', ('--topics',), metavar='TOPIC'),
    Option('output', ('-o', '--output')),
    Option('regex', ('-e', '--regex')),
    Option('exclude_regex', ('-x', '--exclude-regex')),
    Option('max_bag_size', ('-b', '--max-bag-size')),
    Option('max_bag_duration', ('-d', '--max-bag-duration')),
    Option('compression', ('--compression',)),
    Option('qos_profile_overrides_path', ('--qos-profile-overrides-path',), metavar='FILE'),
    Option('ready_file', ('--ready-file',)),
)
