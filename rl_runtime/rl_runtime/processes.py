"""Starting and stopping node processes, resolved the way ``ros2 run`` resolves them.

``ros2 run PKG EXE`` looks PKG up in the ament index (``AMENT_PREFIX_PATH``), takes its prefix
and runs ``<prefix>/lib/PKG/EXE``. :func:`resolve_executable` does exactly that, so what works
here works with ``ros2 run`` on a ROS 2 machine and the other way round.
"""
from __future__ import annotations

import os
import signal
import subprocess
import time

from ament_index_python.packages import PackageNotFoundError, get_package_prefix


class ExecutableNotFound(RuntimeError):
    pass


def resolve_executable(package: str, executable: str) -> str:
    try:
        prefix = get_package_prefix(package)
    except (PackageNotFoundError, ValueError) as exc:
        raise ExecutableNotFound(f"package '{package}' not found in the ament index "
                                 f"(AMENT_PREFIX_PATH): {exc}") from None
    path = os.path.join(prefix, 'lib', package, executable)
    if not (os.path.isfile(path) and os.access(path, os.X_OK)):
        raise ExecutableNotFound(f"no executable '{executable}' in {os.path.dirname(path)}")
    return path


def node_command(package: str, executable: str, *, params_file: str | None = None,
                 namespace: str | None = None, parameters: dict | None = None,
                 extra_ros_args: tuple[str, ...] = ()) -> list[str]:
    """``[exe, --ros-args, ...]`` as ``ros2 run PKG EXE --ros-args ...`` would run it."""
    cmd = [resolve_executable(package, executable), '--ros-args']
    if params_file:
        cmd += ['--params-file', params_file]
    if namespace:
        cmd += ['-r', f'__ns:={namespace}']
    for name, value in (parameters or {}).items():
        cmd += ['-p', f'{name}:={format_parameter(value)}']
    return cmd + list(extra_ros_args)


def format_parameter(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(format_parameter(v) for v in value) + ']'
    return str(value)


class NodeProcess:
    """One child process in its own process group, so stopping it stops all it started."""

    def __init__(self, name: str, cmd: list[str], env: dict | None = None,
                 stdout=None, stderr=None):
        self.name = name
        self.cmd = cmd
        self.popen = subprocess.Popen(cmd, env=env, stdout=stdout, stderr=stderr,
                                      stdin=subprocess.DEVNULL, start_new_session=True)

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self):
        return self.popen.poll()

    def wait(self, timeout: float | None = None):
        return self.popen.wait(timeout)

    def stop(self, timeout: float = 5.0) -> int:
        """SIGINT (a node's Ctrl-C), then SIGTERM, then SIGKILL; returns the exit code."""
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGKILL):
            if self.popen.poll() is not None:
                break
            try:
                os.killpg(self.popen.pid, sig)
            except ProcessLookupError:
                break
            try:
                self.popen.wait(timeout)
            except subprocess.TimeoutExpired:
                continue
        code = self.popen.wait()
        # Reap anything the child left behind in its group.
        try:
            os.killpg(self.popen.pid, signal.SIGKILL)
        except (ProcessLookupError, PermissionError):
            pass
        return code


class ProcessGroup:
    """Context manager owning several node processes; everything is stopped on exit."""

    def __init__(self):
        self.processes: list[NodeProcess] = []

    def start(self, name: str, cmd: list[str], **kwargs) -> NodeProcess:
        proc = NodeProcess(name, cmd, **kwargs)
        self.processes.append(proc)
        return proc

    def failed(self) -> list[NodeProcess]:
        return [p for p in self.processes if p.poll() not in (None, 0)]

    def stop_all(self, timeout: float = 5.0) -> dict[str, int]:
        codes = {}
        for proc in reversed(self.processes):
            codes[proc.name] = proc.stop(timeout)
        return codes

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.stop_all()
        return False


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
