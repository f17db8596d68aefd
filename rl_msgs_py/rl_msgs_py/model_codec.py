"""Pure conversion of a :class:`TabularModel` onto a standard ``Float64MultiArray``.

The message lists only the non-zero transitions, one row each, so an 8x8 FrozenLake (64 states,
4 actions, up to 3 outcomes) is 700 rows instead of a dense 64x4x64 cube::

    layout.dim[0]  label 'transition', size n        (rows)
    layout.dim[1]  label 'state,action,next_state,probability,reward,terminal', size 6
    layout.data_offset = 4 + 2 m; data[:4 + 2 m] = run_id, n_states, n_actions, m, then m pairs
                   (state, probability): the header, with the start distribution
    data[4 + 2 m:] the rows, row-major

``terminal`` is the flag of the state entered (Gymnasium's ``terminated`` for that move); a
terminal state's own self-loop rows carry it too, so every terminal state is named. A planner
on another host rebuilds the exact MDP from this message alone, and knows the run it belongs
to. A contract v2 model (a bag recorded before) had the 3-value header ``n_states, n_actions,
start``: it decodes too, with no run id.
"""
from __future__ import annotations

import numpy as np
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from rl_msgs_py import contract
from rl_msgs_py.codec import (DEFAULT_LIMITS, MALFORMED, OUT_OF_RANGE, ContractError,
                              DescriptionLimits)
from rl_core.tabular_model import TabularModel

# A state-action's outgoing probabilities (and the start distribution) sum to 1 within this.
PROBABILITY_TOLERANCE = 1e-9
_HEADER = len(contract.MODEL_HEADER_FIELDS)
_V2_HEADER = len(contract.MODEL_V2_HEADER_FIELDS)
_FIELDS = len(contract.MODEL_FIELDS)


def encode_model(model: TabularModel, run_id: int = 0) -> Float64MultiArray:
    """The model message of env run ``run_id`` (0: of no run)."""
    s, a, s2 = np.nonzero(model.transition)
    rows = np.stack([s, a, s2, model.transition[s, a, s2], model.reward[s, a, s2],
                     np.asarray(model.terminal, dtype=bool)[s2]], axis=1).astype(np.float64)
    start = model.start_distribution
    starts = np.flatnonzero(start > 0)
    msg = Float64MultiArray()
    msg.layout.dim = [
        MultiArrayDimension(label=contract.MODEL_AXIS, size=len(rows), stride=len(rows) * _FIELDS),
        MultiArrayDimension(label=','.join(contract.MODEL_FIELDS), size=_FIELDS, stride=_FIELDS),
    ]
    msg.layout.data_offset = _HEADER + 2 * len(starts)
    header = [float(run_id), float(model.n_states), float(model.n_actions), float(len(starts))]
    header += np.stack([starts, start[starts]], axis=1).ravel().tolist()
    msg.data = header + rows.ravel().tolist()
    return msg


def _whole(values: np.ndarray, name: str, high: int) -> np.ndarray:
    if not np.all(np.isfinite(values)) or np.any(values != np.round(values)):
        raise ContractError(MALFORMED, f'{name} must be whole numbers')
    if np.any(values < 0) or np.any(values >= high):
        raise ContractError(OUT_OF_RANGE, f'{name} must lie in [0, {high})')
    return values.astype(np.int64)


def decode_model(msg: Float64MultiArray, limits: DescriptionLimits = DEFAULT_LIMITS
                 ) -> TabularModel:
    """The model in ``msg`` (:func:`decode_model_run` without the run id)."""
    return decode_model_run(msg, limits)[1]


def decode_model_run(msg: Float64MultiArray, limits: DescriptionLimits = DEFAULT_LIMITS
                     ) -> tuple[int | None, TabularModel]:
    """(the env run the model belongs to, None for a v2 model; the model); raises
    :class:`ContractError` on anything off the contract, and before allocating its dense
    arrays on sizes beyond ``limits`` or rows too few to give every state-action its
    outgoing probability (at least one row each)."""
    dims = msg.layout.dim
    want = (contract.MODEL_AXIS, ','.join(contract.MODEL_FIELDS))
    if len(dims) != 2 or (dims[0].label, dims[1].label) != want:
        raise ContractError(MALFORMED, f'model layout {[d.label for d in dims]}, expected '
                                       f'{list(want)}')
    n, cols = int(dims[0].size), int(dims[1].size)
    offset = int(msg.layout.data_offset)
    data = np.asarray(msg.data, dtype=np.float64)
    v2 = offset == _V2_HEADER
    starts = int(data[3]) if not v2 and data.size > 3 and np.isfinite(data[3]) \
        and data[3] == round(data[3]) and 1 <= data[3] <= limits.states else -1
    if cols != _FIELDS or not (v2 or offset == _HEADER + 2 * starts) or \
            dims[1].stride != cols or dims[0].stride != n * cols:
        raise ContractError(MALFORMED, f'model layout must be dense {_FIELDS} columns after a '
                                       f'header of {", ".join(contract.MODEL_HEADER_FIELDS)} '
                                       f'and `starts` (state, probability) pairs')
    if data.size != offset + n * cols:
        raise ContractError(MALFORMED, f'{data.size} values for a header and {n}x{cols} rows')
    header = data[:2] if v2 else data[1:3]     # n_states, n_actions
    if not np.all(np.isfinite(data[:offset])) or np.any(header != np.round(header)) \
            or np.any(header < 1):
        raise ContractError(MALFORMED, f'bad header {data[:min(offset, 8)].tolist()}')
    run_id = None if v2 else int(_whole(data[:1], 'run_id', 2 ** contract.RUN_ID_BITS)[0])
    n_states, n_actions = int(header[0]), int(header[1])
    if n_states > limits.states or n_actions > limits.actions \
            or n_states * n_actions * n_states > limits.table_entries:
        raise ContractError(OUT_OF_RANGE, f'a model of {n_states} states x {n_actions} actions '
                                          f'exceeds the limits ({limits})')
    if not n_states * n_actions <= n <= n_states * n_actions * n_states:
        raise ContractError(MALFORMED, f'{n} transitions for {n_states} states x {n_actions} '
                                       f'actions (each state-action needs at least one)')
    if v2:
        start, initial = int(_whole(data[2:3], 'start', n_states)[0]), None
    else:
        pairs = data[_HEADER:offset].reshape(starts, 2)
        states = _whole(pairs[:, 0], 'start state', n_states)
        if len(np.unique(states)) != starts or not np.all((pairs[:, 1] > 0)
                                                          & (pairs[:, 1] <= 1)):
            raise ContractError(MALFORMED, 'start states must be distinct, each with a '
                                           'probability in (0, 1]')
        if abs(pairs[:, 1].sum() - 1.0) > PROBABILITY_TOLERANCE:
            raise ContractError(OUT_OF_RANGE, f'start probabilities sum to '
                                              f'{pairs[:, 1].sum()}, not 1')
        start, initial = int(states[0]), None
        if starts > 1:
            initial = np.zeros(n_states)
            initial[states] = pairs[:, 1]
    m = data[offset:].reshape(n, cols)
    s = _whole(m[:, 0], 'state', n_states)
    a = _whole(m[:, 1], 'action', n_actions)
    s2 = _whole(m[:, 2], 'next_state', n_states)
    prob, reward, flag = m[:, 3], m[:, 4], m[:, 5]
    if not np.all((prob > 0.0) & (prob <= 1.0)):
        raise ContractError(OUT_OF_RANGE, 'probability must lie in (0, 1]')
    if not np.all(np.isfinite(reward)):
        raise ContractError(MALFORMED, 'reward must be finite')
    if not np.all((flag == 0.0) | (flag == 1.0)):
        raise ContractError(MALFORMED, 'terminal must be 0 or 1')
    transition = np.zeros((n_states, n_actions, n_states))
    rewards = np.zeros_like(transition)
    np.add.at(transition, (s, a, s2), prob)
    if len(np.unique(np.stack([s, a, s2], 1), axis=0)) != n:
        raise ContractError(MALFORMED, 'a (state, action, next_state) is listed twice')
    rewards[s, a, s2] = reward
    sums = transition.sum(axis=2)
    if np.any(np.abs(sums - 1.0) > PROBABILITY_TOLERANCE):
        bad = np.argwhere(np.abs(sums - 1.0) > PROBABILITY_TOLERANCE)[0]
        raise ContractError(OUT_OF_RANGE, f'probabilities of state {bad[0]} action {bad[1]} '
                                          f'sum to {sums[tuple(bad)]}, not 1')
    terminal = np.zeros(n_states, dtype=bool)
    terminal[s2[flag == 1.0]] = True
    if np.any(terminal[s2[flag == 0.0]]):
        raise ContractError(MALFORMED, 'a next_state is flagged terminal in one row only')
    return run_id, TabularModel(transition, rewards, terminal, start, initial)
