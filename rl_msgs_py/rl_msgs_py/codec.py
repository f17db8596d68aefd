"""Pure conversions between the contract's batches and standard ``common_interfaces`` messages.

Every batched message is a 2-D ``MultiArray``: ``layout.dim[0]`` is the row axis (label ``env``,
one row per environment), ``layout.dim[1]`` the field axis whose label lists the field names,
comma-separated, so ``ros2 topic echo`` is self-describing. Stream messages (state, reward,
action, regret) carry a header of ``layout.data_offset`` values in front of the rows
(``contract.STREAM_HEADER_FIELDS``, for actions ``contract.ACTION_HEADER_FIELDS``).

Each stream encoder comes in two forms: ``encode_state(batch)`` builds the message object,
``encode_state_raw(batch)`` its serialized CDR bytes (what the nodes publish). Each decoder takes
either form. Decoders validate everything and raise :class:`ContractError` with a reason that
nodes count (``malformed`` or ``out_of_range``); ``max_rows`` refuses an oversized message as
malformed before any per-row work.
"""
from __future__ import annotations

import array
import json
import math
import os
import socket
import struct
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension, String

from rl_core.batches import (ActionBatch, RegretBatch, RewardBatch, StateBatch,  # noqa: F401
                             make_action_batch, make_regret_batch, make_reward_batch,
                             make_state_batch)
from rl_msgs_py import contract, multiarray_cdr, spaces
from rl_msgs_py.errors import ContractError  # noqa: F401  (the contract's one error type)

MALFORMED = contract.MALFORMED
OUT_OF_RANGE = contract.OUT_OF_RANGE
# Header values are whole numbers below this (exact in a float64).
HEADER_LIMIT = 2 ** 53


# --- the 2-D layout, shared by every batched message -----------------------------------------

def _layout_of(rows: int, row_label: str, cols: int, col_label: str):
    return (row_label, col_label), (rows, cols), (rows * cols, cols)


def _message(cls, rows: int, row_label: str, cols: int, col_label: str, data: np.ndarray,
             header=()):
    msg = cls()
    msg.layout.dim = [MultiArrayDimension(label=row_label, size=rows, stride=rows * cols),
                      MultiArrayDimension(label=col_label, size=cols, stride=cols)]
    msg.layout.data_offset = len(header)
    dtype = np.float64 if cls is Float64MultiArray else np.int64
    flat = np.concatenate([np.asarray(header, dtype=dtype),
                           np.ascontiguousarray(data, dtype=dtype).ravel()])
    # rclpy takes an array.array of the right typecode as is; a list is checked item by item.
    msg.data = array.array('d' if dtype is np.float64 else 'q', flat.tobytes())
    return msg


def _raw(rows: int, row_label: str, cols: int, col_label: str, data: np.ndarray, dtype,
         header=()) -> bytes:
    labels, sizes, strides = _layout_of(rows, row_label, cols, col_label)
    head = struct.pack(f'<{len(header)}{"d" if dtype is np.float64 else "q"}', *header)
    return multiarray_cdr.encode(labels, sizes, strides, len(header),
                                 np.asarray(data, dtype=dtype), head)


@lru_cache(maxsize=64)
def _labels(row_label: str, col_label: str) -> multiarray_cdr.Labels:
    return multiarray_cdr.Labels(row_label, col_label)


def _view(msg, dtype, max_values: int | None, labels=None) -> multiarray_cdr.ArrayMessage:
    if isinstance(msg, (bytes, bytearray, memoryview)):
        try:
            if labels is not None:
                return _labels(*labels).decode(msg, dtype, max_values)
            return multiarray_cdr.decode(msg, dtype, max_values)
        except multiarray_cdr.CdrError as exc:
            raise ContractError(MALFORMED, str(exc)) from None
    view = multiarray_cdr.from_message(msg)
    if max_values is not None and view.data.size > max_values:
        raise ContractError(MALFORMED, f'{view.data.size} values, more than the {max_values} '
                                       f'accepted')
    return view


def _matrix(msg, dtype, row_label: str, col_label: str, cols: int | None,
            header_fields: tuple[str, ...] = (), max_rows: int | None = None):
    """Checks a 2-D layout; returns (header values, (rows, cols) data)."""
    h = len(header_fields)
    max_values = None if max_rows is None or cols is None else h + max_rows * cols
    view = _view(msg, dtype, max_values, (row_label, col_label))
    if len(view.labels) != 2:
        raise ContractError(MALFORMED, f'expected 2 layout dimensions, got {len(view.labels)}')
    if view.labels != (row_label, col_label):
        raise ContractError(
            MALFORMED, f'layout labels {view.labels[0]!r}, {view.labels[1]!r}; '
                       f'expected {row_label!r}, {col_label!r}')
    rows, n_cols = view.sizes
    if cols is not None and n_cols != cols:
        raise ContractError(MALFORMED, f'{n_cols} columns for {cols} fields')
    if max_rows is not None and rows > max_rows:
        raise ContractError(MALFORMED, f'{rows} rows, more than the {max_rows} accepted')
    if view.data_offset != h or view.strides != (rows * n_cols, n_cols):
        raise ContractError(MALFORMED, f'layout is not dense row-major after a {h}-value '
                                       f'header (data_offset {h})')
    if view.data.size != h + rows * n_cols:
        raise ContractError(MALFORMED, f'{view.data.size} values for a {h}-value header and '
                                       f'a {rows}x{n_cols} layout')
    header = view.data[:h].tolist()
    if not all(0 <= v < HEADER_LIMIT and v == int(v) for v in header):   # NaN fails v >= 0
        raise ContractError(MALFORMED, f'header {", ".join(header_fields)} must be whole '
                                       f'numbers in [0, 2^53)')
    return [int(v) for v in header], view.data[h:].reshape(rows, n_cols)


def _columns(m: np.ndarray) -> np.ndarray:
    """The (rows, fields) matrix as (fields, rows), each field contiguous: one copy out of the
    message, after which every check and every consumer reads whole columns (strided ones
    made the servers a third slower per batch)."""
    return np.ascontiguousarray(m.T)


def _ids(cols: np.ndarray) -> np.ndarray:
    """The id columns (env_index, episode_id, step_id) of ``cols`` as a (3, rows) int64 array,
    checked in one pass."""
    ids = cols[:3]
    if cols.shape[1] == 1:   # one row: plain Python beats numpy's per-call cost
        values = ids[:, 0].tolist()
        if not all(math.isfinite(v) and v == int(v) for v in values):
            raise ContractError(MALFORMED, 'env_index, episode_id and step_id must be whole '
                                           'numbers')
        for name, v in zip(contract.HEADER_FIELDS, values):
            if v < 0:
                raise ContractError(OUT_OF_RANGE, f'{name} must be non-negative')
        return np.array(values, dtype=np.int64).reshape(3, 1)
    if cols.dtype != np.int64:
        # NaN, infinities, fractions and values beyond int64 do not survive the round trip
        # (one cast and one comparison: half the cost of testing each property).
        with np.errstate(invalid='ignore'):
            whole = ids.astype(np.int64)
        if not (whole == ids).all():
            raise ContractError(MALFORMED, 'env_index, episode_id and step_id must be whole '
                                           'numbers')
        ids = whole
    if ids.min() < 0:
        name = contract.HEADER_FIELDS[int(np.flatnonzero((ids < 0).any(axis=1))[0])]
        raise ContractError(OUT_OF_RANGE, f'{name} must be non-negative')
    return ids


def _label(fields) -> str:
    return ','.join(fields)


# --- state ----------------------------------------------------------------------------------

def _state_matrix(batch: StateBatch) -> np.ndarray:
    n, size = batch.observation.shape
    m = np.empty((n, 3 + size))
    m[:, 0], m[:, 1], m[:, 2], m[:, 3:] = (batch.env_index, batch.episode_id, batch.step_id,
                                           batch.observation)
    return m


def encode_state(batch: StateBatch) -> Float64MultiArray:
    m = _state_matrix(batch)
    return _message(Float64MultiArray, m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                    _label(contract.state_fields(m.shape[1] - 3)), m, (batch.run_id, batch.batch))


def _general_decode_state(msg, observation_size: int = 1,
                          max_rows: int | None = None) -> StateBatch:
    fields = contract.state_fields(observation_size)
    (run_id, batch), m = _matrix(msg, np.float64, contract.ROW_AXIS_ENV, _label(fields),
                                 len(fields), contract.STREAM_HEADER_FIELDS, max_rows)
    cols = _columns(m)
    ids = _ids(cols)
    if not np.isfinite(cols[3:]).all():
        raise ContractError(MALFORMED, 'observation must be finite')
    return StateBatch(ids[0], ids[1], ids[2], np.ascontiguousarray(cols[3:].T), run_id, batch)


# --- reward ---------------------------------------------------------------------------------

def _reward_matrix(batch: RewardBatch) -> np.ndarray:
    n = batch.env_index.shape[0]
    m = np.empty((n, len(contract.REWARD_FIELDS)))
    m[:, 0], m[:, 1], m[:, 2] = batch.env_index, batch.episode_id, batch.step_id
    m[:, 3], m[:, 4], m[:, 5] = batch.reward, batch.terminated, batch.truncated
    return m


def encode_reward(batch: RewardBatch) -> Float64MultiArray:
    m = _reward_matrix(batch)
    return _message(Float64MultiArray, m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                    _label(contract.REWARD_FIELDS), m, (batch.run_id, batch.batch))


def _general_decode_reward(msg, max_rows: int | None = None) -> RewardBatch:
    (run_id, batch), m = _matrix(msg, np.float64, contract.ROW_AXIS_ENV,
                                 _label(contract.REWARD_FIELDS), len(contract.REWARD_FIELDS),
                                 contract.STREAM_HEADER_FIELDS, max_rows)
    cols = _columns(m)
    ids = _ids(cols)
    if not np.isfinite(cols[3]).all():
        raise ContractError(MALFORMED, 'reward must be finite')
    flags = cols[4:6]
    if not ((flags == 0.0) | (flags == 1.0)).all():
        raise ContractError(MALFORMED, 'terminated and truncated must be 0 or 1')
    return RewardBatch(ids[0], ids[1], ids[2], cols[3], flags[0] == 1.0, flags[1] == 1.0,
                       run_id, batch)


# --- action ---------------------------------------------------------------------------------

def _action_matrix(batch: ActionBatch, dtype=np.int64) -> np.ndarray:
    """The rows of ``batch``: its action a (n,) array (one column) or (n, k) (k columns)."""
    n = batch.env_index.shape[0]
    action = np.asarray(batch.action)
    action = action.reshape(n, action.shape[1] if action.ndim == 2 else 1)
    m = np.empty((n, 3 + action.shape[1]), dtype=dtype)
    m[:, 0], m[:, 1], m[:, 2], m[:, 3:] = (batch.env_index, batch.episode_id, batch.step_id,
                                           action)
    return m


def _action_header(batch: ActionBatch) -> tuple[int, int, int]:
    return batch.run_id, batch.batch, batch.agent_id


def encode_action(batch: ActionBatch) -> Int64MultiArray:
    m = _action_matrix(batch)
    return _message(Int64MultiArray, m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                    _label(contract.action_fields(m.shape[1] - 3)), m, _action_header(batch))


def _general_decode_action(msg, max_rows: int | None = None, action_size: int = 1,
                           dtype=np.int64) -> ActionBatch:
    fields = contract.action_fields(action_size)
    (run_id, batch, agent_id), m = _matrix(
        msg, dtype, contract.ROW_AXIS_ENV, _label(fields), len(fields),
        contract.ACTION_HEADER_FIELDS, max_rows)
    cols = _columns(m)
    ids = _ids(cols)
    if dtype is np.float64 and not np.isfinite(cols[3:]).all():
        raise ContractError(MALFORMED, 'action must be finite')
    action = cols[3] if action_size == 1 else np.ascontiguousarray(cols[3:].T)
    return ActionBatch(ids[0], ids[1], ids[2], action, run_id, batch, agent_id)


# --- continuous action (contract v3): the rows of `action` as float64 -----------------------

def encode_continuous_action(batch: ActionBatch) -> Float64MultiArray:
    m = _action_matrix(batch, np.float64)
    return _message(Float64MultiArray, m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                    _label(contract.action_fields(m.shape[1] - 3)), m, _action_header(batch))


def encode_continuous_action_raw(batch: ActionBatch) -> bytes:
    m = _action_matrix(batch, np.float64)
    return _raw(m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                _label(contract.action_fields(m.shape[1] - 3)), m, np.float64,
                _action_header(batch))


def decode_continuous_action(msg, max_rows: int | None = None,
                             action_size: int = 1) -> ActionBatch:
    """Rows of `continuous_action`: the action (n,) float64 for one column, else (n, k)."""
    return _general_decode_action(msg, max_rows, action_size, np.float64)


# --- sizes ----------------------------------------------------------------------------------

def stream_message_sizes(topic: str, max_rows: int, size: int = 1) -> tuple[int, int, int]:
    """(serialized bytes of a ``state`` (``size`` observation values), ``reward``, ``action``
    or ``continuous_action`` (``size`` action values) message without rows, bytes per row,
    bytes with ``max_rows`` rows): the layout's labels are fixed, so a message's size says how
    many rows it has, and none of at most ``max_rows`` rows is longer than the last."""
    empty, per_row = _row_sizes(topic, size)
    return empty, per_row, empty + max_rows * per_row


@lru_cache(maxsize=None)
def _row_sizes(topic: str, width: int = 1) -> tuple[int, int]:
    def size(rows: int) -> int:
        ids = np.zeros(rows, dtype=np.int64)
        values = np.zeros((rows, width)) if width > 1 else 0
        if topic == contract.TOPIC_STATE:
            return len(encode_state_raw(make_state_batch(ids, 0, 0, np.zeros((rows, width)))))
        if topic == contract.TOPIC_REWARD:
            return len(encode_reward_raw(make_reward_batch(ids, 0, 0, 0.0, False, False)))
        if topic == contract.TOPIC_ACTION:
            return len(encode_action_raw(make_action_batch(ids, 0, 0, values)))
        if topic == contract.TOPIC_CONTINUOUS_ACTION:
            return len(encode_continuous_action_raw(make_action_batch(ids, 0, 0, values)))
        raise ValueError(f'{topic} is not a stream topic')
    # Three rows and more: one and two rows have struct fast paths of the same bytes.
    empty, per_row = size(0), size(4) - size(3)
    assert size(3) == empty + 3 * per_row and size(1) == empty + per_row
    return empty, per_row


# --- per-step env info (a bandit's regret) ----------------------------------------------------

def encode_step_info(fields: tuple[str, ...], rows, run_id: int = 0,
                     batch: int = 0) -> Float64MultiArray:
    """Rows of ``fields`` (the ids, then the values of ``info`` keys) as one batch; the env
    node's generic publisher for the topics of ``contract.STEP_INFO_FIELDS``."""
    m = np.asarray(rows, dtype=np.float64).reshape(-1, len(fields))
    return _message(Float64MultiArray, m.shape[0], contract.ROW_AXIS_ENV, len(fields),
                    _label(fields), m, (run_id, batch))


def encode_step_info_raw(fields: tuple[str, ...], rows: np.ndarray, run_id: int = 0,
                         batch: int = 0) -> bytes:
    m = np.asarray(rows, dtype=np.float64).reshape(-1, len(fields))
    return _raw(m.shape[0], contract.ROW_AXIS_ENV, len(fields), _label(fields), m, np.float64,
                (run_id, batch))


def encode_regret(batch: RegretBatch) -> Float64MultiArray:
    return encode_step_info(contract.REGRET_FIELDS, np.stack(
        [batch.env_index, batch.episode_id, batch.step_id, batch.expected_regret,
         batch.cumulative_regret, batch.optimal], axis=1).astype(np.float64),
        batch.run_id, batch.batch)


def decode_regret(msg) -> RegretBatch:
    (run_id, batch), m = _matrix(msg, np.float64, contract.ROW_AXIS_ENV,
                                 _label(contract.REGRET_FIELDS), len(contract.REGRET_FIELDS),
                                 contract.STREAM_HEADER_FIELDS)
    cols = _columns(m)
    ids = _ids(cols)
    regret = cols[3:5]
    if not np.isfinite(regret).all():
        raise ContractError(MALFORMED, 'regret must be finite')
    if (regret < 0.0).any():
        raise ContractError(OUT_OF_RANGE, 'regret is never negative')
    optimal = cols[5]
    if not ((optimal == 0.0) | (optimal == 1.0)).all():
        raise ContractError(MALFORMED, 'optimal must be 0 or 1')
    return RegretBatch(ids[0], ids[1], ids[2], regret[0], regret[1], optimal == 1.0,
                       run_id, batch)


# --- the arms' true values (bandits, for observers) -----------------------------------------

def encode_arm_values(theta: np.ndarray) -> Float64MultiArray:
    """theta, one row per env (env x arm)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    return _message(Float64MultiArray, theta.shape[0], contract.ROW_AXIS_ENV, theta.shape[1],
                    contract.ARM_AXIS, theta)


def decode_arm_values(msg) -> np.ndarray:
    _, theta = _matrix(msg, np.float64, contract.ROW_AXIS_ENV, contract.ARM_AXIS, None)
    if not np.isfinite(theta).all():
        raise ContractError(MALFORMED, 'arm values must be finite')
    return theta.astype(np.float64)


# --- tables and statistics --------------------------------------------------------------------

def encode_q_table(q: np.ndarray, row_axis: str = contract.STATE_AXIS) -> Float64MultiArray:
    """States x actions; a per-run learner (bandit runs, one per env) sends env x action."""
    q = np.asarray(q, dtype=np.float64)
    return _message(Float64MultiArray, q.shape[0], row_axis, q.shape[1], contract.ACTION_AXIS, q)


def decode_q_table(msg) -> np.ndarray:
    view = _view(msg, np.float64, None)
    row_axis = view.labels[0] if view.labels[:1] == (contract.ROW_AXIS_ENV,) \
        else contract.STATE_AXIS
    return _matrix(msg, np.float64, row_axis, contract.ACTION_AXIS, None)[1].astype(np.float64)


def encode_action_counts(counts: np.ndarray,
                         row_axis: str = contract.STATE_AXIS) -> Int64MultiArray:
    """How often each action was taken (learned from) in each state: the Q-table's shape."""
    counts = np.asarray(counts, dtype=np.int64)
    return _message(Int64MultiArray, counts.shape[0], row_axis, counts.shape[1],
                    contract.ACTION_AXIS, counts)


def decode_action_counts(msg) -> np.ndarray:
    view = _view(msg, np.int64, None)
    row_axis = view.labels[0] if view.labels[:1] == (contract.ROW_AXIS_ENV,) \
        else contract.STATE_AXIS
    _, counts = _matrix(msg, np.int64, row_axis, contract.ACTION_AXIS, None)
    if (counts < 0).any():
        raise ContractError(OUT_OF_RANGE, 'action counts are never negative')
    return counts.astype(np.int64)


def encode_episode_stats(rows) -> Float64MultiArray:
    """``rows``: an iterable of dicts keyed by ``contract.EPISODE_STATS_FIELDS``, or a
    (n, fields) array in that column order."""
    if isinstance(rows, np.ndarray):
        m = rows.astype(np.float64).reshape(-1, len(contract.EPISODE_STATS_FIELDS))
    else:
        m = np.array([[float(r[f]) for f in contract.EPISODE_STATS_FIELDS] for r in rows],
                     dtype=np.float64).reshape(-1, len(contract.EPISODE_STATS_FIELDS))
    return _message(Float64MultiArray, m.shape[0], contract.ROW_AXIS_EPISODE, m.shape[1],
                    _label(contract.EPISODE_STATS_FIELDS), m)


def encode_episode_stats_raw(rows: np.ndarray) -> bytes:
    """:func:`encode_episode_stats` of a (n, fields) array, as serialized bytes."""
    m = np.asarray(rows, dtype=np.float64).reshape(-1, len(contract.EPISODE_STATS_FIELDS))
    return _raw(m.shape[0], contract.ROW_AXIS_EPISODE, m.shape[1],
                _label(contract.EPISODE_STATS_FIELDS), m, np.float64)


# The episode statistics' fields that are counts (whole numbers).
STATS_COUNTS = ('env_index', 'episode_id', 'length')


def decode_episode_stats(msg) -> list[dict]:
    _, m = _matrix(msg, np.float64, contract.ROW_AXIS_EPISODE,
                   _label(contract.EPISODE_STATS_FIELDS), len(contract.EPISODE_STATS_FIELDS))
    counts = m[:, [contract.EPISODE_STATS_FIELDS.index(k) for k in STATS_COUNTS]]
    if not (np.isfinite(counts).all() and (counts == np.trunc(counts)).all()
            and (np.abs(counts) < HEADER_LIMIT).all()):
        raise ContractError(MALFORMED, f'{", ".join(STATS_COUNTS)} must be whole numbers')
    rows = []
    for r in m:
        row = dict(zip(contract.EPISODE_STATS_FIELDS, r.tolist()))
        for key in STATS_COUNTS:
            row[key] = int(row[key])
        row['evaluation'] = bool(row['evaluation'])
        rows.append(row)
    return rows


# --- description ------------------------------------------------------------------------------

def encode_description(description: dict) -> String:
    body = dict(description, contract_version=run_version(description))
    return String(data=json.dumps(body, sort_keys=True))


@dataclass(frozen=True)
class DescriptionLimits:
    """The most a description or a model may declare (contract.MAX_* by default): what a
    reader builds from one (rows, Q-tables, a model's dense cube) is bounded by these, and
    checked before anything is allocated."""
    num_envs: int = contract.MAX_NUM_ENVS
    states: int = contract.MAX_STATES
    actions: int = contract.MAX_ACTIONS
    table_entries: int = contract.MAX_TABLE_ENTRIES


DEFAULT_LIMITS = DescriptionLimits()
# What an agent follows a run by: a description without one of these is refused.
RUN_KEYS = ('run_id', 'node', 'num_envs', 'observation_space', 'action_space')
MAP_CELLS = frozenset('SFHG')


def _is_int(value) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


def _count(body: dict, key: str, low: int, high: int) -> int | None:
    """body[key] (None when absent): a whole number in [low, high]."""
    value = body.get(key)
    if value is None:
        return None
    if not _is_int(value):
        raise ContractError(MALFORMED, f'description {key} {value!r:.40} is not a whole number')
    if not low <= value <= high:
        raise ContractError(OUT_OF_RANGE, f'description {key} {value} outside [{low}, {high}]')
    return value


def _text(value, what: str) -> str:
    if not isinstance(value, str) or len(value) > contract.MAX_NAME:
        raise ContractError(MALFORMED, f'description {what} must be a string of at most '
                                       f'{contract.MAX_NAME} characters')
    return value


def _space(body: dict, key: str, high: int, max_size: int) -> int | None:
    """The size ``n`` of a Discrete space (None: another type, or absent); any space is
    checked whole (spaces.check: types, bounds, at most ``max_size`` columns)."""
    space = body.get(key)
    if space is None:
        return None
    if not isinstance(space, dict):
        raise ContractError(MALFORMED, f'description {key} must be an object')
    try:
        size = spaces.check(space, max_size, high)
    except ContractError as exc:
        raise ContractError(exc.reason, f'description {key}: {exc.detail}') from None
    if key == 'observation_space' and body.get('observation_size', size) != size:
        raise ContractError(MALFORMED, f'description observation_size '
                                       f'{body.get("observation_size")} for a space of {size} '
                                       f'columns')
    return space['n'] if space['type'] == 'Discrete' else None


def check_description(body: dict, limits: DescriptionLimits = DEFAULT_LIMITS,
                      run: bool = False) -> dict:
    """``body`` if every field the contract gives a meaning has its type and lies within
    ``limits`` (ContractError otherwise); ``run``: the keys of RUN_KEYS must be there too."""
    missing = [k for k in RUN_KEYS if run and body.get(k) is None]
    if missing:
        raise ContractError(MALFORMED, f'description without {", ".join(missing)}')
    _count(body, 'run_id', 0, 2 ** contract.RUN_ID_BITS - 1)
    _count(body, 'seed', -HEADER_LIMIT, HEADER_LIMIT)
    for key in ('node', 'env_id', 'autoreset'):
        if body.get(key) is not None:
            _text(body[key], key)
    num_envs = _count(body, 'num_envs', 1, limits.num_envs)
    _count(body, 'max_rows', 1, limits.num_envs)
    _count(body, 'lanes', 1, num_envs or limits.num_envs)
    _count(body, 'observation_size', 1, limits.states)
    n_states = _space(body, 'observation_space', limits.states, limits.states)
    n_actions = _space(body, 'action_space', limits.actions, limits.actions)
    if n_actions is not None and max(n_states or 1, num_envs or 1) * n_actions \
            > limits.table_entries:
        raise ContractError(OUT_OF_RANGE, f'a table of {max(n_states or 1, num_envs or 1)} '
                                          f'rows x {n_actions} actions exceeds '
                                          f'{limits.table_entries} entries')
    for key in ('parameters', 'node_parameters', 'fields', 'header'):
        if body.get(key) is not None and not isinstance(body[key], dict):
            raise ContractError(MALFORMED, f'description {key} must be an object')
    _count(body.get('parameters') or {}, 'max_episode_steps', 1, HEADER_LIMIT)
    if body.get('model') is not None and not isinstance(body['model'], bool):
        raise ContractError(MALFORMED, 'description model must be true or false')
    grid = body.get('map')
    if grid is not None:
        if not isinstance(grid, list) or not grid or not all(
                isinstance(row, str) and row and len(row) == len(grid[0]) for row in grid) \
                or len(grid) * len(grid[0]) > limits.states \
                or not MAP_CELLS.issuperset(''.join(grid)):
            raise ContractError(MALFORMED, 'description map must be equal, non-empty rows of '
                                           'S, F, H, G')
        if n_states is not None and n_states % (len(grid) * len(grid[0])):
            raise ContractError(MALFORMED, f'description map of {len(grid)}x{len(grid[0])} '
                                           f'cells for {n_states} states (not a whole '
                                           f'number of states per cell)')
    names = body.get('action_names')
    if names is not None:
        if not isinstance(names, list) or len(names) > limits.actions \
                or (n_actions is not None and names and len(names) != n_actions):
            raise ContractError(MALFORMED, 'description action_names must name each action')
        for name in names:
            _text(name, 'action name')
    bounds = body.get('reward_range')
    if bounds is not None and not (
            isinstance(bounds, list) and len(bounds) == 2 and all(
                b is None or (isinstance(b, (int, float)) and not isinstance(b, bool)
                              and math.isfinite(b)) for b in bounds)
            and (None in bounds or bounds[0] <= bounds[1])):
        raise ContractError(MALFORMED, 'description reward_range must be [low, high] '
                                       '(each a finite number or null)')
    return body


def run_version(description: dict) -> int:
    """The contract version that describes a run: 2 when every message it sends is a v2
    message (both spaces Discrete, no `model`: a bandit), so a v2 agent may follow it, else 3
    (a model message names its run, contract v3)."""
    spaces = (description.get('observation_space') or {}, description.get('action_space') or {})
    v2 = all(s.get('type') == 'Discrete' for s in spaces) and not description.get('model')
    return 2 if v2 else contract.CONTRACT_VERSION


def named_columns(description: dict) -> dict[str, tuple[str, ...]]:
    """Column label of the run's `state` and action rows -> the same columns named after the
    spaces (the description's observation_fields / action_fields): what a reader prints."""
    out = {}
    for fields, names in ((contract.state_fields, description.get('observation_fields')),
                          (contract.action_fields, description.get('action_fields'))):
        if isinstance(names, list) and names and all(isinstance(n, str) for n in names):
            out[_label(fields(len(names)))] = contract.HEADER_FIELDS + tuple(names)
    return out


def decode_description(msg: String, limits: DescriptionLimits = DEFAULT_LIMITS,
                       run: bool = False) -> dict:
    """The description in ``msg``, checked (:func:`check_description`); raises ContractError
    on anything else, whatever the bytes are."""
    if len(msg.data) > contract.MAX_DESCRIPTION_BYTES:
        raise ContractError(MALFORMED, f'description longer than '
                                       f'{contract.MAX_DESCRIPTION_BYTES} characters')
    try:
        body = json.loads(msg.data)
    except (ValueError, RecursionError) as exc:   # not JSON, too deep, a too long number
        raise ContractError(MALFORMED, f'description is not JSON: {exc}') from None
    if not isinstance(body, dict):
        raise ContractError(MALFORMED, 'description must be a JSON object')
    if body.get('contract_version') not in contract.READABLE_VERSIONS:
        raise ContractError(
            MALFORMED, f'contract_version {body.get("contract_version")!r:.40}, this side '
                       f'reads {contract.READABLE_VERSIONS_TEXT}')
    return check_description(body, limits, run)


# --- diagnostics ------------------------------------------------------------------------------

def process_hardware_id() -> str:
    """``<host>/<pid>``: the process that serves a node, which tells apart two nodes of one
    name (a node name is not unique in a ROS graph)."""
    return f'{socket.gethostname()}/{os.getpid()}'


def encode_diagnostics(name: str, counters: dict[str, int], message: str = '', stamp=None,
                       level=None) -> DiagnosticArray:
    """Counters (cumulative since the node started) as one ``DiagnosticStatus`` of this
    process (``hardware_id``: ``process_hardware_id()``): WARN once anything was rejected or
    lost (``rejected_*``, ``lost*``), or when ``level`` says so, with ``message`` or a
    summary."""
    rejected = sum(v for k, v in counters.items() if k.startswith('rejected_'))
    lost = sum(v for k, v in counters.items() if k.startswith('lost'))
    trouble = ', '.join(part for part in (f'{rejected} messages rejected' if rejected else '',
                                          f'{lost} lost' if lost else '') if part)
    status = DiagnosticStatus(
        level=level if level is not None else (
            DiagnosticStatus.WARN if trouble else DiagnosticStatus.OK),
        name=name, hardware_id=process_hardware_id(), message=message or trouble or 'ok',
        values=[KeyValue(key=k, value=str(v)) for k, v in sorted(counters.items())])
    out = DiagnosticArray(status=[status])
    if stamp is not None:
        out.header.stamp = stamp
    return out


def decode_diagnostics(msg: DiagnosticArray) -> dict[str, dict[str, int | float | str]]:
    """``{status name: {key: value}}``: counters as ints, the stopping rule's values as
    floats, anything else as the text it is."""
    out = {}
    for status in msg.status:
        values = {}
        for kv in status.values:
            for parse in (int, float, str):
                try:
                    values[kv.key] = parse(kv.value)
                    break
                except ValueError:
                    continue
        out[status.name] = values
    return out


# --- one-row messages: struct instead of numpy ----------------------------------------------
# One env stepped at a time is a robot-in-the-loop user's speed; there, numpy's per-call cost
# would be most of a step. These read and write exactly the bytes of the general paths above
# (tests hold them equal), and anything off the expected layout takes the general path.

class _OneRow:
    """A stream message kind with ``rows`` rows (1, or 2 for a state with an episode end)."""

    def __init__(self, fields: tuple[str, ...], header_fields: tuple[str, ...], rows: int,
                 integer: bool):
        code = 'q' if integer else 'd'
        self.values = struct.Struct(f'<{len(header_fields) + rows * len(fields)}{code}')
        self.rows, self.cols, self.h = rows, len(fields), len(header_fields)
        labels = (contract.ROW_AXIS_ENV, _label(fields))
        self.prefix = multiarray_cdr.encode(
            labels, (rows, self.cols), (rows * self.cols, self.cols), self.h,
            np.zeros(0, dtype=np.int64 if integer else np.float64),
            b'\x00' * (8 * (self.h + rows * self.cols)))[:-8 * (self.h + rows * self.cols)]
        self.size = len(self.prefix) + self.values.size

    def pack(self, *values) -> bytes:
        return self.prefix + self.values.pack(*values)

    def unpack(self, data: bytes):
        """The values, or None when ``data`` is not exactly this layout."""
        if len(data) != self.size or data[:len(self.prefix)] != self.prefix:
            return None
        return self.values.unpack_from(data, len(self.prefix))


_STATE_1 = _OneRow(contract.state_fields(1), contract.STREAM_HEADER_FIELDS, 1, False)
_STATE_2 = _OneRow(contract.state_fields(1), contract.STREAM_HEADER_FIELDS, 2, False)
_REWARD_1 = _OneRow(contract.REWARD_FIELDS, contract.STREAM_HEADER_FIELDS, 1, False)
_ACTION_1 = _OneRow(contract.ACTION_FIELDS, contract.ACTION_HEADER_FIELDS, 1, True)


def _whole(values) -> bool:
    return all(math.isfinite(v) and v == int(v) and v >= 0 for v in values)


def _general_encode_state_raw(batch: StateBatch) -> bytes:
    m = _state_matrix(batch)
    return _raw(m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                _label(contract.state_fields(m.shape[1] - 3)), m, np.float64,
                (batch.run_id, batch.batch))


def encode_state_raw(batch: StateBatch) -> bytes:
    n = batch.env_index.shape[0]
    if batch.observation.shape[1:] == (1,) and n in (1, 2):
        one = _STATE_1 if n == 1 else _STATE_2
        values = [batch.run_id, batch.batch]
        for r in range(n):
            values += [int(batch.env_index[r]), int(batch.episode_id[r]),
                       int(batch.step_id[r]), float(batch.observation[r, 0])]
        return one.pack(*values)
    return _general_encode_state_raw(batch)



def decode_state(msg, observation_size: int = 1, max_rows: int | None = None) -> StateBatch:
    if observation_size == 1 and isinstance(msg, bytes) and (max_rows is None or max_rows >= 1):
        for one in (_STATE_1, _STATE_2):
            values = one.unpack(msg) if one.rows <= (max_rows or 2) else None
            if values is None:
                continue
            rows = [values[2 + 4 * r: 6 + 4 * r] for r in range(one.rows)]
            if not _whole(values[:2]) or values[0] >= HEADER_LIMIT or values[1] >= HEADER_LIMIT:
                break   # the general path words the rejection
            if not all(_whole(row[:3]) and math.isfinite(row[3]) for row in rows):
                break
            return StateBatch(np.array([int(row[0]) for row in rows]),
                              np.array([int(row[1]) for row in rows]),
                              np.array([int(row[2]) for row in rows]),
                              np.array([[row[3]] for row in rows]),
                              int(values[0]), int(values[1]))
    return _general_decode_state(msg, observation_size, max_rows)


def _general_encode_reward_raw(batch: RewardBatch) -> bytes:
    m = _reward_matrix(batch)
    return _raw(m.shape[0], contract.ROW_AXIS_ENV, m.shape[1], _label(contract.REWARD_FIELDS),
                m, np.float64, (batch.run_id, batch.batch))


def encode_reward_raw(batch: RewardBatch) -> bytes:
    if batch.env_index.shape[0] == 1:
        return _REWARD_1.pack(batch.run_id, batch.batch, int(batch.env_index[0]),
                              int(batch.episode_id[0]), int(batch.step_id[0]),
                              float(batch.reward[0]), float(batch.terminated[0]),
                              float(batch.truncated[0]))
    return _general_encode_reward_raw(batch)



def decode_reward(msg, max_rows: int | None = None) -> RewardBatch:
    values = _REWARD_1.unpack(msg) if isinstance(msg, bytes) else None
    if values is not None and _whole(values[:5]) and max(values[:2]) < HEADER_LIMIT \
            and math.isfinite(values[5]) and values[6] in (0.0, 1.0) \
            and values[7] in (0.0, 1.0):
        return RewardBatch(np.array([int(values[2])]), np.array([int(values[3])]),
                           np.array([int(values[4])]), np.array([values[5]]),
                           np.array([values[6] == 1.0]), np.array([values[7] == 1.0]),
                           int(values[0]), int(values[1]))
    return _general_decode_reward(msg, max_rows)


def _general_encode_action_raw(batch: ActionBatch) -> bytes:
    m = _action_matrix(batch)
    return _raw(m.shape[0], contract.ROW_AXIS_ENV, m.shape[1],
                _label(contract.action_fields(m.shape[1] - 3)), m, np.int64,
                _action_header(batch))


def encode_action_raw(batch: ActionBatch) -> bytes:
    if batch.env_index.shape[0] == 1 and batch.action.ndim == 1:
        return _ACTION_1.pack(batch.run_id, batch.batch, batch.agent_id,
                              int(batch.env_index[0]), int(batch.episode_id[0]),
                              int(batch.step_id[0]), int(batch.action[0]))
    return _general_encode_action_raw(batch)



def decode_action(msg, max_rows: int | None = None, action_size: int = 1) -> ActionBatch:
    """Rows of `action`: the action (n,) int64 for one column, else (n, action_size)."""
    if action_size != 1:
        return _general_decode_action(msg, max_rows, action_size)
    values = _ACTION_1.unpack(msg) if isinstance(msg, bytes) else None
    if values is not None and min(values[:6]) >= 0 and max(values[:3]) < HEADER_LIMIT:
        return ActionBatch(np.array([values[3]]), np.array([values[4]]),
                           np.array([values[5]]), np.array([values[6]]),
                           values[0], values[1], values[2])
    return _general_decode_action(msg, max_rows)
