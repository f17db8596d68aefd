import numpy as np
import pytest
from std_msgs.msg import Float64MultiArray, Int64MultiArray, MultiArrayDimension, String

from rl_msgs_py import codec, contract


def batch_equal(a, b):
    return all(np.array_equal(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)


def test_state_round_trip_batch_and_labels():
    batch = codec.make_state_batch([0, 1, 2], [5, 6, 7], [0, 3, 99], [[4.0], [15.0], [0.0]])
    msg = codec.encode_state(batch)
    assert [d.label for d in msg.layout.dim] == ['env', 'env_index,episode_id,step_id,observation']
    assert [d.size for d in msg.layout.dim] == [3, 4]
    assert batch_equal(codec.decode_state(msg), batch)


def test_vector_observation_round_trip():
    batch = codec.make_state_batch([0], 1, 2, [[0.5, -1.0, 3.0]])
    msg = codec.encode_state(batch)
    assert msg.layout.dim[1].label.endswith('observation_0,observation_1,observation_2')
    assert batch_equal(codec.decode_state(msg, observation_size=3), batch)


def test_reward_round_trip_keeps_terminated_and_truncated_apart():
    batch = codec.make_reward_batch([0, 1], [3, 3], [10, 100], [1.0, 0.0],
                                    [True, False], [False, True])
    out = codec.decode_reward(codec.encode_reward(batch))
    assert batch_equal(out, batch)
    assert out.terminated.tolist() == [True, False] and out.truncated.tolist() == [False, True]


def test_action_round_trip():
    batch = codec.make_action_batch([0, 3], [2, 9], [4, 0], [1, 3])
    msg = codec.encode_action(batch)
    assert isinstance(msg, Int64MultiArray)
    assert batch_equal(codec.decode_action(msg), batch)


def test_q_table_and_stats_round_trip():
    q = np.arange(64, dtype=float).reshape(16, 4) / 7
    msg = codec.encode_q_table(q)
    assert [(d.label, d.size) for d in msg.layout.dim] == [('state', 16), ('action', 4)]
    assert np.array_equal(codec.decode_q_table(msg), q)
    rows = [{'env_index': 0, 'episode_id': 4, 'return': 1.0, 'length': 17,
             'success_rate': 0.25, 'evaluation': True, 'epsilon': 0.0}]
    assert codec.decode_episode_stats(codec.encode_episode_stats(rows)) == rows


@pytest.mark.parametrize('length', [np.inf, np.nan, 2.5, 1e300])
def test_episode_stats_whose_counts_are_not_whole_numbers_are_a_contract_error(length):
    """(found by tests/test_fault_fuzz.py: an infinite length raised OverflowError)"""
    row = [0, 4, 1.0, length, 0.25, 0, 0.1]
    with pytest.raises(codec.ContractError, match='whole numbers'):
        codec.decode_episode_stats(codec.encode_episode_stats_raw(np.array([row])))


def test_description_round_trip_and_version_check():
    d = {'env_id': 'FrozenLake-v1', 'map': ['SF', 'HG']}
    out = codec.decode_description(codec.encode_description(d))
    assert out == dict(d, contract_version=contract.CONTRACT_VERSION)
    with pytest.raises(codec.ContractError, match='contract_version'):
        codec.decode_description(String(data='{"contract_version": 999}'))
    with pytest.raises(codec.ContractError, match='not JSON'):
        codec.decode_description(String(data='{oops'))


def test_diagnostics_round_trip():
    msg = codec.encode_diagnostics('env: action input', {'accepted': 10, 'rejected_stale': 2})
    assert msg.status[0].level == msg.status[0].WARN
    assert codec.decode_diagnostics(msg) == {
        'env: action input': {'accepted': 10, 'rejected_stale': 2}}


def test_diagnostics_name_the_process_that_serves_the_node():
    import os
    import socket
    status = codec.encode_diagnostics('env: action input', {}).status[0]
    assert status.hardware_id == f'{socket.gethostname()}/{os.getpid()}'


@pytest.mark.parametrize('counters,level,message', [
    ({'accepted': 10, 'lost': 0, 'rejected_stale': 0}, b'\x00', 'ok'),
    ({'accepted': 10, 'lost': 3, 'lost_foreign': 4}, b'\x01', '7 lost'),
    ({'rejected_stale': 2, 'lost': 1}, b'\x01', '2 messages rejected, 1 lost'),
])
def test_diagnostics_warn_once_anything_was_rejected_or_lost(counters, level, message):
    status = codec.encode_diagnostics('agent: env input', counters).status[0]
    assert (status.level, status.message) == (level, message)


HEADER = [7, 1, 9]   # run id, batch, agent id


def _action_msg(data, labels=('env', ','.join(contract.ACTION_FIELDS)), sizes=(1, 4),
                header=HEADER):
    msg = Int64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label=labels[0], size=sizes[0],
                                          stride=sizes[0] * sizes[1]),
                      MultiArrayDimension(label=labels[1], size=sizes[1], stride=sizes[1])]
    msg.layout.data_offset = len(header)
    msg.data = list(header) + list(data)
    return msg


@pytest.mark.parametrize('msg,reason', [
    (Int64MultiArray(data=[0, 0, 0, 1]), codec.MALFORMED),                    # no layout
    (_action_msg([0, 0, 0]), codec.MALFORMED),                                # too short
    (_action_msg([0, 0, 0, 1], labels=('env', 'a,b,c,d')), codec.MALFORMED),  # wrong fields
    (_action_msg([0, 0, 0, 1, 2], sizes=(1, 5)), codec.MALFORMED),            # extra column
    (_action_msg([-1, 0, 0, 1]), codec.OUT_OF_RANGE),                         # negative index
])
def test_malformed_actions_are_rejected_with_a_reason(msg, reason):
    with pytest.raises(codec.ContractError) as err:
        codec.decode_action(msg)
    assert err.value.reason == reason


def test_malformed_states_and_rewards_are_rejected():
    good = codec.encode_state(codec.make_state_batch([0], 0, 0, [[1.0]], run_id=3))
    header = [3.0, 0.0]
    bad_ids = Float64MultiArray(layout=good.layout, data=header + [0.0, 0.5, 0.0, 1.0])
    with pytest.raises(codec.ContractError, match='whole numbers'):
        codec.decode_state(bad_ids)
    nan_obs = Float64MultiArray(layout=good.layout, data=header + [0.0, 0.0, 0.0, float('nan')])
    with pytest.raises(codec.ContractError, match='finite'):
        codec.decode_state(nan_obs)
    reward = codec.encode_reward(codec.make_reward_batch([0], 0, 1, 1.0, False, False))
    reward.data[reward.layout.data_offset + 4] = 0.5
    with pytest.raises(codec.ContractError, match='terminated'):
        codec.decode_reward(reward)


@pytest.mark.parametrize('topic', [contract.TOPIC_STATE, contract.TOPIC_REWARD,
                                   contract.TOPIC_ACTION])
def test_stream_message_sizes_bound_every_message_of_at_most_max_rows(topic):
    """The size limits the nodes refuse by: exact for every row count, the struct-packed one-
    and two-row messages included."""
    def size(rows):
        ids = np.arange(rows)
        return len({contract.TOPIC_STATE: lambda: codec.encode_state_raw(
                        codec.make_state_batch(ids, 0, 1, np.ones((rows, 1)), 7, 3)),
                    contract.TOPIC_REWARD: lambda: codec.encode_reward_raw(
                        codec.make_reward_batch(ids, 0, 1, 1.0, True, False, 7, 3)),
                    contract.TOPIC_ACTION: lambda: codec.encode_action_raw(
                        codec.make_action_batch(ids, 0, 1, 2, 7, 3, 5))}[topic]())
    empty, per_row, largest = codec.stream_message_sizes(topic, 5)
    assert [size(r) for r in range(7)] == [empty + r * per_row for r in range(7)]
    assert largest == size(5) < size(6)


def test_action_rows_of_several_values_and_continuous_ones_round_trip():
    """Contract v3: k action columns (action_0..k-1) on `action`, float64 rows on
    `continuous_action`; the message and its raw bytes decode to the same rows."""
    from rclpy.serialization import serialize_message
    several = codec.make_action_batch([0, 1], [2, 3], [4, 5], [[1, -1], [0, 2]], 7, 8, 9)
    raw = codec.encode_action_raw(several)
    assert codec.decode_action(serialize_message(codec.encode_action(several)), 2,
                               action_size=2).action.tolist() == [[1, -1], [0, 2]]
    back = codec.decode_action(raw, 2, action_size=2)
    assert back.action.tolist() == [[1, -1], [0, 2]] and back.agent_id == 9
    with pytest.raises(codec.ContractError):
        codec.decode_action(raw, 2)                   # one column expected: refused
    continuous = codec.make_action_batch([0], 1, 2, [0.25], 7, 8, 9)
    raw = codec.encode_continuous_action_raw(continuous)
    assert codec.decode_continuous_action(serialize_message(
        codec.encode_continuous_action(continuous)), 1).action.tolist() == [0.25]
    back = codec.decode_continuous_action(raw, 1)
    assert back.action.tolist() == [0.25] and back.action.dtype == np.float64
    nan = codec.make_action_batch([0], 1, 2, [float('nan')], 7, 8, 9)
    with pytest.raises(codec.ContractError, match='finite'):
        codec.decode_continuous_action(codec.encode_continuous_action_raw(nan), 1)
    assert codec.stream_message_sizes(contract.TOPIC_CONTINUOUS_ACTION, 3, 2)[2] == \
        len(codec.encode_continuous_action_raw(codec.make_action_batch(
            [0, 1, 2], 0, 0, np.zeros((3, 2)))))
