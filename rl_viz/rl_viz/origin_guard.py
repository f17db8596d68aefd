"""The Foxglove bridge's Origin check: a WebSocket handshake from a web page whose ``Origin``
is not allowed is refused (``403 Forbidden``) at the front door (:mod:`rl_viz.front_door`),
before it reaches the SDK's server.

A browser sends the page's origin with every WebSocket handshake, and lets any page open a
WebSocket to ``127.0.0.1``: without a check, any web page open in the user's browser could read
the run. A request without ``Origin`` is not a browser's (scripts, ``websockets`` clients):
served.
"""
from __future__ import annotations

from typing import Iterable

from rl_viz.handshake import HandshakeError, Request

FORBIDDEN = '403 Forbidden'


def normalized(origin: str) -> str:
    return origin.strip().rstrip('/').lower()


def origin_allowed(origin: str | None, allowed: frozenset[str]) -> bool:
    """Whether a handshake with this ``Origin`` header (None: none sent) is served."""
    return origin is None or normalized(origin) in allowed


def origin_check(allowed: Iterable[str]):
    """A front-door check: refuses a request whose Origin is not one of ``allowed``."""
    allowed = frozenset(normalized(o) for o in allowed)

    def check(request: Request) -> None:
        origins = request.values('origin')
        origin = origins[0] if origins else None
        if not origin_allowed(origin, allowed):
            raise HandshakeError(f'a WebSocket handshake from origin {origin!r}: not in '
                                 f'allowed_origins', status=FORBIDDEN)
    return check
