"""Calls to a node's control services from outside (a runtime parameter change, a ``reset``,
a ``release_env``): each one counted, refused while the node's ``lock_control`` is on, and
logged at WARN, never more than one line per LOG_PERIOD, so a flood of calls cannot flood
the log (docs/security.md). Pure: the node hands over each call's outcome and its logger's
``warn``.

Nobody is named: rclpy hands a parameter or service callback the request alone, not the
caller's identity (no writer GID, no node name), so a line says what was asked, not by whom.
"""
from __future__ import annotations

import time
from typing import Callable

LOCK_PARAMETER = 'lock_control'
# After a logged call, further calls within this many seconds are counted only; the next line
# (a call's, or the node's periodic flush) says how many there were.
LOG_PERIOD = 5.0


class ControlCalls:
    """The calls of one control service: ``counters`` has ``<counter>`` (accepted) and
    ``<counter>_refused``, cumulative; each line, given to ``warn``, starts with ``label``."""

    def __init__(self, counter: str, label: str, locked: bool, warn: Callable[[str], object],
                 period: float = LOG_PERIOD, clock: Callable[[], float] = time.monotonic):
        self.counter, self.label, self.locked, self.warn = counter, label, locked, warn
        self.period, self.clock = period, clock
        self.counters = {counter: 0, f'{counter}_refused': 0}
        self.logged_at = float('-inf')
        self.unlogged = {True: 0, False: 0}    # calls since the last line, by acceptance
        self.last = ''                         # what the last call not logged was

    def refusal(self) -> str | None:
        """Why a call is refused now (for the caller's answer), or None: accepted."""
        return f'{LOCK_PARAMETER} is on' if self.locked else None

    def called(self, accepted: bool, what: str) -> None:
        """Counts one call (``what``: what it asked and what came of it) and logs it, unless
        the last line is younger than the period."""
        self.counters[self.counter if accepted else f'{self.counter}_refused'] += 1
        if self.clock() - self.logged_at < self.period:
            self.unlogged[accepted] += 1
            self.last = what
        else:
            self.warn(self._line(what))

    def flush(self) -> None:
        """Logs the calls not logged yet, once the period since the last line is over (the
        node calls it periodically)."""
        if any(self.unlogged.values()) and self.clock() - self.logged_at >= self.period:
            self.warn(self._line(None))

    def _line(self, what: str | None) -> str:
        accepted, refused = self.unlogged[True], self.unlogged[False]
        more = f'{accepted + refused} more call(s) since the last line ({accepted} accepted, ' \
               f'{refused} refused; the last: {self.last})' if accepted + refused else ''
        self.unlogged = {True: 0, False: 0}
        self.logged_at = self.clock()
        if what is None:
            return f'{self.label}: {more}'
        return f'{self.label}: {what}' + (f'; {more}' if more else '')
