"""The topic tool against live nodes: list waits for a graph still growing, info -v shows each
endpoint with its node and QoS, echo prints batches as rows under their field names."""
from __future__ import annotations

import os
import subprocess
import sys
import time

from rl_runtime.launching import NodeProcess, resolve_executable

HERE = os.path.dirname(__file__)
TOPICS = 21
GAP = 0.3   # seconds between two new topics: well under the default --settle of 1.5


def topic(env, *args, timeout=120) -> str:
    result = subprocess.run([resolve_executable('rl_tools', 'topic'), *args], env=env,
                            capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr
    return result.stdout


def test_list_right_after_start_up_waits_for_the_graph_to_settle(ros_domain, tmp_path):
    ready = tmp_path / 'ready'
    grower = NodeProcess('graph_grower', [sys.executable, os.path.join(HERE, 'graph_grower.py'),
                                          str(ready), str(TOPICS), str(GAP)], env=ros_domain)
    try:
        deadline = time.monotonic() + 60
        while not ready.exists():
            assert grower.poll() is None and time.monotonic() < deadline, 'grower did not start'
            time.sleep(0.05)
        # The grower goes on adding topics for another (TOPICS - 1) * GAP = 6 s, longer than
        # the old fixed 1.5 s look and than --min-wait: one call must still list them all.
        listed = topic(ros_domain, 'list', '-t').splitlines()
    finally:
        grower.stop()
    for k in range(TOPICS):
        assert f'/grow/topic_{k} [std_msgs/msg/String]' in listed


def test_info_verbose_and_echo_on_a_running_env(run_harness):
    run_harness.start_env(namespace='/tt')
    monitor = run_harness.monitor('/tt')
    assert monitor.spin_until(lambda: monitor.description is not None, 60)
    env = run_harness.env

    info = topic(env, 'info', '-v', '/tt/description')
    print(info)
    assert info.startswith('Type: std_msgs/msg/String\nPublisher count: 1\n')
    assert 'Subscription count: 1\n' in info
    publisher, subscription = info.split('Subscription count: 1\n')
    assert 'Node name: env_node\nNode namespace: /tt\n' in publisher
    assert 'Endpoint type: PUBLISHER' in publisher
    assert '  Durability: TRANSIENT_LOCAL' in publisher and '  Reliability: RELIABLE' in publisher
    # DDS does not announce a remote endpoint's history: ros2 topic info -v says the same.
    assert '  History (Depth): UNKNOWN (0)' in publisher
    assert 'Node name: test_monitor_0' in subscription
    assert 'Endpoint type: SUBSCRIPTION' in subscription
    assert 'GID' not in info
    assert topic(env, 'info', '/tt/action') == (
        'Type: std_msgs/msg/Int64MultiArray\nPublisher count: 0\nSubscription count: 1\n')

    model = topic(env, 'echo', '--once', '/tt/model').splitlines()
    print('\n'.join(model[:5]))
    # Slippery 4x4 FrozenLake: 148 non-zero transitions after the (n_states, n_actions, start)
    # header.
    assert model[:3] == ['transition: 148 rows', 'header: n_states=16 n_actions=4 start=0',
                         'state  action  next_state  probability  reward  terminal']
    assert model[3].split() == ['0', '0', '0', '0.666667', '0', '0']
    assert model[-1] == '---'
    raw = topic(env, 'echo', '--once', '--raw', '/tt/model')
    assert 'data_offset: 3' in raw and raw.startswith('layout:')
