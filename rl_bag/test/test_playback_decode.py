"""Decoding bytes made by an independent serializer; playback timing without ROS."""
import json

import pytest
from bag_fixtures import description, episode_stats, float64_multi_array, string

from rl_bag.player import PlaybackClock, in_log_time_order, parse_remaps
from rl_msgs_py import codec
from rl_runtime.serialized import DecodeError, decode, decode_description, deserialize


def test_decodes_what_rosbags_serialises_through_rclpy_and_the_codec():
    data = float64_multi_array([[0.5, 1], [2, 3.25]], 'state', 'action')
    assert decode(data, 'std_msgs/msg/Float64MultiArray', codec.decode_q_table).tolist() == \
        [[0.5, 1], [2, 3.25]]
    assert deserialize(string('héllo'), 'std_msgs/msg/String').data == 'héllo'
    stats = episode_stats([dict(env_index=0, episode_id=4, length=7, evaluation=True,
                                epsilon=0.0, success_rate=0.5, **{'return': 1.0})])
    [row] = decode(stats, 'std_msgs/msg/Float64MultiArray', codec.decode_episode_stats)
    assert row['episode_id'] == 4 and row['evaluation'] is True and row['return'] == 1.0
    assert decode_description(description())['map'][0] == 'SFFF'
    # One of another contract version is still read (its JSON names the version)...
    other = string(json.dumps({'map': ['SF', 'FG'], 'contract_version': 99}))
    assert decode_description(other)['map'] == ['SF', 'FG']
    # ...but not a string that is no description at all.
    with pytest.raises(DecodeError):
        decode_description(string('[1, 2]'))


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00', b'\x00\x01\x00\x00\xff\xff\xff\x7f',
                                  b'\x07\x07\x00\x00abcd'])
def test_malformed_bytes_raise_decode_error(data):
    with pytest.raises(DecodeError):
        deserialize(data, 'std_msgs/msg/Float64MultiArray')


def test_layouts_that_break_the_contract_and_unknown_types_raise_decode_error():
    wrong = float64_multi_array([[1, 2]], 'env', 'a,b')
    with pytest.raises(DecodeError, match='layout labels'):
        decode(wrong, 'std_msgs/msg/Float64MultiArray', codec.decode_q_table)
    with pytest.raises(DecodeError, match='not installed'):
        deserialize(wrong, 'no_such_pkg/msg/Thing')


def test_clock_rate_pause_resume_and_step():
    clock = PlaybackClock(rate=2.0)
    clock.start(bag_time=1_000_000_000, wall=10.0)
    assert clock.due(3_000_000_000) == pytest.approx(11.0)      # 2 s of bag at rate 2
    clock.pause(10.5)
    assert clock.due(3_000_000_000) == float('inf')
    clock.resume(12.5)                                          # 2 s paused
    assert clock.due(3_000_000_000) == pytest.approx(13.0)
    clock.pause(13.0)
    clock.step_to(3_000_000_000)                                # play-next at 13.0
    clock.resume(20.0)
    assert clock.due(4_000_000_000) == pytest.approx(20.5)      # spacing kept after a step
    clock.set_rate(1.0, wall=20.0)
    assert clock.due(4_000_000_000) == pytest.approx(21.0)
    with pytest.raises(ValueError):
        PlaybackClock(rate=0.0)


class M:
    def __init__(self, t, tag):
        self.log_time, self.tag = t, tag


def test_log_time_order_restores_nearly_sorted_streams():
    stream = [M(10, 'a'), M(5, 'b'), M(20, 'c'), M(15, 'd'), M(15, 'e'), M(30, 'f')]
    assert [m.tag for m in in_log_time_order(stream, window_ns=10)] == \
        ['b', 'a', 'd', 'e', 'c', 'f']


def test_remaps():
    assert parse_remaps(['/a:=/b', 'x:=y']) == {'/a': '/b', 'x': 'y'}
    with pytest.raises(ValueError):
        parse_remaps(['/a=/b'])
