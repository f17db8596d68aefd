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


def test_param_describe_prints_ros2clis_lines():
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
    descriptor = ParameterDescriptor(
        name='seed', type=ParameterType.PARAMETER_INTEGER, description='Seed of the run.',
        read_only=True, integer_range=[IntegerRange(from_value=0, to_value=9, step=1)])
    assert param.format_descriptor(descriptor).split('\n') == [
        'Parameter name: seed', '  Type: integer', '  Description: Seed of the run.',
        '  Constraints:', '    Read only: true', '    Min value: 0', '    Max value: 9',
        '    Step: 1']
    bare = ParameterDescriptor(name='mode', type=ParameterType.PARAMETER_STRING)
    assert param.format_descriptor(bare) == 'Parameter name: mode\n  Type: string\n  Constraints:'


def test_param_load_reports_each_parameter_as_ros2cli():
    from rcl_interfaces.msg import SetParametersResult
    assert param.format_set_result('mode', SetParametersResult(successful=True)) == (
        'Set parameter mode successful', True)
    assert param.format_set_result('seed', SetParametersResult(
        successful=False, reason='read-only')) == ('Set parameter seed failed: read-only', False)


@pytest.mark.parametrize('argv', [
    ['list', '--bogus'], ['call', '/a', 'std_srvs/srv/Trigger', '--timeout', '1'],
    ['type', '/a', '-v'], ['find', 'std_srvs/srv/Trigger', '--bogus']])
def test_service_refuses_unsupported_flags_naming_the_supported_ones(capsys, argv):
    from rl_tools import service
    with pytest.raises(SystemExit) as stop:
        service.parse_args(argv)
    assert stop.value.code == 2
    err = capsys.readouterr().err
    assert 'unrecognized arguments' in err and f'service {argv[0]} supports: ' in err


def test_service_verbs_take_ros2clis_flags_and_types():
    from rl_tools import service
    args, _ = service.parse_args(['list', '-t', '-c', '--include-hidden-services'])
    assert (args.show_types, args.count_services, args.include_hidden_services) == (
        True, True, True)
    args, _ = service.parse_args(['call', '/lab1/reset', 'std_srvs/srv/Trigger', '-r', '2'])
    assert (args.service_name, args.service_type, args.values, args.rate) == (
        '/lab1/reset', 'std_srvs/srv/Trigger', '{}', 2.0)
    assert service.import_service_type('std_srvs/Trigger').__name__ == 'Trigger'
    with pytest.raises(ValueError, match='not installed'):
        service.import_service_type('std_srvs/srv/Nope')
    with pytest.raises(ValueError, match='not a service'):
        service.import_service_type('std_msgs/msg/String')
    args, _ = param.parse_args(['describe', '/lab1/agent_node', 'mode', 'seed'])
    assert args.parameter_names == ['mode', 'seed']
    args, _ = param.parse_args(['load', '/lab1/agent_node', 'a.yaml', '--use-wildcard'])
    assert (args.parameter_file, args.use_wildcard) == ('a.yaml', True)


def test_a_graph_snapshot_survives_the_daemons_json_and_lists_as_ros2cli(capsys):
    import json
    from types import SimpleNamespace

    from rl_tools.graph import GraphSnapshot, is_hidden, print_topic_list
    snapshot = GraphSnapshot.from_lists(
        [('/b', ['std_msgs/msg/String'], 2, 0), ('/a/_hidden', ['x/msg/Y'], 1, 1)],
        [('env_node', '/lab1'), ('_tool', '/')], [('/lab1/reset', ['std_srvs/srv/Trigger'])])
    sent = json.loads(json.dumps({'t': snapshot.topics, 'n': snapshot.nodes,
                                  's': snapshot.services}))
    assert GraphSnapshot.from_lists(sent['t'], sent['n'], sent['s']) == snapshot
    assert is_hidden('/a/_hidden') and not is_hidden('/lab1/reset')
    assert snapshot.node_names() == ['/lab1/env_node']
    print_topic_list(snapshot, SimpleNamespace(include_hidden_topics=False, count_topics=False,
                                               verbose=True, show_types=False))
    assert capsys.readouterr().out == (
        'Published topics:\n * /b [std_msgs/msg/String] 2 publishers\n\n'
        'Subscribed topics:\n\n')


def test_lifecycle_list_and_set_read_transitions_as_ros2cli(capsys):
    from lifecycle_msgs.msg import State, Transition, TransitionDescription
    from lifecycle_msgs.srv import GetAvailableTransitions

    from rl_tools import lifecycle, lifecycle_verbs
    configure = TransitionDescription(
        transition=Transition(id=1, label='configure'),
        start_state=State(id=1, label='unconfigured'), goal_state=State(id=10,
                                                                        label='configuring'))
    shutdown = TransitionDescription(
        transition=Transition(id=5, label='shutdown'),
        start_state=State(id=1, label='unconfigured'), goal_state=State(id=14,
                                                                        label='shuttingdown'))
    # The answer as plain data: what the daemon sends and the verbs read.
    transitions = lifecycle.transitions_of(GetAvailableTransitions.Response(
        available_transitions=[configure, shutdown]))
    assert lifecycle_verbs.format_transitions(transitions).split('\n') == [
        '- configure [1]', '\tStart: unconfigured', '\tGoal: configuring',
        '- shutdown [5]', '\tStart: unconfigured', '\tGoal: shuttingdown']
    assert lifecycle_verbs.find_transition(transitions, 'shutdown')['id'] == 5
    assert lifecycle_verbs.find_transition(transitions, '1')['label'] == 'configure'
    assert lifecycle_verbs.find_transition(transitions, 'activate') is None
    args, _ = lifecycle.parse_args(['set', '/lab1/env_node', 'deactivate'])
    assert (args.node_name, args.transition) == ('/lab1/env_node', 'deactivate')
    with pytest.raises(SystemExit):
        lifecycle.parse_args(['get', '/lab1/env_node', '--bogus'])
    assert 'lifecycle get supports: ' in capsys.readouterr().err


class FakeLifecycle:
    """A lifecycle access (rl_tools.lifecycle_verbs) over one unconfigured managed node and
    one plain node."""

    def __init__(self):
        from rl_tools.graph import GraphSnapshot
        self.snapshot = GraphSnapshot.from_lists(
            [], [('env_node', '/lab1'), ('plain', '/lab1')],
            [('/lab1/env_node/get_state', ['lifecycle_msgs/srv/GetState'])])
        self.changes = []

    def graph(self, args):
        return self.snapshot

    def wait_for_node(self, full_name, timeout):
        return full_name in self.snapshot.node_names(include_hidden=True)

    def call(self, full_name, service, transition_id=None):
        assert full_name == '/lab1/env_node', full_name
        if service == 'get_state':
            return {'id': 1, 'label': 'unconfigured'}
        if service == 'change_state':
            self.changes.append(transition_id)
            return True
        return [{'id': 1, 'label': 'configure', 'start': 'unconfigured', 'goal': 'configuring'},
                {'id': 5, 'label': 'shutdown', 'start': 'unconfigured',
                 'goal': 'shuttingdown'}]


@pytest.mark.parametrize('argv, out, err, code', [
    (['nodes'], '/lab1/env_node\n', '', 0),
    (['nodes', '-c'], '1\n', '', 0),
    (['get', '/lab1/env_node'], 'unconfigured [1]\n', '', 0),
    (['get', 'lab1/env_node'], 'unconfigured [1]\n', '', 0),
    (['get'], '/lab1/env_node: unconfigured [1]\n', '', 0),
    (['get', '/lab1/gone'], '', 'Node not found\n', 1),
    (['set', '/lab1/env_node', 'configure'], 'Transitioning successful\n', '', 0),
    (['set', '/lab1/env_node', '5'], 'Transitioning successful\n', '', 0),
    (['set', '/lab1/env_node', 'activate'], '',
     'Unknown transition requested, available ones are:\n- configure [1]\n- shutdown [5]\n', 1),
    (['list', '/lab1/env_node'], '- configure [1]\n\tStart: unconfigured\n\tGoal: configuring\n'
     '- shutdown [5]\n\tStart: unconfigured\n\tGoal: shuttingdown\n', '', 0),
])
def test_lifecycle_verbs_print_what_ros2cli_prints(capsys, argv, out, err, code):
    """ros2lifecycle's verbs' shapes (get.py, set.py, list.py, nodes.py), over any access:
    the daemon's and the direct one run these same verbs."""
    from rl_tools import lifecycle_verbs
    access = FakeLifecycle()
    args = lifecycle_verbs.build_verb_parsers()[argv[0]].parse_args(argv[1:])
    assert lifecycle_verbs.VERBS[argv[0]](access, args) == code
    assert capsys.readouterr()[:] == (out, err)
    if argv[0] == 'set' and code == 0:
        assert access.changes == [int(argv[2]) if argv[2].isdigit() else 1]


def test_lifecycle_get_of_every_node_says_which_did_not_answer(capsys):
    """As ros2cli's get: a node that does not answer is said on stderr, the others' states
    are printed, and the exit code is 0; asked about that node alone, 1."""
    from rl_tools import lifecycle_verbs
    from rl_tools.graph import GraphSnapshot
    access = FakeLifecycle()
    access.snapshot = GraphSnapshot.from_lists(
        [], [('env_node', '/lab1'), ('gone', '/lab1')],
        [(f'/lab1/{n}/get_state', ['lifecycle_msgs/srv/GetState']) for n in ('env_node', 'gone')])
    answer = access.call

    def call(full_name, service, transition_id=None):
        if full_name == '/lab1/gone':
            raise lifecycle_verbs.no_answer(full_name, 5)
        return answer(full_name, service, transition_id)
    access.call = call
    parsers = lifecycle_verbs.build_verb_parsers()
    assert lifecycle_verbs.get_state(access, parsers['get'].parse_args([])) == 0
    assert capsys.readouterr()[:] == (
        '/lab1/env_node: unconfigured [1]\n',
        "Exception while calling service of node '/lab1/gone': no answer within 5 s\n")
    assert lifecycle_verbs.get_state(access, parsers['get'].parse_args(['/lab1/gone'])) == 1
    assert lifecycle_verbs.set_state(access, parsers['set'].parse_args(
        ['/lab1/gone', 'configure'])) == 1
    assert capsys.readouterr().err.count("node '/lab1/gone': no answer") == 2
