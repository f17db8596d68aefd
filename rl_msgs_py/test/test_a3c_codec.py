"""A3C's gradients and parameters on the wire: exact round trips (message and bytes), header
in data_offset, layouts refused by name."""
import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray

from rl_msgs_py import a3c_codec, contract
from rl_msgs_py.codec import ContractError


def test_a_gradient_round_trips_exactly_as_a_message_and_as_bytes():
    vector = np.random.default_rng(0).normal(size=80)
    msg = a3c_codec.encode_gradient(12, 5, 2**52 - 1, vector)
    assert msg.layout.data_offset == len(contract.A3C_GRADIENT_HEADER_FIELDS)
    assert [d.label for d in msg.layout.dim] == ['gradient', 'parameter']
    assert list(msg.data[:3]) == [12.0, 5.0, float(2**52 - 1)]
    for form in (msg, serialize_message(msg)):
        got = a3c_codec.decode_gradient(form)
        assert (got.version, got.transitions, got.worker_id) == (12, 5, 2**52 - 1)
        assert np.array_equal(got.vector, vector)


def test_parameters_round_trip_and_keep_non_finite_values_for_the_receiver_to_judge():
    vector = np.array([1.5, np.nan, -np.inf])
    got = a3c_codec.decode_parameters(serialize_message(a3c_codec.encode_parameters(3, 7, vector)))
    assert (got.version, got.learner_id) == (3, 7)
    assert got.vector[0] == 1.5 and np.isnan(got.vector[1]) and got.vector[2] == -np.inf


def test_layouts_off_the_contract_are_refused_as_malformed():
    good = a3c_codec.encode_gradient(1, 1, 1, np.zeros(4))
    parameters = a3c_codec.encode_parameters(1, 1, np.zeros(4))
    with pytest.raises(ContractError, match="labels 'parameters'"):
        a3c_codec.decode_gradient(parameters)          # the other topic's message
    bad_header = a3c_codec.encode_gradient(1, 1, 1, np.zeros(4))
    bad_header.data[0] = 0.5
    with pytest.raises(ContractError, match='whole numbers'):
        a3c_codec.decode_gradient(bad_header)
    with pytest.raises(ContractError, match='expected 2 layout dimensions'):
        a3c_codec.decode_gradient(Float64MultiArray(data=[1.0, 2.0]))
    with pytest.raises(ContractError, match='more than the 3 accepted'):
        a3c_codec.decode_gradient(good, max_values=3)
    short = a3c_codec.encode_gradient(1, 1, 1, np.zeros(4))
    short.data = short.data[:-1]
    with pytest.raises(ContractError) as info:
        a3c_codec.decode_gradient(serialize_message(short))
    assert info.value.reason == 'malformed'
