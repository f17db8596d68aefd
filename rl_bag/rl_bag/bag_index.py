"""rosbag2's bag metadata rebuilt from what the ``.mcap`` files hold (as ``ros2 bag reindex``).

Topics (type, serialization format, offered QoS, type hash) come from the files' channels,
counts and times from their messages, ``ros_distro`` and ``custom_data`` from the ``rosbag2``
metadata record a file carries. Pure: no rclpy.
"""
from __future__ import annotations

import yaml

from rl_bag.mcap_file import Channel, McapFile, Message
from rl_bag.metadata import ROSBAG2_RECORD, BagMetadata, FileInfo, TopicInfo
from rl_bag.qos import parse_profiles


def topic_info(channel: Channel) -> TopicInfo:
    try:
        offered = parse_profiles(channel.metadata.get('offered_qos_profiles', ''))
    except (ValueError, yaml.YAMLError):
        offered = []
    return TopicInfo(channel.topic, channel.schema.name if channel.schema else '',
                     channel.message_encoding, offered,
                     channel.metadata.get('topic_type_hash', ''))


def recorded_metadata(records) -> BagMetadata | None:
    """The metadata a ``rosbag2`` record of a file says (the last one that parses)."""
    for name, data in reversed(records):
        if name != ROSBAG2_RECORD:
            continue
        try:
            node = yaml.safe_load(data.get('serialized_metadata', ''))
            return BagMetadata.from_node(node)
        except (yaml.YAMLError, ValueError, KeyError, TypeError, AttributeError):
            continue
    return None


class MetadataBuilder:
    """Feed it each file's channels and messages in order; :attr:`metadata` is the result."""

    def __init__(self):
        self.metadata = BagMetadata()
        self.topics: dict[str, TopicInfo] = {}
        self._distro_known = False

    def start_file(self, relative_path: str) -> None:
        self.metadata.relative_file_paths.append(relative_path)
        self.metadata.files.append(FileInfo(relative_path))

    def add_channels(self, channels) -> None:
        for channel in channels:
            if channel.topic not in self.topics:
                self.topics[channel.topic] = topic_info(channel)
        self.metadata.topics = list(self.topics.values())

    def add_message(self, message: Message) -> None:
        self.topics[message.topic].message_count += 1
        self.metadata.files[-1].add_message(message.log_time)
        self.metadata.add_message(message.log_time)

    def add_records(self, records) -> None:
        """ros_distro and custom_data from the first file whose rosbag2 record has them."""
        recorded = recorded_metadata(records)
        if recorded is not None and not self._distro_known:
            self.metadata.ros_distro = recorded.ros_distro or self.metadata.ros_distro
            self.metadata.custom_data = dict(recorded.custom_data)
            self._distro_known = True

    def add_file(self, mcap: McapFile, relative_path: str, each_message=None):
        """Reads a whole file (tolerantly) into the metadata, calling ``each_message(message)``
        for every message read; returns the file's report."""
        self.start_file(relative_path)
        for message in mcap.messages():
            if message.topic not in self.topics:
                self.add_channels(mcap.channels.values())
            self.add_message(message)
            if each_message is not None:
                each_message(message)
        self.add_channels(mcap.channels.values())
        self.add_records(mcap.report.metadata_records)
        return mcap.report
