"""Pure conversion of A3C's two messages onto standard ``Float64MultiArray``s.

Both are one row of flat parameters (``actor_critic.flatten``: the arrays in a fixed order,
each C-order) after a small header in ``layout.data_offset``::

    a3c_gradients   dims 'gradient' x 'parameter' (1 x n), header version, transitions, worker_id
    a3c_parameters  dims 'parameters' x 'parameter' (1 x n), header version, learner_id

The header values are whole numbers below 2^53. The codec checks the layout and the header;
what the values must be (their number for the network, finite, not huge) is the learner's and
the worker's to check, which count what they refuse.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from std_msgs.msg import Float64MultiArray

from rl_msgs_py import contract
from rl_msgs_py.codec import MALFORMED, ContractError, _matrix, _message


@dataclass(frozen=True)
class GradientMessage:
    version: int
    transitions: int
    worker_id: int
    vector: np.ndarray          # the flat gradient


@dataclass(frozen=True)
class ParametersMessage:
    version: int
    learner_id: int
    vector: np.ndarray          # the flat parameters


def _encode(axis: str, header, vector) -> Float64MultiArray:
    vector = np.asarray(vector, dtype=np.float64).ravel()
    return _message(Float64MultiArray, 1, axis, vector.size, contract.A3C_PARAMETER_AXIS,
                    vector[None, :], header)


def _decode(msg, axis: str, header_fields, max_values: int | None):
    header, rows = _matrix(msg, np.float64, axis, contract.A3C_PARAMETER_AXIS, None,
                           header_fields)
    if rows.shape[0] != 1:
        raise ContractError(MALFORMED, f'{rows.shape[0]} rows, one expected')
    if max_values is not None and rows.shape[1] > max_values:
        raise ContractError(MALFORMED, f'{rows.shape[1]} values, more than the {max_values} '
                                       f'accepted')
    return header, rows[0].copy()


def encode_gradient(version: int, transitions: int, worker_id: int,
                    vector) -> Float64MultiArray:
    return _encode(contract.A3C_GRADIENT_AXIS, (version, transitions, worker_id), vector)


def decode_gradient(msg, max_values: int | None = None) -> GradientMessage:
    """``msg`` (a message or its serialized bytes); :class:`ContractError` off the layout."""
    (version, transitions, worker_id), vector = _decode(
        msg, contract.A3C_GRADIENT_AXIS, contract.A3C_GRADIENT_HEADER_FIELDS, max_values)
    return GradientMessage(version, transitions, worker_id, vector)


def encode_parameters(version: int, learner_id: int, vector) -> Float64MultiArray:
    return _encode(contract.A3C_PARAMETERS_AXIS, (version, learner_id), vector)


def decode_parameters(msg, max_values: int | None = None) -> ParametersMessage:
    (version, learner_id), vector = _decode(
        msg, contract.A3C_PARAMETERS_AXIS, contract.A3C_PARAMETERS_HEADER_FIELDS, max_values)
    return ParametersMessage(version, learner_id, vector)
