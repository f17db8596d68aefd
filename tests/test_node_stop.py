"""The env and agent nodes stop cleanly on SIGINT and SIGTERM mid-run, also when started with
SIGINT ignored (a background job of a shell without job control inherits SIG_IGN)."""
import signal
import subprocess
import time

import pytest

from rl_runtime.launching import node_command

# Generous: the nodes stop in well under a second; this only bounds a hang.
STOP_LIMIT = 30


def ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
def test_training_nodes_started_with_sigint_ignored_stop_on_a_signal(ros_domain, tmp_path,
                                                                     stop):
    logs = {name: tmp_path / f'{name}.log' for name in ('env_node', 'agent_node')}
    procs = {}
    try:
        for name, package in (('env_node', 'rl_env_node'), ('agent_node', 'rl_agent_node')):
            with open(logs[name], 'w') as out:
                procs[name] = subprocess.Popen(
                    node_command(package, name, namespace='/stop'), env=ros_domain,
                    stdout=out, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
                    preexec_fn=ignore_sigint)
        deadline = time.monotonic() + 60
        while 'env found' not in logs['agent_node'].read_text():   # training under way
            assert time.monotonic() < deadline, logs['agent_node'].read_text()
            assert all(p.poll() is None for p in procs.values())
            time.sleep(0.1)
        time.sleep(1.0)
        for name, proc in procs.items():
            proc.send_signal(stop)
            assert proc.wait(STOP_LIMIT) == 0, logs[name].read_text()
            assert 'Traceback' not in logs[name].read_text()
    finally:
        for proc in procs.values():
            if proc.poll() is None:
                proc.kill()
                proc.wait()
