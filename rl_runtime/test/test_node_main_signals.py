"""A stop signal while a node is being built is held until it is built (so it can be closed)."""
import os
import signal

import pytest

from rl_runtime.node_main import STOP_SIGNALS, _interrupt, build_deferring_stop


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
    assert build_deferring_stop(factory) == ('node', True)
    assert steps == ['built after the signal']
    assert all(signal.getsignal(s) is _interrupt
               for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP))


def test_no_signal_no_stop_and_a_second_signal_interrupts_at_once():
    assert build_deferring_stop(lambda: 'node') == ('node', False)

    def stuck():
        os.kill(os.getpid(), signal.SIGHUP)
        os.kill(os.getpid(), signal.SIGINT)
        raise AssertionError('not interrupted')
    with pytest.raises(KeyboardInterrupt):
        build_deferring_stop(stuck)
    assert signal.getsignal(signal.SIGTERM) is _interrupt
