"""The hot path's serialized messages are exactly what rclpy serializes, both ways."""
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray, Int64MultiArray

from rl_core.batches import batches_equal
from rl_msgs_py import codec, multiarray_cdr


def state(n, run_id=5, batch=9):
    return codec.make_state_batch(np.arange(n), np.arange(n) * 3, np.arange(n) % 7,
                                  (np.arange(n) % 16)[:, None], run_id, batch)


def same_bytes_but_padding(ours: bytes, theirs: bytes, msg_type) -> bool:
    """rclpy leaves alignment padding uninitialised: equal lengths, and equal messages."""
    return len(ours) == len(theirs) and \
        deserialize_message(ours, msg_type) == deserialize_message(theirs, msg_type)


@pytest.mark.parametrize('n', [0, 1, 2, 3, 17, 4096])
def test_raw_encoders_are_rclpy_serialization(n):
    s = state(n)
    raw = codec.encode_state_raw(s)
    assert deserialize_message(raw, Float64MultiArray) == codec.encode_state(s)
    assert same_bytes_but_padding(raw, serialize_message(codec.encode_state(s)),
                                  Float64MultiArray)
    r = codec.make_reward_batch(np.arange(n), 2, np.arange(n) + 1, np.linspace(0, 1, n),
                                np.arange(n) % 2 == 0, np.arange(n) % 3 == 0, 7, 8)
    assert deserialize_message(codec.encode_reward_raw(r), Float64MultiArray) == \
        codec.encode_reward(r)
    a = codec.make_action_batch(np.arange(n), 1, 4, np.arange(n) % 4, 7, 8, 2**52 - 1)
    assert same_bytes_but_padding(codec.encode_action_raw(a),
                                  serialize_message(codec.encode_action(a)), Int64MultiArray)


@pytest.mark.parametrize('n', [1, 5, 300])
def test_raw_decoders_read_what_rclpy_serializes(n):
    s = state(n)
    raw = serialize_message(codec.encode_state(s))
    for form in (raw, deserialize_message(raw, Float64MultiArray)):
        out = codec.decode_state(form)
        assert batches_equal(out, s)
        assert np.array_equal(out.observation, s.observation) and out.run_id == 5
    a = codec.make_action_batch(np.arange(n), 1, 4, np.arange(n) % 4, 7, 8, 99)
    raw = serialize_message(codec.encode_action(a))
    out = codec.decode_action(raw)
    assert (out.run_id, out.batch, out.agent_id) == (7, 8, 99)
    assert np.array_equal(out.action, a.action)
    assert np.array_equal(deserialize_message(raw, Int64MultiArray).data,
                          codec.encode_action(a).data)


def test_labels_of_any_length_align_like_rclpy():
    for label in ('', 'a', 'ab', 'abc', 'abcd', 'abcde', 'état,ü'):
        data = np.arange(6, dtype=np.float64)
        raw = multiarray_cdr.encode(('env', label), (2, 3), (6, 3), 0, data)
        msg = deserialize_message(raw, Float64MultiArray)
        assert [d.label for d in msg.layout.dim] == ['env', label]
        assert same_bytes_but_padding(raw, serialize_message(msg), Float64MultiArray)
        view = multiarray_cdr.decode(raw, np.float64)
        assert view.labels == ('env', label) and np.array_equal(view.data, data)


@pytest.mark.parametrize('cut', [0, 3, 4, 7, 20, -1, -8])
def test_cut_or_foreign_bytes_are_malformed_not_a_crash(cut):
    raw = codec.encode_state_raw(state(3))
    with pytest.raises(codec.ContractError) as err:
        codec.decode_state(raw[:cut] if cut else b'\x00\x00\x00\x00' + raw[4:])
    assert err.value.reason == codec.MALFORMED


def test_an_oversized_message_is_refused_before_its_rows_are_read():
    raw = codec.encode_action_raw(codec.make_action_batch(np.arange(50_000), 0, 0, 1))
    with pytest.raises(codec.ContractError, match='more than'):
        codec.decode_action(raw, max_rows=16)


def test_a_header_that_is_not_whole_numbers_is_malformed():
    msg = codec.encode_state(state(1))
    msg.data[0] = 0.5
    with pytest.raises(codec.ContractError, match='header'):
        codec.decode_state(msg)
    msg.layout.data_offset = 0
    with pytest.raises(codec.ContractError, match='data_offset'):
        codec.decode_state(msg)
