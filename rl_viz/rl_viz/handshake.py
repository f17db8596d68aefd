"""The WebSocket opening handshake of the bridge's front door. Pure: bytes in, bytes out.

The Foxglove SDK's server accepts only the subprotocol ``foxglove.sdk.v1`` and answers any
other offer with HTTP 400 "Missing expected sec-websocket-protocol header". Clients older than
the SDK -- ``@foxglove/ws-protocol``'s default, Foxglove Studio and Lichtblick builds, the ROS
``foxglove_bridge`` before 3.x's clients -- offer only ``foxglove.websocket.v1``. Both names
denote the same messages for everything this bridge sends and accepts (serverInfo, status,
advertise, unadvertise, message data, parameters, services): the SDK's protocol is the
Foxglove WebSocket protocol v1, renamed, with additions (playback control, a schema table in
``foxglove.sdk.v1.1``) that a server uses only when it declares them. So the front door
accepts either, hands the SDK ``foxglove.sdk.v1`` and answers the client with the name it
offered; any other offer gets an HTTP 400 saying what is supported.
"""
from __future__ import annotations

from dataclasses import dataclass, field

SDK_SUBPROTOCOL = 'foxglove.sdk.v1'
LEGACY_SUBPROTOCOL = 'foxglove.websocket.v1'
# In order of preference.
SUPPORTED_SUBPROTOCOLS = (SDK_SUBPROTOCOL, LEGACY_SUBPROTOCOL)
PROTOCOL_HEADER = 'sec-websocket-protocol'
HEAD_END = b'\r\n\r\n'
MAX_HEAD = 16384              # bytes of request line and headers a client may send


class HandshakeError(ValueError):
    """A request the front door refuses; ``str()`` is the reason sent back to the client with
    the HTTP ``status``."""

    def __init__(self, reason: str, status: str = '400 Bad Request'):
        super().__init__(reason)
        self.status = status


@dataclass
class Request:
    request_line: str
    headers: list[tuple[str, str]] = field(default_factory=list)   # (name, value), as sent

    def values(self, name: str) -> list[str]:
        return [v for k, v in self.headers if k.lower() == name]

    def offered_subprotocols(self) -> list[str]:
        return [p.strip() for v in self.values(PROTOCOL_HEADER) for p in v.split(',')
                if p.strip()]


def parse_head(head: bytes) -> Request:
    """The request line and headers of an HTTP request head (up to the blank line)."""
    try:
        text = head.decode('latin-1')
    except UnicodeDecodeError:   # pragma: no cover - latin-1 decodes any byte
        raise HandshakeError('the request is not HTTP') from None
    lines = text.split('\r\n')
    if not lines or not lines[0].startswith('GET ') or not lines[0].endswith(' HTTP/1.1'):
        raise HandshakeError('not a WebSocket request (expected "GET ... HTTP/1.1")')
    request = Request(lines[0])
    for line in lines[1:]:
        if not line:
            continue
        name, sep, value = line.partition(':')
        if not sep:
            raise HandshakeError(f'malformed header line {line[:80]!r}')
        request.headers.append((name.strip(), value.strip()))
    if 'websocket' not in ' '.join(request.values('upgrade')).lower():
        raise HandshakeError('not a WebSocket upgrade (no "Upgrade: websocket" header)')
    return request


def choose_subprotocol(request: Request) -> str:
    """The supported subprotocol the client prefers the most of those we prefer, or a
    HandshakeError naming what is supported."""
    offered = request.offered_subprotocols()
    for name in SUPPORTED_SUBPROTOCOLS:
        if name in offered:
            return name
    raise HandshakeError(
        f'this Foxglove bridge speaks the Foxglove WebSocket protocol with subprotocol '
        f'{" or ".join(SUPPORTED_SUBPROTOCOLS)}; the client offered '
        f'{", ".join(offered) if offered else "none"}')


def upstream_head(request: Request) -> bytes:
    """The request for the SDK's server: the same, offering ``foxglove.sdk.v1`` only."""
    lines = [request.request_line] + [f'{k}: {v}' for k, v in request.headers
                                      if k.lower() != PROTOCOL_HEADER]
    lines.append(f'Sec-WebSocket-Protocol: {SDK_SUBPROTOCOL}')
    return ('\r\n'.join(lines) + '\r\n\r\n').encode('latin-1')


def client_head(response: bytes, chosen: str) -> bytes:
    """The SDK's answer with the subprotocol the client was granted (it must be one it
    offered, or the client fails the connection)."""
    lines = response.decode('latin-1').split('\r\n')
    out = [line if not line.lower().startswith(PROTOCOL_HEADER + ':')
           else f'Sec-WebSocket-Protocol: {chosen}' for line in lines]
    return '\r\n'.join(out).encode('latin-1')


def refusal(reason: str, status: str = '400 Bad Request') -> bytes:
    body = f'{reason}\n'.encode('utf-8')
    return (f'HTTP/1.1 {status}\r\nContent-Type: text/plain; charset=utf-8\r\n'
            f'Content-Length: {len(body)}\r\nConnection: close\r\n\r\n').encode('latin-1') + body
