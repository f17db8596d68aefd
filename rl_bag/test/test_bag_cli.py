"""The bag tools' command line onto typed parameter overrides; topic selection rules."""
import pytest
from rclpy.parameter import Parameter

from rl_bag.bag_cli import parameter_overrides, parse_overrides
from rl_bag.player import OPTIONS as PLAYER_OPTIONS
from rl_bag.player_config import PlayerConfig
from rl_bag.recorder import OPTIONS as RECORDER_OPTIONS
from rl_bag.recorder_config import RecorderConfig
from rl_bag.topic_selection import TopicSelection
from rl_core.config import ConfigError


def test_recorder_options_become_typed_overrides_and_ros_args_pass_through():
    overrides, ros = parse_overrides(
        RecorderConfig, RECORDER_OPTIONS,
        ['/a', 'b', '-o', 'bags/x', '-b', '70000', '-d', '5', '--compression', 'none',
         '--ros-args', '-r', '__ns:=/lab', '-p', 'depth:=50'], 'recorder')
    assert overrides == {'topics': ('/a', 'b'), 'output': 'bags/x', 'max_bag_size': 70000,
                         'max_bag_duration': 5.0, 'compression': 'none'}
    assert ros == ['--ros-args', '-r', '__ns:=/lab', '-p', 'depth:=50']
    assert parse_overrides(RecorderConfig, RECORDER_OPTIONS, [], 'recorder') == ({}, [])


def test_player_options_and_their_parameters():
    overrides, ros = parse_overrides(
        PlayerConfig, PLAYER_OPTIONS,
        ['bags/sample', '-r', '2', '--loop', '--topics', '/s/state', '--remap', 'a:=b'],
        'player')
    assert overrides == {'bag': 'bags/sample', 'rate': 2.0, 'loop': True,
                         'topics': ('/s/state',), 'remap': ('a:=b',)}
    assert ros == []
    by_name = {p.name: p for p in parameter_overrides(overrides)}
    assert by_name['rate'].type_ == Parameter.Type.DOUBLE
    assert by_name['loop'].value is True
    assert by_name['topics'].type_ == Parameter.Type.STRING_ARRAY


def test_a_bad_value_names_its_parameter_and_a_bad_choice_is_refused():
    with pytest.raises(ConfigError, match="'rate'"):
        parse_overrides(PlayerConfig, PLAYER_OPTIONS, ['bag', '-r', '0'], 'player')
    with pytest.raises(SystemExit):
        parse_overrides(RecorderConfig, RECORDER_OPTIONS, ['--compression', 'lz4'], 'recorder')


def test_topic_selection_follows_ros2_bag_record():
    everything = TopicSelection.make('/lab', (), '', '^/(rosout|parameter_events)$')
    assert everything.selected('/lab/state') and not everything.selected('/other/state')
    assert not everything.selected('/lab/_hidden') and everything.in_namespace('/lab/x')
    listed = TopicSelection.make('/lab', ['/other/state'], 'reward$', 'bad')
    assert listed.selected('/other/state') and listed.selected('/x/reward')
    assert not listed.selected('/lab/state') and not listed.selected('/bad/reward')
    assert TopicSelection.make('/', ()).selected('/rosout')
