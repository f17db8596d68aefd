"""A stop signal while a node is being built is held until it is built (so it can be closed)."""
import os
import signal

import pytest

from rl_runtime.node_main import STOP_SIGNALS, _interrupt, stop_deferred


@pytest.fixture(autouse=True)
def pytest_handlers_back():
    saved = {s: signal.getsignal(s) for s in STOP_SIGNALS}
    yield
    for s, handler in saved.items():
        signal.signal(s, handler)


def test_a_stop_signal_during_construction_is_held_until_the_node_is_built():
    steps = []

    def factory():
        os.kill(os.getpid(), signal.SIGTERM)
        steps.append('built after the signal')
        return 'node'
    node = None
    with pytest.raises(KeyboardInterrupt):
        with stop_deferred():
            node = factory()
    assert node == 'node'               # assigned before the stop: the caller can close it
    assert steps == ['built after the signal']
    assert all(signal.getsignal(s) is _interrupt
               for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))


def test_no_signal_no_stop_and_a_second_signal_interrupts_at_once():
    with stop_deferred():
        node = 'node'
    assert node == 'node'

    def stuck():
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGINT)
        raise AssertionError('not interrupted')
    with pytest.raises(KeyboardInterrupt):
        with stop_deferred():
            stuck()
    assert signal.getsignal(signal.SIGTERM) is _interrupt


def test_a_failing_build_raises_its_own_error_even_with_a_signal_held():
    def bad():
        os.kill(os.getpid(), signal.SIGTERM)
        raise ValueError('bad parameter')
    with pytest.raises(ValueError):
        with stop_deferred():
            bad()
