"""The ``bag`` command: its verbs, their options onto typed parameter overrides, what is
refused; topic selection rules; the QoS overrides file."""
import pytest
from rclpy.parameter import Parameter

from rl_bag import bag_cli
from rl_bag.player import OPTIONS as PLAYER_OPTIONS, PlaybackClock, PlayerConfig
from rl_bag.recorder import OPTIONS as RECORDER_OPTIONS, RecorderConfig, qos_overrides
from rl_core.config import ConfigError
from rl_runtime.command_line import parameter_overrides, parse_overrides
from rl_runtime.topic_selection import TopicSelection


def test_recorder_options_become_typed_overrides_and_ros_args_pass_through():
    overrides, ros, _ = parse_overrides(
        RecorderConfig, RECORDER_OPTIONS,
        ['/a', 'b', '--topics', 'c', '-o', 'bags/x', '-b', '70000', '-d', '5', '--compression',
         'none', '--qos-profile-overrides-path', 'qos.yaml',
         '--ros-args', '-r', '__ns:=/lab', '-p', 'depth:=50'], 'bag record')
    assert overrides == {'topics': ('/a', 'b', 'c'), 'output': 'bags/x', 'max_bag_size': 70000,
                         'max_bag_duration': 5.0, 'compression': 'none',
                         'qos_profile_overrides_path': 'qos.yaml'}
    assert ros == ['--ros-args', '-r', '__ns:=/lab', '-p', 'depth:=50']
    assert parse_overrides(RecorderConfig, RECORDER_OPTIONS, [], 'bag record')[:2] == ({}, [])


def test_player_options_and_their_parameters():
    overrides, ros, _ = parse_overrides(
        PlayerConfig, PLAYER_OPTIONS,
        ['bags/sample', '-r', '2', '--loop', '--topics', '/s/state', '-m', 'a:=b', '--clock',
         '--start-paused', '-d', '0.5'], 'bag play')
    assert overrides == {'bag': 'bags/sample', 'rate': 2.0, 'loop': True,
                         'topics': ('/s/state',), 'remap': ('a:=b',), 'clock': 40.0,
                         'start_paused': True, 'delay': 0.5}
    assert ros == []
    assert parse_overrides(PlayerConfig, PLAYER_OPTIONS, ['bag', '--clock', '100'],
                           'bag play')[0]['clock'] == 100.0
    by_name = {p.name: p for p in parameter_overrides(overrides)}
    assert by_name['rate'].type_ == Parameter.Type.DOUBLE
    assert by_name['loop'].value is True
    assert by_name['topics'].type_ == Parameter.Type.STRING_ARRAY


def test_a_bad_value_names_its_parameter_and_a_bad_choice_is_refused():
    with pytest.raises(ConfigError, match="'rate'"):
        parse_overrides(PlayerConfig, PLAYER_OPTIONS, ['bag', '-r', '0'], 'bag play')
    with pytest.raises(SystemExit):
        parse_overrides(RecorderConfig, RECORDER_OPTIONS, ['--compression', 'lz4'],
                        'bag record')


@pytest.mark.parametrize('argv,needle', [
    (['record', '--storage-preset-profile', 'fastwrite'], 'bag record supports: '),
    (['record', '-s', 'sqlite3'], "invalid choice: 'sqlite3' (choose from 'mcap')"),
    (['record', '-a', '/x/state'], '-a/--all records every topic'),
    (['play', 'bags/sample', '--read-ahead-queue-size', '9'], 'bag play supports: '),
    (['info', 'bags/sample', '-v'], 'bag info supports: '),
    (['analyze', 'bags/sample', '--csv'], 'bag analyze supports: '),
    (['learn', 'bags/sample', '--gamma', '1'], 'bag learn supports: '),
    (['rerun', 'bags/sample', '--quick'], 'bag rerun supports: '),
    (['recover', 'bags/sample', '-f'], 'bag recover supports: '),
    (['reindex', 'bags/sample', '-s', 'mcap'], 'bag reindex supports: '),
])
def test_every_verb_refuses_what_it_does_not_support_naming_what_it_does(argv, needle, capsys):
    with pytest.raises(SystemExit) as stopped:
        bag_cli.main(argv)
    assert stopped.value.code == 2
    err = capsys.readouterr().err
    assert needle in err and 'Traceback' not in err
    if 'supports: ' in needle:
        assert '--help' in err.split('supports: ')[1]


def test_the_verbs_are_ros2_bags_and_an_unknown_one_is_refused(capsys):
    assert bag_cli.main(['--help']) == 0
    assert capsys.readouterr().out.startswith(
        'usage: bag {record,play,info,analyze,learn,rerun,recover,reindex}')
    assert bag_cli.main(['convert']) == 2
    assert "bag: no verb 'convert'; supported: record, play, info" in capsys.readouterr().err


def test_topic_selection_follows_ros2_bag_record():
    everything = TopicSelection.make('/lab', (), '', '^/(rosout|parameter_events)$')
    assert everything.selected('/lab/state') and not everything.selected('/other/state')
    assert not everything.selected('/lab/_hidden') and everything.in_namespace('/lab/x')
    listed = TopicSelection.make('/lab', ['/other/state'], 'reward$', 'bad')
    assert listed.selected('/other/state') and listed.selected('/x/reward')
    assert not listed.selected('/lab/state') and not listed.selected('/bad/reward')
    assert TopicSelection.make('/', ()).selected('/rosout')


def test_a_qos_overrides_file_as_ros2_bag_reads_it(tmp_path):
    path = tmp_path / 'qos.yaml'
    path.write_text('/lab/state:\n  reliability: best_effort\n  durability: volatile\n'
                    '/lab/description:\n  history: keep_last\n  depth: 1\n'
                    '  durability: transient_local\n')
    profiles = qos_overrides(str(path), depth=500)
    assert profiles['/lab/state'].reliability == 'best_effort'
    assert profiles['/lab/state'].depth == 500 and profiles['/lab/description'].depth == 1
    assert profiles['/lab/description'].latched
    assert qos_overrides('', 10) == {}
    path.write_text('/lab/state:\n  reliability: sometimes\n')
    with pytest.raises(ConfigError, match="'qos_profile_overrides_path'.*sometimes"):
        qos_overrides(str(path), 10)
    with pytest.raises(ConfigError, match='qos_profile_overrides_path'):
        qos_overrides(str(tmp_path / 'missing.yaml'), 10)


def test_the_clock_stands_where_the_replay_is():
    clock = PlaybackClock(rate=2.0)
    assert clock.position(5.0) is None                      # nothing played yet
    paused_first = PlaybackClock()
    paused_first.pause(1.0)
    paused_first.start(10**9, wall=2.0)
    assert paused_first.position(9.0) == 10**9             # at the first message, waiting
    clock.start(10**9, wall=100.0)
    assert clock.position(100.5) == 2 * 10**9               # 0.5 s at rate 2: 1 s of bag
    clock.pause(101.0)
    assert clock.position(130.0) == 3 * 10**9               # paused: it stands still
    clock.step_to(7 * 10**9)
    assert clock.position(140.0) == 7 * 10**9               # play-next moved it
    clock.resume(150.0)
    assert clock.position(150.25) == 7 * 10**9 + 5 * 10**8
