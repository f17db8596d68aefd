"""The bridge's listening socket: it checks each client's WebSocket handshake
(:mod:`rl_viz.handshake`) before the Foxglove SDK's server sees it, then relays the
connection's bytes both ways, untouched.

The SDK's server listens on a loopback port of its own (any free one); the front door listens
on the bridge's ``host``:``port``. A request it refuses gets an HTTP 400 with the reason and is
counted. Checks beyond the subprotocol plug in as ``checks``: callables that take the parsed
:class:`~rl_viz.handshake.Request` and raise :class:`~rl_viz.handshake.HandshakeError`.
"""
from __future__ import annotations

import socket
import threading
from collections import Counter
from typing import Callable, Iterable

from rl_viz.handshake import (HEAD_END, MAX_HEAD, HandshakeError, Request, choose_subprotocol,
                              client_head, parse_head, refusal, upstream_head)

RequestCheck = Callable[[Request], None]
HEAD_TIMEOUT = 10.0        # seconds a client (or the SDK) has to send its whole head
CHUNK = 65536


def listen(host: str, port: int) -> socket.socket:
    """A listening TCP socket on host:port (OSError / socket.gaierror as the OS says)."""
    family, kind, proto, _, address = socket.getaddrinfo(host, port, type=socket.SOCK_STREAM)[0]
    sock = socket.socket(family, kind, proto)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind(address)
        sock.listen(16)
    except OSError:
        sock.close()
        raise
    return sock


def read_head(sock: socket.socket) -> tuple[bytes, bytes]:
    """(head up to and with the blank line, the bytes after it) from a socket."""
    data = b''
    while HEAD_END not in data:
        if len(data) > MAX_HEAD:
            raise HandshakeError(f'request head longer than {MAX_HEAD} bytes')
        chunk = sock.recv(CHUNK)
        if not chunk:
            raise HandshakeError('connection closed during the handshake')
        data += chunk
    end = data.index(HEAD_END) + len(HEAD_END)
    return data[:end], data[end:]


def pipe(source: socket.socket, sink: socket.socket) -> None:
    """Copies until source ends, then ends sink's writing side."""
    try:
        while chunk := source.recv(CHUNK):
            sink.sendall(chunk)
    except OSError:
        pass
    finally:
        try:
            sink.shutdown(socket.SHUT_WR)
        except OSError:
            pass


class FrontDoor:

    def __init__(self, host: str, port: int, upstream_port: int,
                 checks: Iterable[RequestCheck] = (),
                 on_refusal: Callable[[str], None] = lambda reason: None):
        self.sock = listen(host, port)
        self.port = self.sock.getsockname()[1]
        self.upstream = ('127.0.0.1', upstream_port)
        self.checks = list(checks)
        self.on_refusal = on_refusal
        self.accepted: Counter[str] = Counter()    # subprotocol -> connections
        self.refused: Counter[str] = Counter()     # reason -> connections
        self.lock = threading.Lock()
        self.open: set[socket.socket] = set()
        threading.Thread(target=self.accept_loop, name='front_door', daemon=True).start()

    def accept_loop(self) -> None:
        while True:
            try:
                client, _ = self.sock.accept()
            except OSError:
                return   # closed
            threading.Thread(target=self.serve, args=(client,), daemon=True).start()

    def serve(self, client: socket.socket) -> None:
        upstream = None
        try:
            self.track(client)
            client.settimeout(HEAD_TIMEOUT)
            try:
                head, rest = read_head(client)
                request = parse_head(head)
                chosen = choose_subprotocol(request)
                for check in self.checks:
                    check(request)
            except HandshakeError as exc:
                self.refuse(client, str(exc), exc.status)
                return
            upstream = socket.create_connection(self.upstream, timeout=HEAD_TIMEOUT)
            self.track(upstream)
            upstream.sendall(upstream_head(request) + rest)
            answer, early = read_head(upstream)
            client.sendall(client_head(answer, chosen) + early)
            with self.lock:
                self.accepted[chosen] += 1
            client.settimeout(None)
            upstream.settimeout(None)
            back = threading.Thread(target=pipe, args=(upstream, client), daemon=True)
            back.start()
            pipe(client, upstream)
            back.join()
        except (OSError, HandshakeError):
            pass   # a client or the server went away mid-handshake: nothing to relay
        finally:
            for sock in (client, upstream):
                if sock is not None:
                    self.untrack(sock)
                    sock.close()

    def refuse(self, client: socket.socket, reason: str, status: str) -> None:
        with self.lock:
            self.refused[reason] += 1
            first = self.refused[reason] == 1
        try:
            client.sendall(refusal(reason, status))
        except OSError:
            pass
        if first:
            self.on_refusal(reason)

    def track(self, sock: socket.socket) -> None:
        with self.lock:
            self.open.add(sock)

    def untrack(self, sock: socket.socket) -> None:
        with self.lock:
            self.open.discard(sock)

    def close(self) -> None:
        with self.lock:
            sockets = [self.sock, *self.open]
        for sock in sockets:   # shutdown wakes the threads blocked on them (close would not)
            try:
                sock.shutdown(socket.SHUT_RDWR)
            except OSError:
                pass
        self.sock.close()
