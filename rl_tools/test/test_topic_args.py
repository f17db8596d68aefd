"""The topic tool's command line: ros2cli's flags, and every other flag refused naming those
supported."""
import pytest
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSReliabilityPolicy

from rl_tools.topic import parse_args, qos_from_options, qos_overridden


def refused(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as stop:
        parse_args(list(argv))
    assert stop.value.code == 2
    return capsys.readouterr().err


@pytest.mark.parametrize('argv', [
    ('list', '--bogus'), ('echo', '/a', '--bogus'), ('hz', '/a', '--window-seconds', '3'),
    ('bw', '/a', '--filter', 'm'), ('pub', '/a', 'std_msgs/msg/String', '--stdout'),
    ('echo', '--include-message-info', '/a'), ('type', '/a', '-v')])
def test_an_unsupported_flag_is_refused_naming_the_supported_ones(capsys, argv):
    err = refused(capsys, *argv)
    assert 'unrecognized arguments' in err
    supported = err.split(f'topic {argv[0]} supports: ')[1]
    assert '--help' in supported.split(', ')


def test_an_unknown_verb_is_refused_naming_the_verbs(capsys):
    err = refused(capsys, 'frob')
    assert "invalid choice: 'frob'" in err and "'pub'" in err


def test_list_takes_ros2clis_flags():
    args, ros = parse_args(['list', '-t', '-c', '-v', '--include-hidden-topics', '--no-daemon',
                            '--spin-time', '2', '--ros-args', '-r', '__ns:=/x'])
    assert (args.show_types, args.count_topics, args.verbose, args.include_hidden_topics) == (
        True, True, True, True)
    assert args.min_wait == 2.0
    assert ros == ['--ros-args', '-r', '__ns:=/x']


def test_hz_window_counts_messages_and_a_number_is_no_topic(capsys):
    args, _ = parse_args(['hz', '-w', '10', '/lab1/action'])
    assert (args.window_size, args.topic_name) == (10, '/lab1/action')
    assert parse_args(['hz', '/a'])[0].window_size == 10000     # ros2cli's default
    assert 'must be above 0' in refused(capsys, 'hz', '-w', '0', '/a')


def test_echo_options_and_qos_overrides():
    args, _ = parse_args(['echo', '--qos-reliability', 'best_effort', '--qos-depth', '3',
                          '--qos-durability', 'transient_local', '--qos-history', 'keep_all',
                          '--once', '--field', 'layout.dim', '--no-arr', '--csv', '-l', '4',
                          '/lab1/state', 'std_msgs/msg/Float64MultiArray'])
    assert args.topic_name == '/lab1/state'      # not "/best_effort"
    assert args.message_type == 'std_msgs/msg/Float64MultiArray'
    assert (args.once, args.field, args.no_arr, args.csv, args.truncate_length) == (
        True, 'layout.dim', True, True, 4)
    assert qos_overridden(args)
    qos = qos_from_options(args)
    assert qos.reliability == QoSReliabilityPolicy.BEST_EFFORT
    assert qos.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL
    assert qos.history == QoSHistoryPolicy.KEEP_ALL and qos.depth == 3


def test_echo_without_qos_options_adapts_and_with_a_profile_starts_from_it():
    args, _ = parse_args(['echo', '/a'])
    assert not qos_overridden(args) and args.qos_profile is None
    args, _ = parse_args(['echo', '--qos-profile', 'services_default', '/a'])
    assert qos_from_options(args).reliability == QoSReliabilityPolicy.RELIABLE


def test_pub_takes_once_times_rate_and_yaml_values(capsys):
    args, _ = parse_args(['pub', '--once', '/chatter', 'std_msgs/msg/String', 'data: hi'])
    assert (args.once, args.times, args.values) == (True, 0, 'data: hi')
    args, _ = parse_args(['pub', '-r', '20', '-t', '5', '-w', '2', '/c', 'std_msgs/msg/Int64'])
    assert (args.rate, args.times, args.wait_matching_subscriptions, args.values) == (
        20.0, 5, 2, '{}')
    assert 'not allowed with' in refused(capsys, 'pub', '-1', '-t', '3', '/c',
                                         'std_msgs/msg/Int64')
    qos = qos_from_options(args)
    assert qos.reliability == QoSReliabilityPolicy.RELIABLE      # the 'default' profile
