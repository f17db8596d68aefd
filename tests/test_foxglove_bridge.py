"""The Foxglove bridge, end to end: a node publishes a state-like batch and a latched
MarkerArray in a namespace; a WebSocket client speaking the Foxglove protocol sees the channels
advertised with their ros2msg schemas, subscribes and decodes the CDR payloads with rclpy."""
from __future__ import annotations

import asyncio
import json
import socket
import struct
import subprocess
import threading
import time

import numpy as np
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.serialization import deserialize_message
from std_msgs.msg import Float64MultiArray
from visualization_msgs.msg import MarkerArray
from websockets.asyncio.client import connect

from rl_msgs_py import codec, contract
from rl_msgs_py.view_codec import encode_policy_markers, inspect_policy_markers
from rl_runtime.launching import node_command

SUBPROTOCOL = 'foxglove.sdk.v1'
NAMESPACE = '/viztest'
LAKE = ('SFFF', 'FHFH', 'FFFH', 'HFFG')
RIGHT = 2
MESSAGE_DATA = 0x01  # binary opcode: subscription id (u32), log time (u64), payload
DEADLINE = 60.0


def free_port() -> int:
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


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
        self.node.create_timer(0.1, self.publish_state)
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def publish_state(self):
        self.state_pub.publish(codec.encode_state(codec.make_state_batch(
            [0, 1], 0, self.step, [[5.0], [6.0]])))
        self.step += 1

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


async def open_client(port: int, deadline: float, bridge):
    """Connects once the bridge listens; returns the socket and its serverInfo."""
    while True:
        try:
            ws = await connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                               max_size=None)
            break
        except OSError:
            if time.monotonic() > deadline or bridge.poll() is not None:
                raise
            await asyncio.sleep(0.2)
    assert ws.subprotocol == SUBPROTOCOL
    info = json.loads(await asyncio.wait_for(ws.recv(), deadline - time.monotonic()))
    return ws, info


async def wait_for_channels(ws, topics: set[str], deadline: float) -> dict[str, dict]:
    """Reads advertise messages until every topic has a channel (new topics are advertised
    as the bridge discovers them)."""
    channels = {}
    while not topics <= set(channels):
        message = await asyncio.wait_for(ws.recv(), deadline - time.monotonic())
        if isinstance(message, str):
            body = json.loads(message)
            if body['op'] == 'advertise':
                channels.update({c['topic']: c for c in body['channels']})
    return channels


async def subscribe_and_receive(ws, channels: dict[str, dict], topics: list[str],
                                deadline: float) -> dict[str, bytes]:
    """Subscribes to the topics' channels and returns the first payload of each."""
    subscriptions = {k + 1: topic for k, topic in enumerate(topics)}
    request = json.dumps({'op': 'subscribe', 'subscriptions': [
        {'id': k, 'channelId': channels[topic]['id']} for k, topic in subscriptions.items()]})
    await ws.send(request)
    payloads = {}
    while len(payloads) < len(subscriptions):
        message = await asyncio.wait_for(ws.recv(), deadline - time.monotonic())
        if isinstance(message, bytes) and message[0] == MESSAGE_DATA:
            subscription_id, _log_time = struct.unpack_from('<IQ', message, 1)
            payloads.setdefault(subscriptions[subscription_id], message[13:])
        elif isinstance(message, str) and 'Unknown channel ID' in message:
            # foxglove-sdk 0.30.3 sends a new channel's advertise before it registers the
            # channel for the client: a subscribe sent at once may be refused. Ask again.
            await ws.send(request)
    return payloads


async def watch(port: int, bridge) -> tuple[dict, dict, dict, dict]:
    deadline = time.monotonic() + DEADLINE
    state, markers = f'{NAMESPACE}/state', f'{NAMESPACE}/policy_markers'
    ws, info = await open_client(port, deadline, bridge)
    async with ws:
        channels = await wait_for_channels(ws, {state, markers}, deadline)
        payloads = await subscribe_and_receive(ws, channels, [state, markers], deadline)
        # A second client, once the bridge already subscribed to the latched topic for the
        # first one, still gets its history.
        late, _ = await open_client(port, deadline, bridge)
        async with late:
            late_channels = await wait_for_channels(late, {markers}, deadline)
            late_payloads = await subscribe_and_receive(late, late_channels, [markers],
                                                        deadline)
    return info, channels, payloads, late_payloads


def test_a_foxglove_client_sees_advertises_subscribes_and_decodes(run_harness, publisher):
    port = free_port()
    bridge = run_harness.start_node('rl_viz', 'foxglove_bridge', namespace=NAMESPACE,
                                    parameters={'port': port})
    info, channels, payloads, late_payloads = asyncio.run(watch(port, bridge))

    assert info['op'] == 'serverInfo'
    print(f'serverInfo: name {info["name"]!r}, metadata {info["metadata"]}')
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
          f'policy_markers {len(markers.markers)} markers, state 14 -> RIGHT '
          f'(also for the late client)')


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
    from websockets.exceptions import InvalidStatus
    port = free_port()
    bridge = run_harness.start_node('rl_viz', 'foxglove_bridge', namespace=NAMESPACE,
                                    parameters={'port': port,
                                                'allowed_origins': ['http://localhost:8080']})

    async def visit():
        deadline = time.monotonic() + DEADLINE
        ws, info = await open_client(port, deadline, bridge)      # no Origin: a local tool
        await ws.close()
        with pytest.raises(InvalidStatus) as refused:
            await connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                          origin='https://evil.example')
        allowed = await connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                origin='http://localhost:8080')
        async with allowed:
            served = json.loads(await asyncio.wait_for(allowed.recv(), DEADLINE))
        return info, refused.value.response.status_code, served
    info, status, served = asyncio.run(visit())
    assert info['op'] == 'serverInfo' and served['op'] == 'serverInfo'
    assert status == 403
    assert bridge.poll() is None
    run_harness.launch.stop_all()
    assert "refused a WebSocket handshake from origin 'https://evil.example'" in bridge.log()
