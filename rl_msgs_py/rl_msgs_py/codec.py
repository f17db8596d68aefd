"""Pure conversions between the contract's batches and standard ``common_interfaces`` messages.

Every batched message is a 2-D ``MultiArray``: ``layout.dim[0]`` is the row axis (label ``env``,
one row per environment), ``layout.dim[1]`` the field axis whose label lists the field names,
comma-separated, so ``ros2 topic echo`` is self-describing. Decoders validate everything and raise
:class:`ContractError` with a reason that nodes count (``malformed`` or ``out_of_range``).
"""
from __future__ import annotations

import array
import json
from dataclasses import dataclass

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension, String

from rl_msgs_py import contract

MALFORMED = 'malformed'
OUT_OF_RANGE = 'out_of_range'


class ContractError(ValueError):
    """A message that does not follow the contract; ``reason`` is a counter name."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f'{reason}: {detail}')
        self.reason = reason
        self.detail = detail


@dataclass(frozen=True)
class StateBatch:
    env_index: np.ndarray     # (n,) int64
    episode_id: np.ndarray    # (n,) int64
    step_id: np.ndarray       # (n,) int64
    observation: np.ndarray   # (n, observation_size) float64


@dataclass(frozen=True)
class RewardBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    reward: np.ndarray        # (n,) float64
    terminated: np.ndarray    # (n,) bool
    truncated: np.ndarray     # (n,) bool


@dataclass(frozen=True)
class ActionBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    action: np.ndarray        # (n,) int64


@dataclass(frozen=True)
class RegretBatch:
    env_index: np.ndarray
    episode_id: np.ndarray
    step_id: np.ndarray
    expected_regret: np.ndarray    # (n,) float64, theta* - theta_a of the pull into step_id
    cumulative_regret: np.ndarray  # (n,) float64, its sum over the episode so far
    optimal: np.ndarray            # (n,) bool, the pulled arm was an optimal one


# --- layout helpers -------------------------------------------------------------------------

def _layout(msg, rows: int, row_label: str, cols: int, col_label: str) -> None:
    msg.layout.dim = [
        MultiArrayDimension(label=row_label, size=rows, stride=rows * cols),
        MultiArrayDimension(label=col_label, size=cols, stride=cols),
    ]
    msg.layout.data_offset = 0


def _float_data(matrix: np.ndarray) -> array.array:
    # rclpy takes an array.array of the right typecode as is; a list is checked item by item.
    return array.array('d', np.ascontiguousarray(matrix, dtype=np.float64).tobytes())


def _to_matrix(msg, row_label: str, fields: tuple[str, ...] | None,
               col_label: str | None = None) -> np.ndarray:
    """Checks a 2-D layout and returns the data as an (rows, cols) array."""
    dims = msg.layout.dim
    if len(dims) != 2:
        raise ContractError(MALFORMED, f'expected 2 layout dimensions, got {len(dims)}')
    row_dim, col_dim = dims
    want_cols = ','.join(fields) if fields is not None else col_label
    if row_dim.label != row_label or col_dim.label != want_cols:
        raise ContractError(
            MALFORMED, f'layout labels {row_dim.label!r}, {col_dim.label!r}; '
                       f'expected {row_label!r}, {want_cols!r}')
    rows, cols = row_dim.size, col_dim.size
    if fields is not None and cols != len(fields):
        raise ContractError(MALFORMED, f'{cols} columns for {len(fields)} fields')
    if msg.layout.data_offset != 0 or col_dim.stride != cols or row_dim.stride != rows * cols:
        raise ContractError(MALFORMED, 'layout is not dense row-major with data_offset 0')
    data = np.frombuffer(msg.data, dtype=np.float64 if msg.data.typecode == 'd' else np.int64)
    if data.size != rows * cols:
        raise ContractError(MALFORMED, f'{data.size} values for a {rows}x{cols} layout')
    return data.reshape(rows, cols)


def _header(m: np.ndarray) -> np.ndarray:
    """The id columns (env_index, episode_id, step_id) as int64, checked in one pass."""
    h = m[:, :3]
    if m.dtype != np.int64:
        if not (np.isfinite(h) & (h == np.trunc(h))).all():
            raise ContractError(MALFORMED, 'env_index, episode_id and step_id must be whole '
                                           'numbers')
        h = h.astype(np.int64)
    if (h < 0).any():
        name = contract.HEADER_FIELDS[int(np.flatnonzero((h < 0).any(axis=0))[0])]
        raise ContractError(OUT_OF_RANGE, f'{name} must be non-negative')
    return h


def _column(values, n: int, dtype) -> np.ndarray:
    if isinstance(values, (int, float, bool, np.number, np.bool_)):
        return np.full(n, values, dtype=dtype)
    column = np.asarray(values, dtype=dtype)
    return column if column.shape == (n,) else np.broadcast_to(column, (n,)).copy()


# --- state ----------------------------------------------------------------------------------

def make_state_batch(env_index, episode_id, step_id, observation) -> StateBatch:
    env_index = np.atleast_1d(np.asarray(env_index, dtype=np.int64))
    n = env_index.shape[0]
    obs = np.asarray(observation, dtype=np.float64).reshape(n, -1)
    return StateBatch(env_index, _column(episode_id, n, np.int64),
                      _column(step_id, n, np.int64), obs)


def encode_state(batch: StateBatch) -> Float64MultiArray:
    n, size = batch.observation.shape
    m = np.empty((n, 3 + size))
    m[:, 0], m[:, 1], m[:, 2], m[:, 3:] = (batch.env_index, batch.episode_id, batch.step_id,
                                           batch.observation)
    msg = Float64MultiArray(data=_float_data(m))
    _layout(msg, n, contract.ROW_AXIS_ENV, 3 + size, ','.join(contract.state_fields(size)))
    return msg


def decode_state(msg: Float64MultiArray, observation_size: int = 1) -> StateBatch:
    m = _to_matrix(msg, contract.ROW_AXIS_ENV, contract.state_fields(observation_size))
    h = _header(m)
    observation = m[:, 3:]
    if not np.isfinite(observation).all():
        raise ContractError(MALFORMED, 'observation must be finite')
    return StateBatch(h[:, 0], h[:, 1], h[:, 2], observation.copy())


# --- reward ---------------------------------------------------------------------------------

def make_reward_batch(env_index, episode_id, step_id, reward, terminated, truncated) -> RewardBatch:
    env_index = np.atleast_1d(np.asarray(env_index, dtype=np.int64))
    n = env_index.shape[0]
    return RewardBatch(env_index, _column(episode_id, n, np.int64), _column(step_id, n, np.int64),
                       _column(reward, n, np.float64), _column(terminated, n, bool),
                       _column(truncated, n, bool))


def encode_reward(batch: RewardBatch) -> Float64MultiArray:
    n = batch.env_index.shape[0]
    m = np.empty((n, len(contract.REWARD_FIELDS)))
    m[:, 0], m[:, 1], m[:, 2] = batch.env_index, batch.episode_id, batch.step_id
    m[:, 3], m[:, 4], m[:, 5] = batch.reward, batch.terminated, batch.truncated
    msg = Float64MultiArray(data=_float_data(m))
    _layout(msg, n, contract.ROW_AXIS_ENV, len(contract.REWARD_FIELDS),
            ','.join(contract.REWARD_FIELDS))
    return msg


def decode_reward(msg: Float64MultiArray) -> RewardBatch:
    m = _to_matrix(msg, contract.ROW_AXIS_ENV, contract.REWARD_FIELDS)
    h = _header(m)
    if not np.isfinite(m[:, 3]).all():
        raise ContractError(MALFORMED, 'reward must be finite')
    flags = m[:, 4:6]
    if not ((flags == 0.0) | (flags == 1.0)).all():
        raise ContractError(MALFORMED, 'terminated and truncated must be 0 or 1')
    flags = flags.astype(bool)
    return RewardBatch(h[:, 0], h[:, 1], h[:, 2], m[:, 3].copy(), flags[:, 0], flags[:, 1])


# --- action ---------------------------------------------------------------------------------

def make_action_batch(env_index, episode_id, step_id, action) -> ActionBatch:
    env_index = np.atleast_1d(np.asarray(env_index, dtype=np.int64))
    n = env_index.shape[0]
    return ActionBatch(env_index, _column(episode_id, n, np.int64),
                       _column(step_id, n, np.int64), _column(action, n, np.int64))


def encode_action(batch: ActionBatch) -> Int64MultiArray:
    n = batch.env_index.shape[0]
    m = np.empty((n, len(contract.ACTION_FIELDS)), dtype=np.int64)
    m[:, 0], m[:, 1], m[:, 2], m[:, 3] = (batch.env_index, batch.episode_id, batch.step_id,
                                          batch.action)
    msg = Int64MultiArray(data=array.array('q', m.tobytes()))
    _layout(msg, n, contract.ROW_AXIS_ENV, len(contract.ACTION_FIELDS),
            ','.join(contract.ACTION_FIELDS))
    return msg


def decode_action(msg: Int64MultiArray) -> ActionBatch:
    m = _to_matrix(msg, contract.ROW_AXIS_ENV, contract.ACTION_FIELDS)
    h = _header(m)
    return ActionBatch(h[:, 0], h[:, 1], h[:, 2], m[:, 3].copy())


# --- per-step env info (a bandit's regret) ----------------------------------------------------

def encode_step_info(fields: tuple[str, ...], rows) -> Float64MultiArray:
    """Rows of ``fields`` (the header, then the values of ``info`` keys) as one batch; the
    env node's generic publisher for the topics of ``contract.STEP_INFO_FIELDS``."""
    m = np.asarray(rows, dtype=np.float64).reshape(-1, len(fields))
    msg = Float64MultiArray(data=_float_data(m))
    _layout(msg, m.shape[0], contract.ROW_AXIS_ENV, len(fields), ','.join(fields))
    return msg


def make_regret_batch(env_index, episode_id, step_id, expected_regret, cumulative_regret,
                      optimal) -> RegretBatch:
    env_index = np.atleast_1d(np.asarray(env_index, dtype=np.int64))
    n = env_index.shape[0]
    return RegretBatch(env_index, _column(episode_id, n, np.int64), _column(step_id, n, np.int64),
                       _column(expected_regret, n, np.float64),
                       _column(cumulative_regret, n, np.float64), _column(optimal, n, bool))


def encode_regret(batch: RegretBatch) -> Float64MultiArray:
    return encode_step_info(contract.REGRET_FIELDS, np.stack(
        [batch.env_index, batch.episode_id, batch.step_id, batch.expected_regret,
         batch.cumulative_regret, batch.optimal], axis=1).astype(np.float64))


def decode_regret(msg: Float64MultiArray) -> RegretBatch:
    m = _to_matrix(msg, contract.ROW_AXIS_ENV, contract.REGRET_FIELDS)
    h = _header(m)
    regret = m[:, 3:5]
    if not np.isfinite(regret).all():
        raise ContractError(MALFORMED, 'regret must be finite')
    if (regret < 0.0).any():
        raise ContractError(OUT_OF_RANGE, 'regret is never negative')
    optimal = m[:, 5]
    if not ((optimal == 0.0) | (optimal == 1.0)).all():
        raise ContractError(MALFORMED, 'optimal must be 0 or 1')
    return RegretBatch(h[:, 0], h[:, 1], h[:, 2], regret[:, 0].copy(), regret[:, 1].copy(),
                       optimal.astype(bool))


# --- the arms' true values (bandits, for observers) -----------------------------------------

def encode_arm_values(theta: np.ndarray) -> Float64MultiArray:
    """theta, one row per env (env x arm)."""
    theta = np.atleast_2d(np.asarray(theta, dtype=np.float64))
    msg = Float64MultiArray(data=_float_data(theta))
    _layout(msg, theta.shape[0], contract.ROW_AXIS_ENV, theta.shape[1], contract.ARM_AXIS)
    return msg


def decode_arm_values(msg: Float64MultiArray) -> np.ndarray:
    theta = _to_matrix(msg, contract.ROW_AXIS_ENV, None, contract.ARM_AXIS).astype(np.float64)
    if not np.isfinite(theta).all():
        raise ContractError(MALFORMED, 'arm values must be finite')
    return theta


# --- tables and statistics --------------------------------------------------------------------

def encode_q_table(q: np.ndarray) -> Float64MultiArray:
    q = np.asarray(q, dtype=np.float64)
    msg = Float64MultiArray()
    _layout(msg, q.shape[0], contract.STATE_AXIS, q.shape[1], contract.ACTION_AXIS)
    msg.data = _float_data(q)
    return msg


def decode_q_table(msg: Float64MultiArray) -> np.ndarray:
    return _to_matrix(msg, contract.STATE_AXIS, None, contract.ACTION_AXIS).astype(np.float64)


def encode_action_counts(counts: np.ndarray) -> Int64MultiArray:
    """How often each action was taken (learned from) in each state: the Q-table's shape."""
    counts = np.ascontiguousarray(counts, dtype=np.int64)
    msg = Int64MultiArray(data=array.array('q', counts.tobytes()))
    _layout(msg, counts.shape[0], contract.STATE_AXIS, counts.shape[1], contract.ACTION_AXIS)
    return msg


def decode_action_counts(msg: Int64MultiArray) -> np.ndarray:
    counts = _to_matrix(msg, contract.STATE_AXIS, None, contract.ACTION_AXIS).astype(np.int64)
    if (counts < 0).any():
        raise ContractError(OUT_OF_RANGE, 'action counts are never negative')
    return counts


def encode_episode_stats(rows) -> Float64MultiArray:
    """``rows``: an iterable of dicts keyed by ``contract.EPISODE_STATS_FIELDS``."""
    m = np.array([[float(r[f]) for f in contract.EPISODE_STATS_FIELDS] for r in rows],
                 dtype=np.float64).reshape(-1, len(contract.EPISODE_STATS_FIELDS))
    msg = Float64MultiArray(data=_float_data(m))
    _layout(msg, m.shape[0], contract.ROW_AXIS_EPISODE, m.shape[1],
            ','.join(contract.EPISODE_STATS_FIELDS))
    return msg


def decode_episode_stats(msg: Float64MultiArray) -> list[dict]:
    m = _to_matrix(msg, contract.ROW_AXIS_EPISODE, contract.EPISODE_STATS_FIELDS)
    rows = []
    for r in m:
        row = dict(zip(contract.EPISODE_STATS_FIELDS, r.tolist()))
        for key in ('env_index', 'episode_id', 'length'):
            row[key] = int(row[key])
        row['evaluation'] = bool(row['evaluation'])
        rows.append(row)
    return rows


# --- description ------------------------------------------------------------------------------

def encode_description(description: dict) -> String:
    body = dict(description, contract_version=contract.CONTRACT_VERSION)
    return String(data=json.dumps(body, sort_keys=True))


def decode_description(msg: String) -> dict:
    try:
        body = json.loads(msg.data)
    except json.JSONDecodeError as exc:
        raise ContractError(MALFORMED, f'description is not JSON: {exc}') from None
    if not isinstance(body, dict):
        raise ContractError(MALFORMED, 'description must be a JSON object')
    if body.get('contract_version') != contract.CONTRACT_VERSION:
        raise ContractError(
            MALFORMED, f'contract_version {body.get("contract_version")!r}, '
                       f'this side speaks {contract.CONTRACT_VERSION}')
    return body


# --- diagnostics ------------------------------------------------------------------------------

def encode_diagnostics(name: str, hardware_id: str, counters: dict[str, int],
                       message: str = '', stamp=None) -> DiagnosticArray:
    """Counters as one ``DiagnosticStatus``; WARN once anything was rejected."""
    rejected = sum(v for k, v in counters.items() if k.startswith('rejected_'))
    status = DiagnosticStatus(
        level=DiagnosticStatus.WARN if rejected else DiagnosticStatus.OK,
        name=name, hardware_id=hardware_id,
        message=message or (f'{rejected} messages rejected' if rejected else 'ok'),
        values=[KeyValue(key=k, value=str(v)) for k, v in sorted(counters.items())])
    array = DiagnosticArray(status=[status])
    if stamp is not None:
        array.header.stamp = stamp
    return array


def decode_diagnostics(msg: DiagnosticArray) -> dict[str, dict[str, int]]:
    """``{status name: {counter: value}}`` for every integer-valued key."""
    out = {}
    for status in msg.status:
        values = {}
        for kv in status.values:
            try:
                values[kv.key] = int(kv.value)
            except ValueError:
                continue
        out[status.name] = values
    return out
