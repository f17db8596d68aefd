"""node and param: ros2cli's flags (others refused) and output shapes, without a graph."""
import pytest
from rcl_interfaces.msg import ParameterType, ParameterValue

from rl_tools import node, param


def test_node_info_prints_each_section_as_ros2cli():
    text = node.format_node_info('/lab1/env_node', {
        'Subscribers': [('/lab1/action', ['std_msgs/msg/Int64MultiArray'])],
        'Service Servers': [('/lab1/reset', ['std_srvs/srv/Trigger'])]})
    assert text.split('\n') == [
        '/lab1/env_node', '  Subscribers:', '    /lab1/action: std_msgs/msg/Int64MultiArray',
        '  Publishers:', '', '  Service Servers:', '    /lab1/reset: std_srvs/srv/Trigger',
        '  Service Clients:', '', '  Action Servers:', '', '  Action Clients:', '']


def test_node_names_split_into_name_and_namespace():
    assert node.split_node_name('/lab1/env_node') == ('env_node', '/lab1')
    assert node.split_node_name('talker') == ('talker', '/')


def test_param_get_labels_values_by_type():
    value = ParameterValue(type=ParameterType.PARAMETER_STRING, string_value='train')
    assert param.format_get(value) == 'String value is: train'
    assert param.format_get(value, hide_type=True) == 'train'
    value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE_ARRAY,
                           double_array_value=[0.5, 1.0])
    assert param.format_get(value) == 'Double values are: [0.5, 1.0]'
    assert param.format_get(ParameterValue()) == 'Parameter not set.'


def test_param_dump_nests_dotted_names_under_ros_parameters():
    values = [ParameterValue(type=ParameterType.PARAMETER_INTEGER, integer_value=3),
              ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=True),
              ParameterValue(type=ParameterType.PARAMETER_STRING_ARRAY,
                             string_array_value=['a'])]
    assert param.format_dump('/lab1/agent_node', ['seed', 'qos.latched', 'topics'], values) == (
        '/lab1/agent_node:\n  ros__parameters:\n    qos:\n      latched: true\n    seed: 3\n'
        '    topics:\n    - a\n')


@pytest.mark.parametrize('tool,argv', [
    (node, ['list', '--bogus']), (node, ['info', '/a', '-v']),
    (param, ['get', '/a', 'x', '--bogus']), (param, ['set', '/a', 'x', '1', '--yaml']),
    (param, ['dump', '/a', '--output-dir', '.']), (param, ['list', '--bogus'])])
def test_unsupported_flags_are_refused_naming_the_supported_ones(capsys, tool, argv):
    with pytest.raises(SystemExit) as stop:
        tool.parse_args(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert 'unrecognized arguments' in err and 'supports: ' in err


def test_verbs_take_ros2clis_flags():
    args, _ = node.parse_args(['list', '-a', '-c'])
    assert (args.all, args.count_nodes) == (True, True)
    args, _ = param.parse_args(['list', '/lab1/agent_node', '--param-type', '--filter', 'st.*',
                                '--param-prefixes', 'stop'])
    assert (args.node_name, args.param_type, args.filter, args.param_prefixes) == (
        '/lab1/agent_node', True, 'st.*', ['stop'])
    args, _ = param.parse_args(['set', '/lab1/agent_node', 'mode', 'eval', '--timeout', '3'])
    assert (args.parameter_name, args.value, args.timeout) == ('mode', 'eval', 3.0)
