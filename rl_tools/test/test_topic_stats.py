"""What topic hz and topic bw print: rates over windows of messages, and "no new messages"
once after the last one."""
import pytest

from rl_tools.topic_stats import NO_NEW_MESSAGES, BwStats, HzStats


def test_hz_is_the_rate_over_the_last_window_intervals():
    stats = HzStats(window=3)
    for t in (0.0, 1.0, 1.5, 2.0, 2.5):       # intervals 1, .5, .5, .5: the window keeps 3
        stats.on_message(t)
    rate = stats.rate()
    assert rate.window == 3
    assert rate.rate == pytest.approx(2.0)
    assert (rate.min, rate.max, rate.std_dev) == (pytest.approx(0.5), pytest.approx(0.5),
                                                  pytest.approx(0.0))


def test_hz_reports_as_ros2cli_then_no_new_messages_once():
    stats = HzStats(window=10)
    assert stats.report() is None              # nothing yet
    stats.on_message(0.0)
    stats.on_message(0.1)
    stats.on_message(0.3)
    assert stats.report() == ('average rate: 6.667\n\tmin: 0.100s max: 0.200s '
                              'std dev: 0.05000s window: 2')
    assert stats.report() == NO_NEW_MESSAGES
    assert stats.report() is None              # said once, not every second
    stats.on_message(0.4)
    assert stats.report().startswith('average rate: 7.500')


def test_hz_std_dev_and_window_must_hold_a_message():
    stats = HzStats(window=100)
    for t in (0.0, 1.0, 4.0):                  # intervals 1 and 3
        stats.on_message(t)
    assert stats.rate().std_dev == pytest.approx(1.0)
    assert stats.rate().rate == pytest.approx(0.5)
    with pytest.raises(ValueError):
        HzStats(window=0)


def test_bw_is_the_bytes_after_the_first_message_over_the_window_span():
    stats = BwStats(window=3)
    for t, size in ((0.0, 9999), (1.0, 100), (2.0, 200), (3.0, 300)):   # the first leaves
        stats.on_message(t, size)
    bandwidth = stats.bandwidth()
    assert bandwidth.bytes_per_s == pytest.approx((200 + 300) / 2.0)
    assert (bandwidth.messages, bandwidth.mean, bandwidth.min, bandwidth.max) == (
        3, pytest.approx(200.0), 100, 300)
    assert stats.report() == ('250 B/s from 3 messages\n\tMessage size mean: 200 B '
                              'min: 100 B max: 300 B')
    assert stats.report() == NO_NEW_MESSAGES


def test_bw_units_follow_the_rate_as_ros2cli():
    stats = BwStats(window=100)
    for k in range(11):
        stats.on_message(k * 0.1, 2_000)        # 20 kB/s
    assert stats.report() == ('20.00 KB/s from 11 messages\n\tMessage size mean: 2.00 KB '
                              'min: 2.00 KB max: 2.00 KB')
    stats = BwStats(window=2)
    stats.on_message(0.0, 3_000_000)
    stats.on_message(1.0, 3_000_000)
    assert stats.report().startswith('3.00 MB/s from 2 messages')


def test_bw_needs_two_messages_apart():
    stats = BwStats(window=5)
    stats.on_message(1.0, 10)
    assert stats.bandwidth() is None
    stats.on_message(1.0, 10)
    assert stats.bandwidth() is None
