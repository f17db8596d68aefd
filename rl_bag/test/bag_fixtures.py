"""Helpers for the pure tests: CDR bytes made by an independent serializer (rosbags)."""
from __future__ import annotations

import json

import numpy as np
from rosbags.typesys import Stores, get_typestore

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
