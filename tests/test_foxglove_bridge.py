"""The Foxglove bridge, end to end, with clients speaking the Foxglove WebSocket protocol
(rl_viz.ws_client): channels advertised with their ros2msg schemas, CDR payloads decoded with
rclpy, both subprotocols served and any other refused with a clear 400, a channel unadvertised
when its publisher dies under a watching client, a run's parameters and services reached from
the client and its connection graph read, and the bandit demo's view showing its arms."""
from __future__ import annotations

import asyncio
import json
import os
import re
import socket
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Float64MultiArray
from std_srvs.srv import Trigger
from visualization_msgs.msg import MarkerArray

from rl_bringup.bandit_demo import default_params_file as bandit_params_file
from rl_msgs_py import codec, contract
from rl_msgs_py.view_codec import (encode_policy_markers, inspect_bandit_markers,
                                   inspect_policy_markers)
from rl_runtime.launching import node_command
from rl_viz.handshake import LEGACY_SUBPROTOCOL, SDK_SUBPROTOCOL
from rl_viz.views import View
from rl_viz.ws_client import Watcher, open_client

NAMESPACE = '/viztest'
LAKE = ('SFFF', 'FHFH', 'FFFH', 'HFFG')
RIGHT = 2
DEADLINE = 60.0
DOCS = os.path.join(os.path.dirname(__file__), '..', 'docs')


def start_bridge(run_harness, namespace: str, **parameters):
    """(the bridge process, its port): it listens on a port it chose (port 0), read from its
    start-up line, so that a client never reaches another test run's server on a port that
    was free when asked."""
    bridge = run_harness.start_node('rl_viz', 'foxglove_bridge', namespace=namespace,
                                    parameters={'port': 0, **parameters})
    listening = re.compile(r'Foxglove bridge on ws://\S+:(\d+) for ')
    deadline = time.monotonic() + DEADLINE
    while not (found := listening.search(bridge.log())):
        assert bridge.poll() is None and time.monotonic() < deadline, bridge.log()
        time.sleep(0.1)
    return bridge, int(found.group(1))


class Publisher:
    """A state-like batch ten times a second, and the policy markers latched once."""

    def __init__(self):
        self.node = rclpy.create_node('viz_publisher', namespace=NAMESPACE)
        self.state_pub = self.node.create_publisher(
            Float64MultiArray, contract.TOPIC_STATE, contract.STREAM_QOS)
        self.markers_pub = self.node.create_publisher(
            MarkerArray, contract.TOPIC_POLICY_MARKERS, contract.LATCHED_QOS)
        q = np.zeros((16, 4))
        q[:, RIGHT] = 1.0
        self.markers_pub.publish(encode_policy_markers(LAKE, q))
        self.step = 0
        self.timer = self.node.create_timer(0.1, self.publish_state)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def publish_state(self):
        self.state_pub.publish(codec.encode_state(codec.make_state_batch(
            [0, 1], 0, self.step, [[5.0], [6.0]])))
        self.step += 1

    def stop_state(self):
        """The state publisher leaves (as when its node dies)."""
        self.node.destroy_timer(self.timer)
        self.node.destroy_publisher(self.state_pub)

    def close(self):
        self.executor.shutdown()
        self.thread.join(10)
        self.node.destroy_node()


@pytest.fixture
def publisher(ros_domain):
    rclpy.init()
    pub = Publisher()
    try:
        yield pub
    finally:
        pub.close()
        rclpy.try_shutdown()


async def connect(port: int, deadline: float, bridge, subprotocol: str = SDK_SUBPROTOCOL):
    ws, info = await open_client(port, deadline, subprotocol, alive=lambda: bridge.poll() is None)
    return Watcher(ws), info


def raw_handshake(port: int, subprotocol: str) -> str:
    """The bridge's whole answer to a WebSocket request offering one subprotocol."""
    with socket.create_connection(('127.0.0.1', port), timeout=10) as s:
        s.sendall((f'GET / HTTP/1.1\r\nHost: 127.0.0.1:{port}\r\nUpgrade: websocket\r\n'
                   f'Connection: Upgrade\r\nSec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\n'
                   f'Sec-WebSocket-Version: 13\r\nSec-WebSocket-Protocol: {subprotocol}\r\n\r\n'
                   ).encode())
        answer = b''
        while chunk := s.recv(4096):
            answer += chunk
    return answer.decode()


async def watch(port: int, bridge, publisher: Publisher):
    deadline = time.monotonic() + DEADLINE
    state, markers = f'{NAMESPACE}/state', f'{NAMESPACE}/policy_markers'
    watcher, info = await connect(port, deadline, bridge)
    async with watcher.ws:
        await watcher.read_until(lambda: {state, markers} <= set(watcher.channels), deadline)
        channels = dict(watcher.channels)
        payloads = await watcher.subscribe_and_receive([state, markers], deadline)
        # A second, older client (foxglove.websocket.v1), once the bridge already subscribed
        # to the latched topic for the first one, still gets its history.
        late, _ = await connect(port, deadline, bridge, LEGACY_SUBPROTOCOL)
        async with late.ws:
            await late.read_until(lambda: markers in late.channels, deadline)
            late_payloads = await late.subscribe_and_receive([markers], deadline)
        # The state publisher dies while the first client watches: its channel goes.
        publisher.stop_state()
        await watcher.read_until(lambda: channels[state]['id'] in watcher.unadvertised,
                                 deadline)
    return info, channels, payloads, late_payloads


def test_a_foxglove_client_sees_advertises_subscribes_and_decodes(run_harness, publisher):
    bridge, port = start_bridge(run_harness, NAMESPACE)
    info, channels, payloads, late_payloads = asyncio.run(watch(port, bridge, publisher))

    assert info['op'] == 'serverInfo'
    assert {'parameters', 'parametersSubscribe', 'services'} <= set(info['capabilities'])
    print(f'serverInfo: name {info["name"]!r}, capabilities {info["capabilities"]}')
    for topic, channel in sorted(channels.items()):
        print(f'advertise: {topic} [{channel["schemaName"]}] encoding {channel["encoding"]}, '
              f'schema {channel["schemaEncoding"]} ({len(channel["schema"])} characters)')
    state = channels[f'{NAMESPACE}/state']
    assert (state['encoding'], state['schemaName'], state['schemaEncoding']) == (
        'cdr', 'std_msgs/msg/Float64MultiArray', 'ros2msg')
    # The full definition, dependencies included, as rosbag2 stores it.
    assert 'float64[]         data' in state['schema']
    assert 'MSG: std_msgs/MultiArrayLayout' in state['schema']
    assert 'MSG: std_msgs/MultiArrayDimension' in state['schema']
    assert channels[f'{NAMESPACE}/policy_markers']['schemaName'] == \
        'visualization_msgs/msg/MarkerArray'
    assert not any(t.startswith('/rosout') or t.endswith('parameter_events') for t in channels)

    batch = codec.decode_state(deserialize_message(payloads[f'{NAMESPACE}/state'],
                                                   Float64MultiArray))
    assert batch.env_index.tolist() == [0, 1] and batch.observation.ravel().tolist() == [5, 6]
    for received in (payloads, late_payloads):
        markers = deserialize_message(received[f'{NAMESPACE}/policy_markers'], MarkerArray)
        assert inspect_policy_markers(markers, LAKE).greedy[14] == RIGHT
    print(f'decoded: state rows {batch.env_index.tolist()} step {batch.step_id.tolist()}; '
          f'policy_markers {len(markers.markers)} markers, state 14 -> RIGHT (also for the '
          f'late {LEGACY_SUBPROTOCOL} client); state unadvertised once its publisher left')

    # A client offering neither subprotocol is told what is supported.
    answer = raw_handshake(port, 'foxglove.websocket.v2')
    assert answer.startswith('HTTP/1.1 400'), answer
    assert f'subprotocol {SDK_SUBPROTOCOL} or {LEGACY_SUBPROTOCOL}' in answer, answer
    assert 'offered foxglove.websocket.v2' in answer, answer
    run_harness.launch.stop_all()
    assert 'refused a WebSocket client' in bridge.log()


async def control(port: int, bridge, ns: str) -> Watcher:
    """Reads the agent's mode, switches it to eval and back a bad value, calls the env's
    reset."""
    deadline = time.monotonic() + DEADLINE
    mode, reset = f'{ns}/agent_node.mode', f'{ns}/reset'
    watcher, _ = await connect(port, deadline, bridge)
    async with watcher.ws:
        # (both nodes known to the bridge: the env's service and the agent's)
        await watcher.read_until(lambda: reset in watcher.services
                                 and f'{ns}/agent_node/release_env' in watcher.services, deadline)
        await watcher.ws.send(json.dumps({'op': 'subscribeParameterUpdates',
                                          'parameterNames': [mode]}))
        await watcher.ws.send(json.dumps({'op': 'getParameters', 'parameterNames': [mode],
                                          'id': 'get'}))
        await watcher.read_until(lambda: 'get' in watcher.parameters, deadline)
        await watcher.ws.send(json.dumps({'op': 'getParameters', 'id': 'outside',
                                          'parameterNames': ['/elsewhere/agent_node.mode']}))
        await watcher.read_until(lambda: 'outside' in watcher.parameters, deadline)
        await watcher.ws.send(json.dumps({'op': 'setParameters', 'id': 'set', 'parameters': [
            {'name': mode, 'value': 'eval'}]}))
        await watcher.read_until(lambda: 'set' in watcher.parameters, deadline)
        await watcher.ws.send(json.dumps({'op': 'setParameters', 'id': 'bad', 'parameters': [
            {'name': mode, 'value': 'sideways'}]}))
        await watcher.read_until(lambda: 'bad' in watcher.parameters and watcher.statuses,
                                 deadline)
        await watcher.call_service(reset, 7, serialize_message(Trigger.Request()))
        await watcher.read_until(lambda: 7 in watcher.responses or 7 in watcher.failures,
                                 deadline)
        await watcher.ws.send(json.dumps({'op': 'subscribeConnectionGraph'}))
        await watcher.read_until(lambda: f'{ns}/action' in watcher.graph[1]
                                 and reset in watcher.graph[2], deadline)
    return watcher


def test_a_client_switches_mode_and_calls_reset(run_harness):
    ns = '/vizctl'
    run_harness.start_env(namespace=ns)
    run_harness.start_agent(namespace=ns)
    bridge, port = start_bridge(run_harness, ns)
    watcher = asyncio.run(control(port, bridge, ns))

    mode = f'{ns}/agent_node.mode'
    assert watcher.parameters['get'] == [{'name': mode, 'value': 'train'}]
    assert watcher.parameters['outside'] == []       # only the bridge's namespace is reached
    assert watcher.parameters['set'] == [{'name': mode, 'value': 'eval'}]
    # The agent refused the bad value: the client is told why, and the mode stays eval.
    assert watcher.parameters['bad'] == [{'name': mode, 'value': 'eval'}]
    assert any('sideways' in s['message'] and s['level'] == 1 for s in watcher.statuses)
    # Subscribed to mode: the change came as an update too (no id).
    assert {'name': mode, 'value': 'eval'} in watcher.parameters.get('', [])
    service = watcher.services[f'{ns}/reset']
    assert service['type'] == 'std_srvs/srv/Trigger'
    print(f'advertiseServices: {service}')
    assert 'bool success' in service['response']['schema']
    response = deserialize_message(watcher.responses[7], Trigger.Response)
    print(f'reset from the client: success {response.success}, {response.message!r}')
    assert response.success, response.message
    # The connection graph: who publishes, subscribes and serves what (the bridge left out).
    published, subscribed, provided = watcher.graph
    env, agent = f'{ns}/env_node', f'{ns}/agent_node'
    assert published[f'{ns}/state'] == [env] and subscribed[f'{ns}/state'] == [agent]
    assert published[f'{ns}/action'] == [agent] and subscribed[f'{ns}/action'] == [env]
    assert provided[f'{ns}/reset'] == [env]
    assert provided[f'{ns}/agent_node/release_env'] == [agent]


async def watch_layout_topics(port: int, bridge, topics: list[str]) -> dict[str, bytes]:
    deadline = time.monotonic() + DEADLINE
    watcher, _ = await connect(port, deadline, bridge)
    async with watcher.ws:
        await watcher.read_until(lambda: set(topics) <= set(watcher.channels), deadline)
        return await watcher.subscribe_and_receive(topics, deadline)


def test_the_bandit_demos_layout_shows_its_arms(run_harness):
    """The bandit demo's shipped layout names topics a bridge in /bandit_demo serves, and the
    bars it draws lie in the region its camera is centred on."""
    with open(os.path.join(DOCS, 'foxglove_layout_bandit.json'), encoding='utf-8') as f:
        layout = json.load(f)
    lake = next(item['content'] for item in layout['content']['items']
                if item['content'].get('panelType') == 'ThreeDee')
    topics = sorted(lake['config']['topics'])
    assert topics == ['/bandit_demo/bandit_markers']
    params = bandit_params_file()
    run_harness.start_env(namespace='/bandit_demo', params_file=params,
                          parameters={'horizon': 2000})
    run_harness.start_agent(namespace='/bandit_demo', params_file=params,
                            parameters={'algorithm': 'ucb1'})
    bridge, port = start_bridge(run_harness, '/bandit_demo')
    # The latched bars a new client gets first may be those of before the first pull: the
    # view is looked at again until it shows pulls.
    deadline = time.monotonic() + 60
    while True:
        payloads = asyncio.run(watch_layout_topics(port, bridge, topics))
        msg = deserialize_message(payloads['/bandit_demo/bandit_markers'], MarkerArray)
        view = inspect_bandit_markers(msg)
        if view.pulls.sum() > 0 or time.monotonic() > deadline:
            break
        time.sleep(0.5)
    assert len(view.estimates) == 10 and view.pulls.sum() > 0
    x0, y0, x1, y1 = View('/bandit_demo', 'bandit', 10).region()
    bars = [m for m in msg.markers if m.ns == 'arm_estimate']
    assert all(x0 <= m.pose.position.x <= x1 and y0 <= m.pose.position.y - m.scale.y / 2
               and m.pose.position.y + m.scale.y / 2 <= y1 for m in bars)
    print(f'bandit_markers through the bridge: {len(bars)} bars, pulls {view.pulls.tolist()}')


def test_bridge_refuses_a_port_in_use(ros_domain):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        cmd = node_command('rl_viz', 'foxglove_bridge',
                           parameters={'port': taken.getsockname()[1]})
        result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True,
                                timeout=60)
    assert result.returncode == 2, result.stderr
    assert "invalid parameter 'port'" in result.stderr
    assert 'Address already in use' in result.stderr


def test_bridge_refuses_a_host_it_cannot_resolve(ros_domain):
    cmd = node_command('rl_viz', 'foxglove_bridge', parameters={'host': 'no-such-host.invalid'})
    result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2 and "invalid parameter 'host'" in result.stderr, result.stderr


def test_a_web_page_of_an_origin_not_allowed_is_refused(run_harness, publisher):
    """Any page open in the user's browser may open a WebSocket to 127.0.0.1, and the browser
    says whose page it is (Origin): only allowed_origins and clients without one are served."""
    from websockets.asyncio.client import connect as ws_connect
    from websockets.exceptions import InvalidStatus
    bridge, port = start_bridge(run_harness, NAMESPACE,
                                allowed_origins=['http://localhost:8080'])

    async def visit():
        deadline = time.monotonic() + DEADLINE
        ws, info = await open_client(port, deadline, SDK_SUBPROTOCOL,   # no Origin: a local tool
                                      alive=lambda: bridge.poll() is None)
        await ws.close()
        with pytest.raises(InvalidStatus) as refused:
            await ws_connect(f'ws://127.0.0.1:{port}', subprotocols=[SDK_SUBPROTOCOL],
                             origin='https://evil.example')
        allowed = await ws_connect(f'ws://127.0.0.1:{port}', subprotocols=[SDK_SUBPROTOCOL],
                                   origin='http://localhost:8080')
        async with allowed:
            served = json.loads(await asyncio.wait_for(allowed.recv(), DEADLINE))
        return info, refused.value.response.status_code, served
    info, status, served = asyncio.run(visit())
    assert info['op'] == 'serverInfo' and served['op'] == 'serverInfo'
    assert status == 403
    assert bridge.poll() is None
    run_harness.launch.stop_all()
    assert "refused a WebSocket client: a WebSocket handshake from origin " \
        "'https://evil.example': not in allowed_origins" in bridge.log()
