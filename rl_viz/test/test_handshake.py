"""The bridge's front door: which subprotocols it accepts, what the SDK and the client are told,
and what a refused client reads."""
import pytest

from rl_viz.handshake import (LEGACY_SUBPROTOCOL, SDK_SUBPROTOCOL, HandshakeError,
                              choose_subprotocol, client_head, parse_head, refusal, upstream_head)


def request(*protocol_headers: str) -> bytes:
    lines = ['GET / HTTP/1.1', 'Host: localhost:8765', 'Upgrade: websocket',
             'Connection: Upgrade', 'Sec-WebSocket-Key: dGhlIHNhbXBsZSBub25jZQ==',
             'Sec-WebSocket-Version: 13', 'Origin: http://localhost:8080']
    lines += [f'Sec-WebSocket-Protocol: {p}' for p in protocol_headers]
    return ('\r\n'.join(lines) + '\r\n\r\n').encode()


@pytest.mark.parametrize('offer,chosen', [
    (['foxglove.sdk.v1'], SDK_SUBPROTOCOL),
    (['foxglove.websocket.v1'], LEGACY_SUBPROTOCOL),       # @foxglove/ws-protocol's default
    (['foxglove.websocket.v1, foxglove.sdk.v1'], SDK_SUBPROTOCOL),
    (['foxglove.websocket.v1', 'foxglove.sdk.v1'], SDK_SUBPROTOCOL),   # two header lines
])
def test_either_subprotocol_is_accepted_the_sdks_preferred(offer, chosen):
    assert choose_subprotocol(parse_head(request(*offer))) == chosen


@pytest.mark.parametrize('offer,named', [([], 'none'), (['foxglove.websocket.v2'],
                                                         'foxglove.websocket.v2')])
def test_another_offer_is_refused_naming_what_is_supported(offer, named):
    with pytest.raises(HandshakeError) as refused:
        choose_subprotocol(parse_head(request(*offer)))
    reason = str(refused.value)
    assert 'foxglove.sdk.v1 or foxglove.websocket.v1' in reason and f'offered {named}' in reason
    answer = refusal(reason).decode()
    head, body = answer.split('\r\n\r\n', 1)
    assert head.startswith('HTTP/1.1 400 Bad Request')
    assert f'Content-Length: {len(body.encode())}' in head and body == reason + '\n'


def test_the_sdk_is_offered_its_own_name_and_the_client_gets_back_the_one_it_offered():
    parsed = parse_head(request('foxglove.websocket.v1'))
    upstream = upstream_head(parsed).decode()
    assert upstream.count('Sec-WebSocket-Protocol') == 1
    assert 'Sec-WebSocket-Protocol: foxglove.sdk.v1\r\n\r\n' in upstream
    assert 'Origin: http://localhost:8080' in upstream and upstream.startswith('GET / HTTP/1.1')
    answer = (b'HTTP/1.1 101 Switching Protocols\r\nUpgrade: websocket\r\n'
              b'sec-websocket-protocol: foxglove.sdk.v1\r\nSec-WebSocket-Accept: x\r\n\r\n')
    back = client_head(answer, LEGACY_SUBPROTOCOL)
    assert back == answer.replace(b'sec-websocket-protocol: foxglove.sdk.v1',
                                  b'Sec-WebSocket-Protocol: foxglove.websocket.v1')


@pytest.mark.parametrize('head,reason', [
    (b'POST / HTTP/1.1\r\n\r\n', 'not a WebSocket request'),
    (b'GET / HTTP/1.1\r\nHost: x\r\n\r\n', 'no "Upgrade: websocket"'),
    (b'GET / HTTP/1.1\r\nUpgrade websocket\r\n\r\n', 'malformed header line'),
])
def test_what_is_no_websocket_request_is_refused(head, reason):
    with pytest.raises(HandshakeError, match=reason):
        parse_head(head)
