"""CDR decoding against an independent serializer; playback timing without ROS."""
import pytest
from bag_fixtures import TYPESTORE, float64_multi_array, string

from rl_bag import cdr
from rl_bag.playback import PlaybackClock, in_log_time_order, parse_remaps


def test_decodes_what_rosbags_serialises():
    data = float64_multi_array([[1.5, 2, 3], [4, 5, 6.25]], 'env', 'a,b,c')
    array = cdr.float64_multi_array(data)
    assert array.labels == ('env', 'a,b,c') and array.sizes == (2, 3)
    assert array.matrix().tolist() == [[1.5, 2, 3], [4, 5, 6.25]]
    assert cdr.string(string('héllo')) == 'héllo'
    Dim = TYPESTORE.types['std_msgs/msg/MultiArrayDimension']
    Layout = TYPESTORE.types['std_msgs/msg/MultiArrayLayout']
    import numpy as np
    msg = TYPESTORE.types['std_msgs/msg/Int64MultiArray'](
        layout=Layout(dim=[Dim(label='env', size=1, stride=4), Dim(label='x', size=4,
                                                                    stride=4)],
                      data_offset=0), data=np.array([0, 7, 3, -2], dtype=np.int64))
    raw = bytes(TYPESTORE.serialize_cdr(msg, 'std_msgs/msg/Int64MultiArray'))
    assert cdr.int64_multi_array(raw).data.tolist() == [0, 7, 3, -2]


@pytest.mark.parametrize('data', [b'', b'\x00\x01\x00', b'\x00\x01\x00\x00\xff\xff\xff\x7f',
                                  b'\x07\x07\x00\x00abcd'])
def test_malformed_cdr_raises_cdr_error(data):
    with pytest.raises(cdr.CdrError):
        cdr.float64_multi_array(data)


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
