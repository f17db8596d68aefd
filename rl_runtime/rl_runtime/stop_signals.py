"""A stop signal sent to ``make`` reaches the program its recipe runs.

GNU make forwards SIGTERM to its recipes but not SIGINT or SIGHUP: it expects a terminal to
have sent those to the whole process group. Sent to make's PID alone (``kill -INT <pid>``, a
supervisor, a test), make waits in its signal handler for the recipe to end, and a run goes
on. :func:`follow_make` (called by ``rl_runtime.isolation``, which every make target's command
goes through) forks a watcher that, while make handles SIGINT or SIGHUP (the signal is then
in make's blocked mask, ``/proc/<pid>/status`` ``SigBlk``), sends it once to the program,
unless the watcher got it too (it went to the process group: the program got it as well). If
make vanishes, the program gets SIGHUP, as from a closed terminal. The watcher ends with the
program.
"""
from __future__ import annotations

import os
import signal
import time

# What make handles without forwarding it; SIGTERM it forwards itself.
FORWARDED = (signal.SIGINT, signal.SIGHUP)
SHELLS = ('sh', 'bash', 'dash')
POLL_SECONDS = 0.1


def _status(pid: int) -> dict[str, str] | None:
    try:
        with open(f'/proc/{pid}/status') as f:
            return dict(line.split(':\t', 1) for line in f.read().splitlines() if ':\t' in line)
    except OSError:
        return None


def make_parent(pid: int) -> int | None:
    """The make process ``pid`` was started by (through at most a few shells), or None."""
    for _ in range(4):
        status = _status(pid)
        if status is None:
            return None
        ppid = int(status.get('PPid', '0'))
        parent = _status(ppid) if ppid > 1 else None
        if parent is None:
            return None
        name = parent.get('Name', '').strip()
        if name in ('make', 'gmake'):
            return ppid
        if name not in SHELLS:
            return None
        pid = ppid
    return None


def handling(make_status: dict[str, str]) -> list[int]:
    """The FORWARDED signals make is handling (blocked while its handler runs)."""
    blocked = int(make_status.get('SigBlk', '0'), 16)
    return [sig for sig in FORWARDED if blocked & (1 << (sig - 1))]


def follow_make() -> None:
    """If this process runs under make, fork the watcher (module docstring) and return."""
    make = make_parent(os.getpid())
    if make is None:
        return
    program = os.getpid()
    if os.fork():
        return
    try:
        _watch(make, program)
    finally:
        os._exit(0)


def _watch(make: int, program: int) -> None:
    got = set()
    for sig in (*FORWARDED, signal.SIGTERM):
        signal.signal(sig, lambda signum, frame: got.add(signum))
    devnull = os.open(os.devnull, os.O_RDWR)
    for fd in (0, 1, 2):
        os.dup2(devnull, fd)     # hold no pipe of make's or the program's open
    os.closerange(3, 1024)
    sent = False
    while os.getppid() == program:
        status = _status(make)
        if not sent:
            signals = [signal.SIGHUP] if status is None else handling(status)
            for sig in signals:
                if sig not in got and signal.SIGTERM not in got:
                    os.kill(program, sig)
                sent = True
        time.sleep(POLL_SECONDS)
