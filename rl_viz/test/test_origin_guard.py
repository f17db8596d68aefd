"""The bridge's Origin check, without ROS: the rule, and the front door refusing a foreign
origin with 403 before any server sees it."""
import socket

import pytest

from rl_viz.front_door import FrontDoor
from rl_viz.handshake import HandshakeError, parse_head
from rl_viz.origin_guard import origin_allowed, origin_check

HEAD = ('GET / HTTP/1.1\r\nHost: x\r\nUpgrade: websocket\r\nConnection: Upgrade\r\n'
        'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==\r\nSec-WebSocket-Version: 13\r\n'
        'Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n{origin}\r\n')


def test_only_allowed_origins_and_requests_without_one_are_served():
    allowed = frozenset({'https://app.foxglove.dev'})
    assert origin_allowed(None, allowed)
    assert origin_allowed('https://app.foxglove.dev/', allowed)
    assert origin_allowed('HTTPS://APP.FOXGLOVE.DEV', allowed)
    assert not origin_allowed('https://app.foxglove.dev.evil.example', allowed)
    assert not origin_allowed('null', allowed)
    assert not origin_allowed('http://localhost:8080', frozenset())
    check = origin_check(['https://ok.example'])
    check(parse_head(HEAD.format(origin='Origin: https://ok.example\r\n').encode()))
    check(parse_head(HEAD.format(origin='').encode()))
    with pytest.raises(HandshakeError) as refused:
        check(parse_head(HEAD.format(origin='origin: https://evil.example\r\n').encode()))
    assert refused.value.status == '403 Forbidden' and 'evil.example' in str(refused.value)


def test_the_front_door_refuses_a_foreign_origin_with_403_before_the_server():
    refusals = []
    upstream = socket.create_server(('127.0.0.1', 0))    # never reached
    door = FrontDoor('127.0.0.1', 0, upstream.getsockname()[1],
                     checks=[origin_check(['https://ok.example'])], on_refusal=refusals.append)
    try:
        with socket.create_connection(('127.0.0.1', door.port), timeout=5) as s:
            s.sendall(HEAD.format(origin='Origin: https://evil.example\r\n').encode())
            answer = b''
            while data := s.recv(4096):
                answer += data
        assert answer.startswith(b'HTTP/1.1 403 Forbidden')
        assert len(refusals) == 1 and 'evil.example' in refusals[0]
        upstream.settimeout(0.2)
        with pytest.raises(socket.timeout):
            upstream.accept()
    finally:
        door.close()
        upstream.close()
