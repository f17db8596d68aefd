"""rosbag2 bag metadata (version 9, Jazzy): metadata.yaml and the ``rosbag2`` MCAP record.

The same structure is written twice, as rosbag2 does: once as ``metadata.yaml`` in the bag
directory (under ``rosbag2_bagfile_information``) and once inside each MCAP file as the
``serialized_metadata`` of a metadata record named ``rosbag2``. Pure: no rclpy.
"""
from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from ament_index_python.packages import get_packages_with_prefixes

from rl_bag.mcap_file import Channel, McapFile, Message
from rl_core.files import write_text_atomic
from rl_runtime.qos_profiles import Qos, parse_profiles, yaml_dump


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
        return yaml_dump(self.to_node())

    def yaml_file_text(self) -> str:
        return yaml_dump({'rosbag2_bagfile_information': self.to_node()})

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


# ------------------------------------------------------------------------------------------------
# ------------------------------------------------------------------------------------------------
# rosbag2's bag metadata rebuilt from what the ``.mcap`` files hold (as ``ros2 bag reindex``).
#
# Topics (type, serialization format, offered QoS, type hash) come from the files' channels,
# counts and times from their messages, ``ros_distro`` and ``custom_data`` from the ``rosbag2``
# metadata record a file carries. Pure: no rclpy.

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


# ------------------------------------------------------------------------------------------------
# What a bag needs to tell about its run so the run can be repeated. Pure: no rclpy.
#
# Collected once by the recorder and stored as MCAP metadata records: the git commit of the
# sources, the host and ROS environment, and the versions of every installed package.

RUN_RECORD = 'rl_bag.run'
PACKAGES_RECORD = 'rl_bag.packages'
PARAMETERS_RECORD = 'rl_bag.parameters'
DESCRIPTION_RECORD = 'rl_bag.env_description'
RECORDER_STATS_RECORD = 'rl_bag.recorder_stats'
_ENV_KEYS = ('ROS_DISTRO', 'RMW_IMPLEMENTATION', 'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
             'ROS_LOCALHOST_ONLY', 'PYTHONHASHSEED', 'OPENBLAS_CORETYPE')


def _git(args, cwd) -> str:
    try:
        out = subprocess.run(['git', *args], cwd=cwd, capture_output=True, text=True,
                             timeout=5, check=True)
    except (OSError, subprocess.SubprocessError):
        return ''
    return out.stdout.strip()


def git_state(directory: str | None = None) -> dict[str, str]:
    """Commit, branch and whether the work tree had uncommitted changes ('' when no git)."""
    cwd = directory or os.getcwd()
    commit = _git(['rev-parse', 'HEAD'], cwd)
    if not commit:
        return {'git_commit': '', 'git_branch': '', 'git_dirty': ''}
    return {'git_commit': commit, 'git_branch': _git(['rev-parse', '--abbrev-ref', 'HEAD'], cwd),
            # Recordings are data, not sources: a bag being rewritten is no local change.
            'git_dirty': 'true' if _git(['status', '--porcelain', '--untracked-files=no', '--',
                                         '.', ':(exclude)bags'], cwd) else 'false'}


# What a rerun does not depend on: recordings and prose.
NOT_SOURCES = (':(top,exclude)bags', ':(top,exclude)docs', ':(top,exclude)*.md')


def sources_differ(commit: str, other: str, directory: str | None = None) -> bool | None:
    """Whether any source file differs between two commits (recordings and docs aside); None
    when git cannot tell (a commit unknown to this repository, no git)."""
    try:
        out = subprocess.run(['git', 'diff', '--quiet', commit, other, '--', ':(top)',
                              *NOT_SOURCES], cwd=directory or os.getcwd(),
                             capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: False, 1: True}.get(out.returncode)


def workspace_packages(prefix_marker: str = 'rl_') -> dict[str, str]:
    """Version (from package.xml) of each ament package named ``rl_*`` in the ament index."""
    try:
        packages = get_packages_with_prefixes()
    except OSError:      # no AMENT_PREFIX_PATH
        return {}
    out = {}
    for name, prefix in sorted(packages.items()):
        if not name.startswith(prefix_marker):
            continue
        try:
            root = ET.parse(Path(prefix, 'share', name, 'package.xml')).getroot()
            out[name] = (root.findtext('version') or '').strip()
        except (OSError, ET.ParseError):
            out[name] = ''
    return out


def python_packages() -> dict[str, str]:
    found = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata['Name']
        if name:
            found.setdefault(name, dist.version)
    return dict(sorted(found.items(), key=lambda kv: kv[0].lower()))


def run_record(git_dir: str | None, recorder_parameters: dict, argv: list[str]) -> dict:
    record = {
        'started_at_ns': str(time.time_ns()),
        'started_at': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
        'hostname': platform.node(),
        'platform': platform.platform(),
        'python': sys.version.split()[0],
        'command': json.dumps(argv),
        'working_directory': os.getcwd(),
        'recorder_parameters': json.dumps(recorder_parameters, sort_keys=True),
        **git_state(git_dir),
    }
    record.update({key.lower(): os.environ.get(key, '') for key in _ENV_KEYS})
    return record


def packages_record() -> dict:
    return {'workspace': json.dumps(workspace_packages(), sort_keys=True),
            'python': json.dumps(python_packages(), sort_keys=True)}
