"""A small Foxglove WebSocket client (Python ``websockets``): what the tests and the bench
use to watch a bridge as the Foxglove app would.

``python -m rl_viz.ws_client --port 8765 --seconds 10 state reward action`` subscribes to the
channels of those topics (the channels whose topic ends with ``/NAME``), says when each has
sent a message, then prints every second, as JSON, the messages a second received on each.
"""
from __future__ import annotations

import argparse
import asyncio
import json
import struct
import time

from websockets.asyncio.client import connect

from rl_viz.handshake import SDK_SUBPROTOCOL

MESSAGE_DATA = 0x01          # server binary opcode: subscription id (u32), log time (u64), data
SERVICE_CALL_RESPONSE = 0x03
SERVICE_CALL_REQUEST = 0x02  # client binary opcode


async def open_client(port: int, deadline: float, subprotocol: str = SDK_SUBPROTOCOL,
                      alive=lambda: True):
    """Connects once the server listens (retrying until ``deadline`` or while ``alive()``);
    returns the socket and the server's serverInfo."""
    while True:
        try:
            ws = await connect(f'ws://127.0.0.1:{port}', subprotocols=[subprotocol],
                               max_size=None, close_timeout=1.0)
            break
        except OSError:
            if time.monotonic() > deadline or not alive():
                raise
            await asyncio.sleep(0.2)
    assert ws.subprotocol == subprotocol, ws.subprotocol
    info = json.loads(await asyncio.wait_for(ws.recv(), deadline - time.monotonic()))
    return ws, info


async def read_until(ws, done, deadline: float, on_json=lambda body: None,
                     on_binary=lambda data: None):
    """Reads messages, handing each to its callback, until ``done()`` holds."""
    while not done():
        message = await asyncio.wait_for(ws.recv(), max(0.01, deadline - time.monotonic()))
        if isinstance(message, str):
            on_json(json.loads(message))
        else:
            on_binary(message)


class Watcher:
    """What one connection has seen: channels, services, status lines, parameter values,
    unadvertised channel ids, message payloads by subscription and the connection graph."""

    def __init__(self, ws):
        self.ws = ws
        self.channels: dict[str, dict] = {}         # topic -> advertised channel
        self.services: dict[str, dict] = {}         # name -> advertised service
        self.unadvertised: set[int] = set()
        self.statuses: list[dict] = []
        self.parameters: dict[str, list] = {}       # request id -> parameter list
        self.responses: dict[int, bytes] = {}       # call id -> response payload
        self.failures: dict[int, str] = {}          # call id -> failure message
        self.payloads: dict[int, list[bytes]] = {}  # subscription id -> payloads
        self.subscriptions: dict[int, str] = {}     # subscription id -> topic
        self.next_subscription = 1
        # The connection graph as updated so far: topic -> publisher node names, topic ->
        # subscriber node names, service -> provider node names.
        self.graph: tuple[dict, dict, dict] = ({}, {}, {})

    def on_json(self, body: dict) -> None:
        op = body.get('op')
        if op == 'advertise':
            self.channels.update({c['topic']: c for c in body['channels']})
        elif op == 'unadvertise':
            self.unadvertised.update(body['channelIds'])
            self.channels = {t: c for t, c in self.channels.items()
                             if c['id'] not in self.unadvertised}
        elif op == 'advertiseServices':
            self.services.update({s['name']: s for s in body['services']})
        elif op == 'unadvertiseServices':
            self.services = {n: s for n, s in self.services.items()
                             if s['id'] not in body['serviceIds']}
        elif op == 'status':
            self.statuses.append(body)
        elif op == 'parameterValues':
            self.parameters.setdefault(body.get('id') or '', []).extend(body['parameters'])
        elif op == 'serviceCallFailure':
            self.failures[body['callId']] = body['message']
        elif op == 'connectionGraphUpdate':
            published, subscribed, provided = self.graph
            published.update({t['name']: t['publisherIds'] for t in body['publishedTopics']})
            subscribed.update({t['name']: t['subscriberIds'] for t in body['subscribedTopics']})
            provided.update({s['name']: s['providerIds'] for s in body['advertisedServices']})
            for topic in body['removedTopics']:
                published.pop(topic, None)
                subscribed.pop(topic, None)
            for service in body['removedServices']:
                provided.pop(service, None)

    def on_binary(self, data: bytes) -> None:
        if data[0] == MESSAGE_DATA:
            subscription, _ = struct.unpack_from('<IQ', data, 1)
            self.payloads.setdefault(subscription, []).append(data[13:])
        elif data[0] == SERVICE_CALL_RESPONSE:
            _, call_id, length = struct.unpack_from('<III', data, 1)
            self.responses[call_id] = data[13 + length:]

    async def read_until(self, done, deadline: float) -> None:
        await read_until(self.ws, done, deadline, self.on_json, self.on_binary)

    async def subscribe(self, topics: list[str]) -> dict[str, int]:
        """Subscribes to the topics' channels; returns topic -> subscription id."""
        ids = {}
        for topic in topics:
            ids[topic] = self.next_subscription
            self.subscriptions[self.next_subscription] = topic
            self.next_subscription += 1
        await self.ws.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': k, 'channelId': self.channels[t]['id']} for t, k in ids.items()]}))
        return ids

    def first_payload(self, topic: str) -> bytes | None:
        return next((self.payloads[k][0] for k, t in self.subscriptions.items()
                     if t == topic and self.payloads.get(k)), None)

    async def subscribe_and_receive(self, topics: list[str],
                                    deadline: float) -> dict[str, bytes]:
        """Subscribes to the topics' channels; returns the first payload of each."""
        def refused():
            return any('Unknown channel ID' in s['message'] for s in self.statuses)
        await self.subscribe(topics)
        while True:
            await self.read_until(lambda: all(self.first_payload(t) for t in topics)
                                  or refused(), deadline)
            missing = [t for t in topics if self.first_payload(t) is None]
            if not missing:
                return {t: self.first_payload(t) for t in topics}
            # foxglove-sdk 0.30.3 sends a new channel's advertise before it registers the
            # channel for the client: a subscribe sent at once may be refused. Ask again.
            self.statuses.clear()
            await self.subscribe(missing)

    async def call_service(self, name: str, call_id: int, payload: bytes,
                           encoding: str = 'cdr') -> None:
        service = self.services[name]
        await self.ws.send(struct.pack('<BIII', SERVICE_CALL_REQUEST, service['id'], call_id,
                                       len(encoding)) + encoding.encode() + payload)


def topics_ending(channels: dict[str, dict], names: list[str]) -> list[str]:
    return sorted(t for t in channels if t.rsplit('/', 1)[-1] in names)


async def watch(port: int, names: list[str], seconds: float, wait: float) -> None:
    """Subscribes to the named topics' channels; prints ``watching TOPICS`` once each sent a
    message, then, every second for ``seconds``, the messages a second received on each."""
    deadline = time.monotonic() + wait
    ws, _ = await open_client(port, deadline)
    async with ws:
        watcher = Watcher(ws)
        await watcher.read_until(lambda: len(topics_ending(watcher.channels, names))
                                 >= len(names), deadline)
        topics = topics_ending(watcher.channels, names)
        await watcher.subscribe_and_receive(topics, deadline)
        print(f'watching {" ".join(topics)}', flush=True)
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            before = {k: len(v) for k, v in watcher.payloads.items()}
            start = time.monotonic()
            second = start + 1.0
            try:
                await watcher.read_until(lambda: time.monotonic() >= second, second)
            except asyncio.TimeoutError:
                pass
            elapsed = time.monotonic() - start
            rates = {}
            for k, topic in watcher.subscriptions.items():
                received = len(watcher.payloads.get(k, [])) - before.get(k, 0)
                rates[topic] = rates.get(topic, 0.0) + received / elapsed
                watcher.payloads[k] = []
            print(json.dumps({'messages_per_s': rates}), flush=True)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog='ws_client', description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument('names', nargs='+', help='topic names (the last part) to subscribe to')
    p.add_argument('--port', type=int, default=8765)
    p.add_argument('--seconds', type=float, default=10.0, help='how long to watch')
    p.add_argument('--wait', type=float, default=60.0,
                   help='seconds to wait for the server and the channels')
    args = p.parse_args(argv)
    try:
        asyncio.run(watch(args.port, args.names, args.seconds, args.wait))
    except KeyboardInterrupt:   # how the bench stops it
        pass
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
