"""The bridge's Origin check, without ROS: the rule, and a guard in front of an echo server."""
import socket
import threading

from rl_viz.origin_guard import OriginGuard, origin_allowed, request_origin


def test_only_allowed_origins_and_requests_without_one_are_served():
    allowed = frozenset({'https://app.foxglove.dev'})
    assert origin_allowed(None, allowed)
    assert origin_allowed('https://app.foxglove.dev/', allowed)
    assert origin_allowed('HTTPS://APP.FOXGLOVE.DEV', allowed)
    assert not origin_allowed('https://app.foxglove.dev.evil.example', allowed)
    assert not origin_allowed('null', allowed)
    assert not origin_allowed('http://localhost:8080', frozenset())
    head = b'GET / HTTP/1.1\r\nHost: x\r\norigin: https://a.example\r\nUpgrade: websocket'
    assert request_origin(head) == 'https://a.example'
    assert request_origin(b'GET / HTTP/1.1\r\nHost: x') is None


def echo_server():
    server = socket.create_server(('127.0.0.1', 0))

    def serve():
        conn, _ = server.accept()
        with conn:
            while data := conn.recv(4096):
                conn.sendall(data)
    threading.Thread(target=serve, daemon=True).start()
    return server


def exchange(port: int, request: bytes) -> bytes:
    with socket.create_connection(('127.0.0.1', port), timeout=5) as s:
        s.sendall(request)
        s.shutdown(socket.SHUT_WR)
        out = b''
        while data := s.recv(4096):
            out += data
        return out


def test_the_guard_refuses_a_foreign_origin_and_passes_the_rest_byte_for_byte():
    backend = echo_server()
    refused = []
    guard = OriginGuard('127.0.0.1', 0, backend.getsockname()[1], ['https://ok.example'],
                        refused.append)
    try:
        bad = b'GET / HTTP/1.1\r\nOrigin: https://evil.example\r\n\r\n'
        assert exchange(guard.port, bad).startswith(b'HTTP/1.1 403 Forbidden')
        good = b'GET / HTTP/1.1\r\nOrigin: https://ok.example\r\n\r\nand then frames'
        assert exchange(guard.port, good) == good
        assert refused == ['https://evil.example'] and guard.refused == 1
    finally:
        guard.close()
        backend.close()
