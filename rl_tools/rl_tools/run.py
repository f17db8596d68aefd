"""``run PKG EXE [ARGS...]``: what ``ros2 run`` does, for machines without ros2cli."""
from __future__ import annotations

import os
import sys

from rl_runtime.launching import ExecutableNotFound, resolve_executable

USAGE = 'usage: run PACKAGE EXECUTABLE [--ros-args ...]'


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if argv[:1] in (['-h'], ['--help']):
        print(USAGE)
        return 0
    if len(argv) < 2:
        print(USAGE, file=sys.stderr)
        return 2
    try:
        path = resolve_executable(argv[0], argv[1])
    except ExecutableNotFound as exc:
        print(f'run: {exc}', file=sys.stderr)
        return 1
    os.execv(path, [path] + argv[2:])
    return 0  # not reached


if __name__ == '__main__':
    raise SystemExit(main())
