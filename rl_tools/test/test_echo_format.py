"""How topic echo prints the contract's batches and, as ros2cli, any message (YAML, CSV,
--field, --no-arr, --no-str, truncation); how topic info prints an endpoint."""
import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.qos import QoSProfile
from rclpy.topic_endpoint_info import TopicEndpointInfo, TopicEndpointTypeEnum
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from rl_core.tabular_model import TabularModel
from rl_msgs_py import codec, contract
from rl_msgs_py.model_codec import encode_model
from rl_runtime.qos_profiles import INFINITE_NS
from rl_tools.echo_format import (EchoStyle, format_endpoint, format_message, format_number,
                                  select_field)


def test_a_state_batch_prints_as_rows_under_its_field_names():
    msg = codec.encode_state(codec.make_state_batch([0, 1], [3, 4], [12, 0], [[5.0], [15.0]],
                                                    run_id=77, batch=5))
    assert format_message(msg) == '\n'.join([
        'env: 2 rows',
        'header: run_id=77 batch=5',
        'env_index  episode_id  step_id  observation',
        '        0           3       12            5',
        '        1           4        0           15'])


def test_rows_of_any_space_print_under_the_spaces_field_names():
    """A Dict observation (ToyCounter's count and noise) and a two-value action: the wire's
    columns are numbered, the description names them (codec.named_columns)."""
    description = {'observation_fields': ['observation_count', 'observation_noise_0',
                                          'observation_noise_1'],
                   'action_fields': ['action_0', 'action_1']}
    names = codec.named_columns(description)
    state = codec.encode_state(codec.make_state_batch([0], 0, 1, [[2.0, 0.5, 0.25]], 7, 3))
    lines = format_message(state, EchoStyle(column_names=names)).splitlines()
    assert lines[1] == 'header: run_id=7 batch=3'
    assert lines[2].split() == ['env_index', 'episode_id', 'step_id', 'observation_count',
                                'observation_noise_0', 'observation_noise_1']
    action = codec.encode_continuous_action(codec.make_action_batch([0], 0, 1, [[0.5, 1.0]],
                                                                    7, 3, 9))
    lines = format_message(action, EchoStyle(column_names=names)).splitlines()
    assert lines[1] == 'header: run_id=7 batch=3 agent_id=9'
    assert lines[2].split()[3:] == ['action_0', 'action_1']


def test_header_values_print_on_a_line_of_their_own():
    transition = np.zeros((2, 1, 2))
    transition[0, 0, 1] = transition[1, 0, 1] = 1.0
    reward = np.zeros_like(transition)
    reward[0, 0, 1] = 1.0
    msg = encode_model(TabularModel(transition, reward, np.array([False, True]), start=0), 7)
    assert msg.layout.data_offset == len(contract.MODEL_HEADER_FIELDS) + 2
    lines = format_message(msg).splitlines()
    # the start distribution: state 0 with probability 1
    assert lines[:3] == ['transition: 2 rows', 'header: run_id=7 n_states=2 n_actions=1 '
                                               'starts=1 0:1',
                         'state  action  next_state  probability  reward  terminal']
    assert lines[3].split() == ['0', '0', '1', '1', '1', '1']


def test_an_unnamed_header_prints_its_values():
    msg = Float64MultiArray(data=[7.0, 0.5, 1.0, 2.0])
    msg.layout.dim = [MultiArrayDimension(label='env', size=1, stride=3),
                      MultiArrayDimension(label='a,b,c', size=3, stride=3)]
    msg.layout.data_offset = 1
    assert format_message(msg).splitlines()[1] == 'header: 7'


def test_a_q_table_numbers_its_states_and_actions():
    lines = format_message(codec.encode_q_table(np.array([[0.25, 0.5], [1.0, 0.0]]))
                           ).splitlines()
    assert lines == ['state: 2 rows', 'state  action_0  action_1',
                     '    0      0.25       0.5', '    1         1         0']


def test_without_the_table_a_batch_prints_as_ros2cli_yaml():
    msg = codec.encode_state(codec.make_state_batch([0], 0, 1, [[2.0]]))
    text = format_message(msg, EchoStyle(table=False))
    assert text.startswith('layout:\n  dim:\n  - label: env\n    size: 1\n')
    assert "  - label: env_index,episode_id,step_id,observation\n" in text
    assert text.endswith('  data_offset: 2\ndata:\n- 0.0\n- 0.0\n- 0.0\n- 0.0\n- 1.0\n- 2.0')


def test_a_malformed_batch_and_other_messages_print_as_yaml():
    msg = Float64MultiArray(data=[1.0, 2.0, 3.0])
    msg.layout.dim = [MultiArrayDimension(label='env', size=2, stride=4),   # 4 values
                      MultiArrayDimension(label='a,b', size=2, stride=2)]   # announced, 3 sent
    assert format_message(msg).startswith('layout:')
    assert format_message(String(data='{"a": 1}')) == "data: '{\"a\": 1}'"


def test_no_arr_and_no_str_summarise_the_fields_as_ros2cli():
    msg = Float64MultiArray(data=[1.0, 2.0, 3.0])
    text = format_message(msg, EchoStyle(no_arr=True))
    assert text.endswith("data: '<sequence type: double, length: 3>'")
    assert "dim: '<sequence type: std_msgs/msg/MultiArrayDimension, length: 0>'" in text
    assert format_message(String(data='hello'), EchoStyle(no_str=True)) == \
        "data: '<string length: <5>>'"
    status = DiagnosticStatus(values=[KeyValue(key='k', value='v')])
    assert "values:\n- key: k\n  value: v" in format_message(status)


def test_long_arrays_and_strings_are_truncated_unless_full_length():
    msg = Float64MultiArray(data=[float(k) for k in range(5)])
    assert format_message(msg, EchoStyle(truncate_length=2)).endswith(
        "data:\n- 0.0\n- 1.0\n- '...'")
    assert format_message(String(data='abcdef'), EchoStyle(truncate_length=3)) == 'data: abc...'
    assert format_message(msg, EchoStyle(truncate_length=None, table=False)).endswith('- 4.0')


def test_csv_prints_every_value_in_field_order():
    msg = Float64MultiArray(data=[1.0, 2.5])
    msg.layout.dim = [MultiArrayDimension(label='env', size=2, stride=2)]
    msg.layout.data_offset = 0
    assert format_message(msg, EchoStyle(csv=True)) == 'env,2,2,0,1.0,2.5'
    # As ros2cli, the length cuts strings too.
    assert format_message(msg, EchoStyle(csv=True, truncate_length=1)) == 'e...,2,2,0,1.0,...'
    assert format_message(msg, EchoStyle(csv=True, no_arr=True)) == (
        '<sequence type: std_msgs/msg/MultiArrayDimension, length: 1>,0,'
        '<sequence type: double, length: 2>')


def test_field_selects_a_sub_field_and_names_a_missing_one():
    msg = codec.encode_state(codec.make_state_batch([0], 0, 1, [[2.0]], run_id=7, batch=3))
    assert select_field(msg, 'layout.data_offset') == 2
    assert format_message(select_field(msg, 'layout.data_offset')) == '2'
    assert format_message(select_field(msg, 'layout.dim')[0]) == (
        'label: env\nsize: 1\nstride: 4')
    with pytest.raises(ValueError, match="invalid field 'layout.nope'"):
        select_field(msg, 'layout.nope')
    with pytest.raises(ValueError, match='invalid field value'):
        select_field(msg, '..')


def test_numbers_print_whole_without_a_fraction():
    assert [format_number(v) for v in (3.0, 0.5, -2.0, 1e300, 7)] == [
        '3', '0.5', '-2', '1e+300', '7']


def test_an_endpoint_prints_its_node_and_qos_without_gid():
    qos = replace_durations(contract.LATCHED_QOS, deadline=INFINITE_NS, lifespan=0)
    info = TopicEndpointInfo(
        node_name='env_node', node_namespace='/demo', topic_type='std_msgs/msg/String',
        endpoint_type=TopicEndpointTypeEnum.PUBLISHER, endpoint_gid=[1] * 16,
        qos_profile=qos)
    lines = format_endpoint(info).splitlines()
    assert lines[:3] + lines[4:5] == [
        'Node name: env_node', 'Node namespace: /demo', 'Topic type: std_msgs/msg/String',
        'Endpoint type: PUBLISHER']
    for line in ('  Reliability: RELIABLE', '  History (Depth): KEEP_LAST (1)',
                 '  Durability: TRANSIENT_LOCAL', '  Deadline: Infinite',
                 '  Lifespan: Unspecified'):
        assert line in lines
    assert not any('GID' in line for line in lines)


def replace_durations(profile, **nanoseconds):
    copy = QoSProfile(history=profile.history, depth=profile.depth,
                      reliability=profile.reliability, durability=profile.durability)
    for name, ns in nanoseconds.items():
        setattr(copy, name, Duration(nanoseconds=ns))
    return copy
