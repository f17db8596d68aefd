"""What the bridge forwards, and when."""
from rl_viz.forwarding import LatchedHistory, RateLimit, log_time


def test_rate_limit_lets_the_newest_through_at_the_rate():
    limit = RateLimit(10.0, now=0.0)
    assert limit.admit(25, now=0.0) == 10     # a burst of up to one second's worth
    assert limit.admit(5, now=0.05) == 0      # half a token since
    assert limit.admit(5, now=0.1) == 1
    # Over ten seconds of a 1000-message-a-second flood polled every 20 ms: ~10 a second.
    passed = sum(limit.admit(20, now=0.1 + 0.02 * k) for k in range(1, 501))
    assert 99 <= passed <= 101


def test_rate_limit_passes_a_slow_topic_whole():
    limit = RateLimit(30.0, now=0.0)
    # Two diagnostics a second, however they fall into the polls.
    assert all(limit.admit(2, now=0.5 * k) == 2 for k in range(1, 20))


def test_ready_says_when_a_message_may_pass_and_takes_no_token():
    limit = RateLimit(10.0, now=0.0)
    assert limit.admit(10, now=0.0) == 10
    assert not limit.ready(now=0.05)
    assert limit.ready(now=0.1) and limit.ready(now=0.1)
    assert limit.admit(3, now=0.1) == 1


def test_rate_zero_is_no_limit():
    assert RateLimit(0.0, now=0.0).admit(10_000, now=0.0) == 10_000


def test_latched_history_keeps_the_last_depth():
    history = LatchedHistory(2)
    for k in range(3):
        history.add(bytes([k]), k)
    assert list(history.messages) == [(b'\x01', 1), (b'\x02', 2)]


def test_log_time_prefers_the_publishers_time():
    assert log_time({'source_timestamp': 5, 'received_timestamp': 7}) == 5
    assert log_time({'source_timestamp': 0, 'received_timestamp': 7}) == 7
    assert log_time({}) > 0
