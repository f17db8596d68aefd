"""Helpers for the pure tests: CDR bytes made by an independent serializer (rosbags), and small
bags written by rl_bag's own writer."""
from __future__ import annotations

import json

import numpy as np
from rosbags.typesys import Stores, get_typestore

from rl_bag.metadata import TopicInfo
from rl_bag.msgdefs import DefinitionSource
from rl_bag.qos import Qos
from rl_bag.writer import BagWriter

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def _msg(type_name: str, **fields):
    return TYPESTORE.types[type_name](**fields)


def float64_multi_array(rows: list[list[float]], row_label: str, col_label: str) -> bytes:
    Dim = TYPESTORE.types['std_msgs/msg/MultiArrayDimension']
    data = np.asarray(rows, dtype=np.float64)
    n, m = data.shape
    layout = _msg('std_msgs/msg/MultiArrayLayout',
                  dim=[Dim(label=row_label, size=n, stride=n * m),
                       Dim(label=col_label, size=m, stride=m)], data_offset=0)
    msg = _msg('std_msgs/msg/Float64MultiArray', layout=layout, data=data.ravel())
    return bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/Float64MultiArray'))


def string(text: str) -> bytes:
    return bytes(TYPESTORE.serialize_cdr(_msg('std_msgs/msg/String', data=text),
                                         'std_msgs/msg/String'))


STATS_FIELDS = 'env_index,episode_id,return,length,success_rate,evaluation,epsilon'


def episode_stats(rows: list[dict]) -> bytes:
    names = STATS_FIELDS.split(',')
    return float64_multi_array([[float(r[k]) for k in names] for r in rows], 'episode',
                               STATS_FIELDS)


def description(rows=('SFFF', 'FHFH', 'FFFH', 'HFFG')) -> bytes:
    return string(json.dumps({'env_id': 'FrozenLake-v1', 'map': list(rows),
                              'action_names': ['LEFT', 'DOWN', 'RIGHT', 'UP'],
                              'contract_version': 1}))


# --- small bags ---------------------------------------------------------------------------------

SOURCE = DefinitionSource()
STREAM = Qos(history='unknown', depth=0, liveliness='automatic')
LATCHED = Qos(history='unknown', depth=0, durability='transient_local', liveliness='automatic')
T0 = 1_700_000_000_000_000_000


def topics():
    return [TopicInfo('/run/state', 'std_msgs/msg/Float64MultiArray', 'cdr', [STREAM],
                      SOURCE.type_hash('std_msgs/msg/Float64MultiArray')),
            TopicInfo('/run/description', 'std_msgs/msg/String', 'cdr', [LATCHED],
                      SOURCE.type_hash('std_msgs/msg/String'))]


def write_bag(path, n=200, options=None, close=True, flush_every=50):
    writer = BagWriter(str(path), options)
    for topic in topics():
        writer.add_topic(topic, SOURCE.get(topic.type))
    writer.add_metadata('rl_bag.run', {'git_commit': 'abc', 'seed': 3})
    writer.write('/run/description', string('{"map": ["SF", "FG"]}'), T0, T0 - 10, 1)
    sent = []
    for i in range(n):
        data = float64_multi_array([[0, i, 0, i % 4]], 'env',
                                   'env_index,episode_id,step_id,observation')
        writer.write('/run/state', data, T0 + (i + 1) * 1_000_000, T0 + i * 1_000_000, i + 1)
        sent.append(data)
        if (i + 1) % flush_every == 0:
            writer.flush()
    if close:
        writer.close()
    return writer, sent
