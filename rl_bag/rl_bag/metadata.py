"""rosbag2 bag metadata (version 9, Jazzy): metadata.yaml and the ``rosbag2`` MCAP record.

The same structure is written twice, as rosbag2 does: once as ``metadata.yaml`` in the bag
directory (under ``rosbag2_bagfile_information``) and once inside each MCAP file as the
``serialized_metadata`` of a metadata record named ``rosbag2``. Pure: no rclpy.
"""
from __future__ import annotations

import os
from dataclasses import dataclass, field

import yaml

from rl_bag import rosbag2_yaml
from rl_bag.qos import Qos
from rl_core.files import write_text_atomic

METADATA_VERSION = 9
STORAGE_ID = 'mcap'
METADATA_FILENAME = 'metadata.yaml'
ROSBAG2_RECORD = 'rosbag2'
# rosbag2 starts its clocks at time_point::max() until the first message arrives.
TIME_MAX = 0x7FFF_FFFF_FFFF_FFFF


@dataclass
class TopicInfo:
    name: str
    type: str
    serialization_format: str = 'cdr'
    offered_qos_profiles: list[Qos] = field(default_factory=list)
    type_description_hash: str = ''
    message_count: int = 0

    def to_node(self) -> dict:
        return {'topic_metadata': {
                    'name': self.name, 'type': self.type,
                    'serialization_format': self.serialization_format,
                    'offered_qos_profiles': [p.to_node() for p in self.offered_qos_profiles],
                    'type_description_hash': self.type_description_hash},
                'message_count': int(self.message_count)}


class _Span:
    """Start, duration and count of messages, kept as rosbag2 keeps them: start = earliest
    log time, duration = latest - start."""

    def add_message(self, log_time: int) -> None:
        end = log_time if not self.message_count else \
            max(self.starting_time + self.duration, log_time)
        self.starting_time = min(self.starting_time, log_time)
        self.duration = end - self.starting_time
        self.message_count += 1


@dataclass
class FileInfo(_Span):
    path: str
    starting_time: int = TIME_MAX
    duration: int = 0
    message_count: int = 0

    def to_node(self) -> dict:
        return {'path': self.path,
                'starting_time': {'nanoseconds_since_epoch': int(self.starting_time)},
                'duration': {'nanoseconds': int(self.duration)},
                'message_count': int(self.message_count)}


@dataclass
class BagMetadata(_Span):
    relative_file_paths: list[str] = field(default_factory=list)
    files: list[FileInfo] = field(default_factory=list)
    topics: list[TopicInfo] = field(default_factory=list)
    starting_time: int = TIME_MAX
    duration: int = 0
    message_count: int = 0
    compression_format: str = ''
    compression_mode: str = ''
    custom_data: dict[str, str] = field(default_factory=dict)
    ros_distro: str = field(default_factory=lambda: os.environ.get('ROS_DISTRO', 'jazzy'))
    version: int = METADATA_VERSION
    storage_identifier: str = STORAGE_ID

    def to_node(self) -> dict:
        return {
            'version': self.version,
            'storage_identifier': self.storage_identifier,
            'duration': {'nanoseconds': int(self.duration)},
            'starting_time': {'nanoseconds_since_epoch': int(self.starting_time)},
            'message_count': int(self.message_count),
            'topics_with_message_count': [t.to_node() for t in self.topics],
            'compression_format': self.compression_format,
            'compression_mode': self.compression_mode,
            'relative_file_paths': list(self.relative_file_paths),
            'files': [f.to_node() for f in self.files],
            # yaml-cpp writes an empty map node as null.
            'custom_data': dict(self.custom_data) or None,
            'ros_distro': self.ros_distro,
        }

    def serialized(self) -> str:
        """The ``serialized_metadata`` value of the ``rosbag2`` MCAP metadata record."""
        return rosbag2_yaml.dump(self.to_node())

    def yaml_file_text(self) -> str:
        return rosbag2_yaml.dump({'rosbag2_bagfile_information': self.to_node()})

    def write(self, bag_dir: str) -> str:
        """Writes metadata.yaml atomically (a crash never leaves half a file)."""
        return write_text_atomic(os.path.join(bag_dir, METADATA_FILENAME),
                                 self.yaml_file_text())

    @classmethod
    def from_node(cls, node: dict) -> 'BagMetadata':
        version = int(node.get('version', 0))
        topics = []
        for entry in node.get('topics_with_message_count') or []:
            tm = entry.get('topic_metadata', {})
            offered = tm.get('offered_qos_profiles', [])
            if isinstance(offered, str):  # versions 4..8 kept a YAML string
                offered = yaml.safe_load(offered) or []
            topics.append(TopicInfo(
                name=tm['name'], type=tm['type'],
                serialization_format=tm.get('serialization_format', 'cdr'),
                offered_qos_profiles=[Qos.from_node(q) for q in offered],
                type_description_hash=tm.get('type_description_hash', '') or '',
                message_count=int(entry.get('message_count', 0))))
        files = [FileInfo(f['path'], int(f['starting_time']['nanoseconds_since_epoch']),
                          int(f['duration']['nanoseconds']), int(f['message_count']))
                 for f in node.get('files') or []]
        return cls(relative_file_paths=list(node.get('relative_file_paths') or []),
                   files=files, topics=topics,
                   starting_time=int(node['starting_time']['nanoseconds_since_epoch']),
                   duration=int(node['duration']['nanoseconds']),
                   message_count=int(node.get('message_count', 0)),
                   compression_format=node.get('compression_format', '') or '',
                   compression_mode=node.get('compression_mode', '') or '',
                   custom_data={str(k): str(v) for k, v in
                                (node.get('custom_data') or {}).items()},
                   ros_distro=node.get('ros_distro', '') or '', version=version,
                   storage_identifier=node.get('storage_identifier', STORAGE_ID))

    @classmethod
    def read(cls, bag_dir: str) -> 'BagMetadata':
        with open(os.path.join(bag_dir, METADATA_FILENAME), encoding='utf-8') as f:
            doc = yaml.safe_load(f)
        if not isinstance(doc, dict) or 'rosbag2_bagfile_information' not in doc:
            raise ValueError('metadata.yaml has no rosbag2_bagfile_information')
        return cls.from_node(doc['rosbag2_bagfile_information'])
