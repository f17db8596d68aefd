"""ROS 2 node recording a run into a rosbag2-compatible MCAP bag (``ros2 run rl_bag recorder``).

A thin adapter around :class:`rl_bag.writer.BagWriter`: serialized subscriptions (``raw=True``:
the bytes go to the file as received, never decoded), log time = the middleware's receive
time, publish time = the publisher's source timestamp, as ``ros2 bag record`` does on Jazzy.

* Topics (:mod:`rl_bag.topic_selection`): every topic of the node's namespace by default, or
  ``topics`` / ``regex``. The contract's topics are subscribed at start-up (see
  :mod:`rl_bag.run_topics`), others as discovered, with rosbag2's rule for the subscription
  QoS (reliable / transient_local only when every publisher offers it) and a deep history.
* The subscriptions are polled in batches (:mod:`rl_bag.take_loop`), not run per message.
* A timer flushes (closes the MCAP chunk and fsyncs) every ``flush_period`` <= 1 s: a SIGKILL
  loses at most that much. SIGINT, SIGTERM and SIGHUP close the bag properly.
* The run's metadata (git commit, host, package versions, every node's parameters through
  :mod:`rl_bag.parameter_harvest`, the env description) goes into MCAP metadata records.
* A bag that cannot be extended (a full disk, any OSError on its files) ends the recording: the
  writer closes it at what is on disk (:class:`rl_bag.writer.BagCutShort`), one line on stderr
  says what was kept, and the recorder exits with :data:`EXIT_BAG_CUT_SHORT`.
"""
from __future__ import annotations

import contextlib
import json
import os
import sys

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rl_bag.bag_cli import Option, parameter_overrides, run_bag_node
from rl_bag.decode import DecodeError, deserialize, import_message_type
from rl_bag.metadata import TopicInfo
from rl_bag.msgdefs import DefinitionSource
from rl_bag.parameter_harvest import ParameterHarvester
from rl_bag.qos import adapt_request_to_offers
from rl_bag.recorder_config import RecorderConfig, default_bag_name
from rl_bag.ros_qos import from_rclpy
from rl_bag.run_info import (DESCRIPTION_RECORD, PACKAGES_RECORD, PARAMETERS_RECORD,
                             RECORDER_STATS_RECORD, RUN_RECORD, packages_record, run_record)
from rl_bag.run_topics import RUN_TOPICS
from rl_bag.take_loop import PolledGroup, RecordedTopic, never_called, take_batch
from rl_bag.topic_selection import TopicSelection
from rl_bag.writer import EXIT_BAG_CUT_SHORT, BagCutShort, BagWriter, WriterOptions
from rl_msgs_py import contract
from rl_core.config import ConfigError
from rl_core.files import write_text_atomic
from rl_runtime.ros_params import declare_configs


class RecorderNode(Node):

    def __init__(self, overrides: dict | None = None):
        super().__init__('recorder', parameter_overrides=parameter_overrides(overrides or {}))
        self.config, = declare_configs(self, lambda values: [RecorderConfig])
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

        self.selection = TopicSelection.make(
            self.get_namespace(), (self.resolve_topic_name(t) for t in cfg.topics),
            cfg.regex, cfg.exclude_regex)
        self.topics: dict[str, RecordedTopic] = {}
        self.polled = PolledGroup()
        self.matched = None             # what the ready file last said (matched, harvested)
        self.harvester = ParameterHarvester(self, self.selection.in_namespace,
                                            self.record_parameters)
        self.description_topic = self.resolve_topic_name(contract.TOPIC_DESCRIPTION)
        self.description_text = None

        for relative, (type_name, qos) in RUN_TOPICS.items():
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
    Option('output', ('-o', '--output')),
    Option('regex', ('-e', '--regex')),
    Option('exclude_regex', ('-x', '--exclude-regex')),
    Option('max_bag_size', ('-b', '--max-bag-size')),
    Option('max_bag_duration', ('-d', '--max-bag-duration')),
    Option('compression', ('--compression',)),
    Option('ready_file', ('--ready-file',)),
)


def main(args=None) -> int:
    recorders = []

    def recorder(overrides) -> RecorderNode:
        recorders.append(RecorderNode(overrides))
        return recorders[-1]
    try:
        code = run_bag_node(recorder, 'recorder', RecorderConfig, OPTIONS,
                            'Record topics to a rosbag2-compatible MCAP bag.', args)
        cut_short = recorders[0].writer.cut_short if recorders else ''
    except BagCutShort as exc:      # raised while recording (the bag is closed already)
        cut_short = str(exc)
    if not cut_short:
        return code
    with contextlib.suppress(OSError):      # stderr may be a log file on the full disk
        print(f'recorder: {cut_short}', file=sys.stderr, flush=True)
    return EXIT_BAG_CUT_SHORT


if __name__ == '__main__':
    raise SystemExit(main())
