"""The topic tool against live nodes: list waits for a graph still growing, info -v shows each
endpoint with its node and QoS, echo prints batches as rows under their field names (and as
ros2cli's YAML), type and find, and pub feeding hz, bw and echo at once; the service, node and
param verbs in ros2cli's shapes."""
from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

from rclpy.serialization import serialize_message
from std_msgs.msg import String

from rl_runtime.launching import NodeProcess, resolve_executable

HERE = os.path.dirname(__file__)
TOPICS = 21
GAP = 0.3   # seconds between two new topics: well under the default --settle of 1.5


def tool(env, name, *args, timeout=120) -> str:
    """What ``scripts/ros2 NAME ARGS`` prints; the call must succeed."""
    result = subprocess.run([resolve_executable('rl_tools', name), *args], env=env,
                            capture_output=True, text=True, timeout=timeout)
    assert result.returncode == 0, result.stderr
    return result.stdout


def topic(env, *args, timeout=120) -> str:
    return tool(env, 'topic', *args, timeout=timeout)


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
    # ros2cli's shape: with -v, a blank line after each line and each endpoint.
    assert info.startswith('Type: std_msgs/msg/String\n\nPublisher count: 1\n\n')
    assert 'Subscription count: 1\n\n' in info
    publisher, subscription = info.split('Subscription count: 1\n\n')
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
    # Slippery 4x4 FrozenLake: 148 non-zero transitions after the (run_id, n_states,
    # n_actions, starts) header, its one start state 0 with probability 1.
    assert model[:3] == [
        'transition: 148 rows',
        f'header: run_id={monitor.description["run_id"]} n_states=16 n_actions=4 starts=1 0:1',
        'state  action  next_state  probability  reward  terminal']
    assert model[3].split() == ['0', '0', '0', '0.666667', '0', '0']
    assert model[-1] == '---'
    # As ros2cli prints it: YAML, the array summarised (the header's 6 values, 148 rows of 6).
    yaml_text = topic(env, 'echo', '--once', '--no-arr', '/tt/model')
    assert yaml_text.startswith("layout:\n  dim: '<sequence type: std_msgs/msg/"
                                "MultiArrayDimension, length: 2>'\n  data_offset: 6\n")
    assert yaml_text.endswith("data: '<sequence type: double, length: 894>'\n---\n")
    assert topic(env, 'type', '/tt/action') == 'std_msgs/msg/Int64MultiArray\n'
    found = topic(env, 'find', 'std_msgs/msg/String').splitlines()
    assert '/tt/description' in found and '/tt/action' not in found

    # The service verbs, in ros2cli's shapes; the node's parameter services are listed too.
    services = tool(env, 'service', 'list', '-t').splitlines()
    assert '/tt/reset [std_srvs/srv/Trigger]' in services
    assert '/tt/env_node/get_parameters [rcl_interfaces/srv/GetParameters]' in services
    assert tool(env, 'service', 'type', '/tt/reset') == 'std_srvs/srv/Trigger\n'
    assert tool(env, 'service', 'find', 'std_srvs/srv/Trigger') == '/tt/reset\n'
    called = tool(env, 'service', 'call', '/tt/reset', 'std_srvs/srv/Trigger')
    print(called)
    request, response = called.split('\n\nresponse:\n')
    assert request.endswith('requester: making request: std_srvs.srv.Trigger_Request()')
    assert re.fullmatch(r"std_srvs\.srv\.Trigger_Response\(success=True, message='episodes "
                        r"started on 1 envs \(run [0-9a-f]+\)'\)\n\n", response), response


PUBLISHED = 40


def test_pub_feeds_hz_bw_and_echo_which_say_when_it_has_gone(ros_domain, tmp_path):
    exe = resolve_executable('rl_tools', 'topic')
    # pub waits for the three subscriptions, publishes PUBLISHED messages and exits.
    pub = subprocess.Popen([exe, 'pub', '-r', '20', '-t', str(PUBLISHED), '-w', '3',
                            '/pub_test', 'std_msgs/msg/String', 'data: hello'],
                           env=ros_domain, stdout=subprocess.PIPE, text=True)
    outputs = {verb: tmp_path / verb for verb in ('hz', 'bw')}
    meters = [subprocess.Popen([exe, 'hz', '-w', '10', '/pub_test'], env=ros_domain,
                               stdout=outputs['hz'].open('w')),
              subprocess.Popen([exe, 'bw', '-w', '10', '/pub_test'], env=ros_domain,
                               stdout=outputs['bw'].open('w'))]
    try:
        # The type given: echo needs no discovery of the topic before it subscribes.
        echoed = topic(ros_domain, 'echo', '--field', 'data', '--max-count', '3', '/pub_test',
                       'std_msgs/msg/String')
        published, _ = pub.communicate(timeout=120)
        deadline = time.monotonic() + 60
        while not all('no new messages' in path.read_text() for path in outputs.values()):
            assert time.monotonic() < deadline, {v: p.read_text() for v, p in outputs.items()}
            time.sleep(0.2)
    finally:
        for process in [pub, *meters]:
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                process.wait(timeout=30)
    assert echoed == 'hello\n---\n' * 3
    assert pub.returncode == 0
    assert f'publishing #{PUBLISHED}: std_msgs.msg.String(data=\'hello\')' in published
    assert f'publishing #{PUBLISHED + 1}:' not in published

    hz = outputs['hz'].read_text()
    print(hz)
    rates = re.findall(r'average rate: (\d+\.\d{3})\n\tmin: \d+\.\d{3}s max: \d+\.\d{3}s '
                       r'std dev: \d+\.\d{5}s window: (\d+)\n', hz)
    assert rates and all(1 <= int(window) <= 10 for _, window in rates)   # -w counts messages
    assert hz.endswith('no new messages\n') and hz.count('no new messages') == 1

    bw = outputs['bw'].read_text()
    print(bw)
    assert bw.startswith('Subscribed to [/pub_test]\n')
    reports = re.findall(r'(\d+) B/s from (\d+) messages\n\tMessage size mean: (\d+) B '
                         r'min: (\d+) B max: (\d+) B\n', bw)
    assert reports and all(2 <= int(n) <= 10 for _, n, *_ in reports)
    # Every message has the same size: its CDR bytes, which the middleware pads to 4.
    size = len(serialize_message(String(data='hello')))
    assert {(mean, low, high) for *_, mean, low, high in reports} == {
        (str(-(-size // 4) * 4),) * 3}
    assert bw.endswith('no new messages\n')


def test_node_and_param_verbs_on_a_running_agent(run_harness):
    """node list / info and param set / get / dump against a live agent, through its
    parameter services."""
    run_harness.start_agent(namespace='/np')
    env = run_harness.env

    def tool(name, *args):
        result = subprocess.run([resolve_executable('rl_tools', name), *args], env=env,
                                capture_output=True, text=True, timeout=120)
        return result.returncode, result.stdout, result.stderr

    code, listed, _ = tool('node', 'list')
    assert code == 0 and listed == '/np/agent_node\n'     # the tool's own node is hidden
    assert tool('param', 'set', '/np/agent_node', 'mode', 'eval')[:2] == (
        0, 'Set parameter successful\n')
    code, _, refused = tool('param', 'set', '/np/agent_node', 'seed', '3')
    assert code == 1 and refused.startswith('Setting parameter failed: ')
    assert tool('param', 'get', '/np/agent_node', 'mode')[:2] == (0, 'String value is: eval\n')
    code, dumped, _ = tool('param', 'dump', '/np/agent_node')
    assert code == 0
    assert dumped.startswith('/np/agent_node:\n  ros__parameters:\n    algorithm: q_learning\n')
    assert '    mode: eval\n' in dumped and '    seed: 0\n' in dumped

    code, described, _ = tool('param', 'describe', '/np/agent_node', 'mode', 'seed')
    assert code == 0
    mode, seed = described.split('Parameter name: seed\n')
    assert mode.startswith('Parameter name: mode\n  Type: string\n  Description: ')
    assert mode.endswith('  Constraints:\n')
    assert seed.startswith('  Type: integer\n  Description: ')
    assert '  Constraints:\n    Min value: 0\n    Max value: 2147483647\n' in seed
    # A params file loads; a parameter the node is built from is refused, the rest is set.
    params_file = os.path.join(run_harness.log_dir, 'agent.yaml')
    with open(params_file, 'w') as stream:
        stream.write('/np/agent_node:\n  ros__parameters:\n    mode: train\n    seed: 4\n')
    code, loaded, refused = tool('param', 'load', '/np/agent_node', params_file)
    assert (code, loaded) == (1, 'Set parameter mode successful\n')
    assert refused.startswith('Set parameter seed failed: ')
    assert tool('param', 'get', '/np/agent_node', 'mode')[:2] == (0, 'String value is: train\n')
