"""The Foxglove bridge's front door: a WebSocket handshake from a web page whose ``Origin``
is not allowed is refused before it reaches the server.

A browser sends the page's origin with every WebSocket handshake, and lets any page open a
WebSocket to ``127.0.0.1``: without a check, any web page open in the user's browser could read
the run. The Foxglove SDK's server has no hook for it, so the bridge serves the SDK on a loopback
port of its own and listens on the public one here: each connection's HTTP upgrade request is
read, a request whose ``Origin`` header is not on the allow-list gets ``403 Forbidden``, and the
others are passed to the SDK byte for byte (both directions, until either side closes). A
request without ``Origin`` is not a browser's (scripts, ``websockets`` clients): served.
"""
from __future__ import annotations

import socket
import threading

# The most an upgrade request may take before it is refused (a WebSocket one is a few hundred
# bytes), and the seconds it may take to arrive.
MAX_REQUEST_BYTES = 16384
REQUEST_SECONDS = 5.0
FORBIDDEN = b'HTTP/1.1 403 Forbidden\r\nContent-Length: 0\r\nConnection: close\r\n\r\n'


def normalized(origin: str) -> str:
    return origin.strip().rstrip('/').lower()


def origin_allowed(origin: str | None, allowed: frozenset[str]) -> bool:
    """Whether a handshake with this ``Origin`` header (None: none sent) is served."""
    return origin is None or normalized(origin) in allowed


def request_origin(request: bytes) -> str | None:
    """The ``Origin`` header of an HTTP request's head, or None."""
    for line in request.split(b'\r\n')[1:]:
        name, _, value = line.partition(b':')
        if name.strip().lower() == b'origin':
            return value.decode('latin-1').strip()
    return None


class OriginGuard:
    """Listens on ``host:port`` and passes allowed connections to ``127.0.0.1:backend_port``.
    ``on_refused(origin)`` is called (from the guard's threads) for each one refused."""

    def __init__(self, host: str, port: int, backend_port: int, allowed, on_refused):
        self.allowed = frozenset(normalized(o) for o in allowed)
        self.backend_port = backend_port
        self.on_refused = on_refused
        self.refused = 0
        self.listener = socket.create_server((host, port))
        self.port = self.listener.getsockname()[1]
        self.closing = False
        threading.Thread(target=self._accept, name='origin_guard', daemon=True).start()

    def close(self) -> None:
        self.closing = True
        try:
            self.listener.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
        self.listener.close()

    def _accept(self) -> None:
        while not self.closing:
            try:
                client, _ = self.listener.accept()
            except OSError:
                return
            threading.Thread(target=self._serve, args=(client,), daemon=True).start()

    def _serve(self, client: socket.socket) -> None:
        with client:
            client.settimeout(REQUEST_SECONDS)
            request = b''
            try:
                while b'\r\n\r\n' not in request and len(request) < MAX_REQUEST_BYTES:
                    chunk = client.recv(4096)
                    if not chunk:
                        return
                    request += chunk
            except OSError:
                return
            origin = request_origin(request.split(b'\r\n\r\n', 1)[0])
            if b'\r\n\r\n' not in request or not origin_allowed(origin, self.allowed):
                self.refused += 1
                self.on_refused(origin)
                try:
                    client.sendall(FORBIDDEN)
                except OSError:
                    pass
                return
            client.settimeout(None)
            try:
                backend = socket.create_connection(('127.0.0.1', self.backend_port))
            except OSError:
                return
            with backend:
                backend.sendall(request)
                other = threading.Thread(target=_pipe, args=(backend, client), daemon=True)
                other.start()
                _pipe(client, backend)
                other.join()


def _pipe(source: socket.socket, sink: socket.socket) -> None:
    """Copies ``source`` to ``sink`` until ``source`` ends; then ends ``sink``'s side."""
    try:
        while True:
            data = source.recv(65536)
            if not data:
                break
            sink.sendall(data)
    except OSError:
        pass
    for sock in (sink, source):
        try:
            sock.shutdown(socket.SHUT_RDWR)
        except OSError:
            pass
