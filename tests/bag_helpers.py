"""Helpers for the recording tests: a recorded training run, bags read with third-party readers."""
from __future__ import annotations

import dataclasses
import os
from pathlib import Path

from rclpy.qos import DurabilityPolicy

from rl_bag.launch import Recording
from rl_bag.reader import Bag
from rl_msgs_py import codec, contract
from rl_runtime import run_launch
from rl_runtime.launching import Launch
from rl_runtime.monitor import RunMonitor

# Dependencies of each recorded type in the order rosbag2 appends them (written out by hand
# from the .msg files, independently of rl_runtime.msgdefs).
DEPENDENCIES = {
    'std_msgs/msg/String': (),
    'std_msgs/msg/Float64MultiArray': ('std_msgs/MultiArrayLayout',
                                       'std_msgs/MultiArrayDimension'),
    'std_msgs/msg/Int64MultiArray': ('std_msgs/MultiArrayLayout',
                                     'std_msgs/MultiArrayDimension'),
    'diagnostic_msgs/msg/DiagnosticArray': ('diagnostic_msgs/DiagnosticStatus',
                                            'diagnostic_msgs/KeyValue', 'std_msgs/Header',
                                            'builtin_interfaces/Time'),
    # The live view's map and markers: dependencies depth first, each file's in sorted order
    # of their names as written (``MapMetaData`` before ``std_msgs/Header``).
    'nav_msgs/msg/OccupancyGrid': ('nav_msgs/MapMetaData', 'builtin_interfaces/Time',
                                   'geometry_msgs/Pose', 'geometry_msgs/Point',
                                   'geometry_msgs/Quaternion', 'std_msgs/Header'),
    'visualization_msgs/msg/MarkerArray': (
        'visualization_msgs/Marker', 'builtin_interfaces/Duration', 'geometry_msgs/Point',
        'geometry_msgs/Pose', 'geometry_msgs/Quaternion', 'geometry_msgs/Vector3',
        'sensor_msgs/CompressedImage', 'std_msgs/Header', 'builtin_interfaces/Time',
        'std_msgs/ColorRGBA', 'visualization_msgs/MeshFile', 'visualization_msgs/UVCoordinate'),
    # A managed node's transitions.
    'lifecycle_msgs/msg/TransitionEvent': ('lifecycle_msgs/State', 'lifecycle_msgs/Transition'),
}
# Durability each contract topic is published with.
LATCHED = {name for name, (_, qos) in contract.TOPICS.items()
           if qos.durability == DurabilityPolicy.TRANSIENT_LOCAL}


def share(package: str) -> Path:
    for prefix in os.environ['AMENT_PREFIX_PATH'].split(os.pathsep):
        if Path(prefix, 'share', 'ament_index', 'resource_index', 'packages', package).exists():
            return Path(prefix, 'share', package)
    raise LookupError(package)


def msg_text(name: str) -> str:
    package, _, leaf = name.replace('/msg/', '/').partition('/')
    return (share(package) / 'msg' / f'{leaf}.msg').read_bytes().decode()


def expected_schema(type_name: str) -> str:
    text = msg_text(type_name)
    for dep in DEPENDENCIES[type_name]:
        text += '\n' + '=' * 80 + '\n' + f'MSG: {dep}\n' + msg_text(dep)
    return text


def type_hash(type_name: str) -> str:
    import json
    package, _, leaf = type_name.partition('/msg/')
    hashes = json.loads((share(package) / 'msg' / f'{leaf}.json').read_text())['type_hashes']
    return next(h['hash_string'] for h in hashes if h['type_name'] == type_name)


NS = '/rec'


def run_training(harness, bag, episodes, env_parameters=None, **recorder_params):
    """A seeded training run in NS recorded into ``bag``, started as the launchers start one
    (``rl_runtime.run_launch.start_run``: the episodes start once the recorder has matched
    every writer of the run and recorded both nodes' parameters, so the bag holds the run from
    its first step; ``env_parameters`` change the env's). Returns (recorder, env, agent,
    monitor)."""
    recording = Recording(str(bag.parent), name=bag.name, namespace=NS,
                          ready_dir=str(bag.parent), parameters=recorder_params)
    monitor = harness.monitor(NS)
    env, agent = run_launch.start_run(harness.launch, monitor, run_launch.RunDescription(
        NS, {'seed': 3, **(env_parameters or {})},
        {'seed': 3, 'train_episodes': episodes, 'q_table_every': 50, 'epsilon_decay': 0.99},
        recording=recording))
    recorder = next(p for p in harness.processes if p.name == 'recorder')
    return recorder, env, agent, monitor


def record_training(domain: dict, work: Path, run: run_launch.RunDescription,
                    eval_episodes: int, timeout: float) -> Path:
    """``run`` recorded into ``work``/run by a launch of its own in ``domain`` (rclpy
    initialised), until ``eval_episodes`` evaluation episodes have ended; then every process
    stopped as the launchers stop them (the nodes through their lifecycle, while the monitor
    is there), each with exit code 0. Returns the bag's folder."""
    recording = Recording(str(work), name='run', namespace=run.namespace, ready_dir=str(work))
    with Launch(str(work / 'log'), domain) as launch:
        monitor = RunMonitor(namespace=run.namespace)
        try:
            run_launch.start_run(launch, monitor,
                                 dataclasses.replace(run, recording=recording))
            assert monitor.spin_until(
                lambda: len(monitor.evaluation_episodes()) >= eval_episodes
                or bool(launch.failed()), timeout), f'{len(monitor.episodes)} episodes'
            launch.check_alive()
        finally:
            codes = launch.stop_all()
            monitor.destroy_node()
    assert set(codes.values()) == {0}, codes
    return work / 'run'


def copy_with_metadata(bag_dir, out_dir, change):
    """A copy of a one-file bag whose metadata records go through ``change(name, data)``
    (returns the record's new data): every message, schema and channel as recorded."""
    import shutil

    from rl_bag.mcap_file import McapFile
    from rl_bag.writer import _Copy

    (source_path,) = Path(bag_dir).glob('*.mcap')
    out_dir = Path(out_dir)
    out_dir.mkdir()
    source = McapFile(str(source_path))
    with open(out_dir / source_path.name, 'wb') as stream:
        copy = _Copy(stream, source)
        for message in source.messages():
            copy.write(message)
        for name, data in source.report.metadata_records:
            copy.writer.add_metadata(name, change(name, dict(data)))
        copy.writer.finish()
    shutil.copy(Path(bag_dir) / 'metadata.yaml', out_dir / 'metadata.yaml')
    return out_dir


def terminated_episodes(bag) -> set[tuple[int, int]]:
    """(env, episode) of every episode whose final reward row in the bag says terminated,
    read with the contract's codec alone."""
    ended = set()
    for message in Bag(str(bag)).messages():
        if message.topic.endswith('/reward'):
            batch = codec.decode_reward(bytes(message.data))
            ended |= {(int(e), int(k)) for e, k, t in zip(batch.env_index, batch.episode_id,
                                                          batch.terminated) if t}
    return ended
