"""Starting, watching and stopping node processes: the one launch helper every launcher of
the project uses (the demos, the experiments, the benchmark, the tests).

``ros2 run PKG EXE`` looks PKG up in the ament index (``AMENT_PREFIX_PATH``), takes its prefix
and runs ``<prefix>/lib/PKG/EXE``. :func:`resolve_executable` does exactly that, so what works
here works with ``ros2 run`` on a ROS 2 machine and the other way round.

    with Launch('log/demo') as launch:           # SIGTERM / SIGHUP unwind like Ctrl-C here
        env = launch.node('rl_env_node', 'env_node', namespace='/demo', parameters={...})
        ...
        launch.check_alive()                     # NodeExited with the log's tail
    # every process stopped (SIGINT, then SIGTERM, then SIGKILL), nothing left running

Every child runs in its own session (process group), so stopping it stops all it started, and
a terminal's Ctrl-C reaches only the launcher, which stops the children in reverse order.
"""
from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import yaml
from ament_index_python.packages import PackageNotFoundError, get_package_prefix

from rl_runtime.isolation import isolated_environment


class ExecutableNotFound(RuntimeError):
    pass


class NodeExited(RuntimeError):
    """A node of the launch ended on its own; ``log`` is the end of its output."""

    def __init__(self, name: str, code: int, log: str):
        super().__init__(f'{name} exited with {code}:\n{log}')
        self.name, self.code, self.log = name, code, log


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


def format_parameter(value) -> str:
    """A value as ``-p name:=VALUE`` takes it (YAML): strings are quoted so that '1', 'true'
    or '' stay strings."""
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(format_parameter(v) for v in value) + ']'
    if isinstance(value, str):
        return "'" + value.replace("'", "''") + "'"
    return repr(value) if isinstance(value, float) else str(value)


def ros_arguments(params_file: str | None = None, namespace: str | None = None,
                  parameters: dict | None = None, remaps: dict | None = None) -> list[str]:
    """``--ros-args ...`` for a params file, a namespace, parameters and remappings."""
    args = ['--ros-args']
    if params_file:
        args += ['--params-file', params_file]
    if namespace and namespace != '/':
        args += ['-r', f'__ns:={namespace}']
    for source, target in (remaps or {}).items():
        args += ['-r', f'{source}:={target}']
    for name, value in (parameters or {}).items():
        args += ['-p', f'{name}:={format_parameter(value)}']
    return args


def node_command(package: str, executable: str, *, params_file: str | None = None,
                 namespace: str | None = None, parameters: dict | None = None,
                 extra_ros_args: tuple[str, ...] = ()) -> list[str]:
    """``[exe, --ros-args, ...]`` as ``ros2 run PKG EXE --ros-args ...`` would run it."""
    return [resolve_executable(package, executable),
            *ros_arguments(params_file, namespace, parameters), *extra_ros_args]


def node_parameters(params_file: str, node: str) -> dict:
    """The ``ros__parameters`` a ROS params file gives node ``node`` (keys like
    ``/**/env_node`` or ``/ns/env_node`` match), as ``--params-file`` would apply them."""
    with open(params_file, encoding='utf-8') as f:
        document = yaml.safe_load(f) or {}
    for key, body in document.items():
        if key.rstrip('/').split('/')[-1] == node:
            return dict((body or {}).get('ros__parameters') or {})
    return {}


def launch_environment(base: dict | None = None) -> dict:
    """The environment children get: ``base`` (default: ours) kept on this machine unless
    the user chose otherwise (:func:`rl_runtime.isolation.isolated_environment`)."""
    return isolated_environment(base)


class NodeProcess:
    """One child process in its own process group, its output in ``log_path``."""

    def __init__(self, name: str, cmd: list[str], env: dict | None = None,
                 log_path: str | None = None, stdout=None, stderr=None, preexec_fn=None,
                 may_end: tuple[int, ...] = (), on_end=None):
        self.name = name
        self.cmd = cmd
        self.log_path = log_path
        # Exit codes with which this member may end on its own without failing the launch
        # (a recorder whose bag was cut short), and what to call, once, when it does.
        self.may_end = tuple(may_end)
        self.on_end = on_end
        self.end_reported = False
        log = open(log_path, 'w') if log_path else None
        self.popen = subprocess.Popen(cmd, env=env, stdout=log or stdout,
                                      stderr=log or stderr, stdin=subprocess.DEVNULL,
                                      start_new_session=True, preexec_fn=preexec_fn)
        if log is not None:
            log.close()   # the child holds its own descriptor

    @property
    def pid(self) -> int:
        return self.popen.pid

    def poll(self):
        return self.popen.poll()

    def wait(self, timeout: float | None = None):
        return self.popen.wait(timeout)

    def log(self, chars: int | None = None) -> str:
        if not self.log_path:
            return ''
        try:
            with open(self.log_path, errors='replace') as f:
                text = f.read()
        except OSError:
            return ''
        return text if chars is None else text[-chars:]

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


# The signals that stop a launch. The first raises KeyboardInterrupt; the ones after it are
# ignored until the process ends, so that a second Ctrl-C (or SIGTERM, SIGHUP) cannot cut the
# stop short and leave a node running, nor end the launcher with a traceback.
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)


def _stopping(signum, frame):
    pass


def ignore_stop_signals() -> None:
    """From now on the stop signals change nothing (the process is stopping)."""
    for sig in STOP_SIGNALS:
        signal.signal(sig, _stopping)


def _interrupt(signum, frame):
    ignore_stop_signals()
    raise KeyboardInterrupt


class Launch:
    """Context manager owning node processes; everything is stopped on exit, also when the
    launcher gets SIGINT, SIGTERM or SIGHUP (turned into KeyboardInterrupt while the launch
    runs; STOP_SIGNALS), and no signal interrupts the stop."""

    def __init__(self, log_dir: str | None = None, env: dict | None = None):
        self.log_dir = log_dir
        if log_dir:
            os.makedirs(log_dir, exist_ok=True)
        self.env = launch_environment(env)
        self.processes: list[NodeProcess] = []
        self._before_stop: list = []
        self._previous_handlers = {}

    def start(self, name: str, cmd: list[str], **kwargs) -> NodeProcess:
        """Any command as a member of the launch (logs in log_dir/NAME.log)."""
        kwargs.setdefault('env', self.env)
        if self.log_dir and 'log_path' not in kwargs and 'stdout' not in kwargs:
            kwargs['log_path'] = os.path.join(self.log_dir, f'{name}.log')
        proc = NodeProcess(name, cmd, **kwargs)
        self.processes.append(proc)
        return proc

    def node(self, package: str, executable: str, name: str | None = None, *,
             params_file: str | None = None, namespace: str | None = None,
             parameters: dict | None = None, extra_ros_args: tuple[str, ...] = (),
             prefix: tuple[str, ...] = (), **kwargs) -> NodeProcess:
        """``ros2 run PACKAGE EXECUTABLE --ros-args ...`` as a member of the launch;
        ``prefix`` wraps the command (e.g. ``ip netns exec HOST``)."""
        cmd = node_command(package, executable, params_file=params_file, namespace=namespace,
                           parameters=parameters, extra_ros_args=extra_ros_args)
        return self.start(name or executable, [*prefix, *cmd], **kwargs)

    def failed(self) -> list[NodeProcess]:
        return [p for p in self.processes if p.poll() not in (None, 0, *p.may_end)]

    def check_alive(self, chars: int = 3000) -> None:
        """Raises :class:`NodeExited` for the first member that ended with an error (a code
        not in its ``may_end``); reports the others' ends first (:meth:`report_ended`)."""
        self.report_ended()
        for proc in self.failed():
            raise NodeExited(proc.name, proc.poll(), proc.log(chars))

    def report_ended(self) -> None:
        """Calls ``on_end(process)``, once, for each member that ended with a ``may_end``
        code."""
        for proc in self.processes:
            if proc.may_end and not proc.end_reported and proc.poll() in proc.may_end:
                proc.end_reported = True
                if proc.on_end is not None:
                    proc.on_end(proc)

    def before_stop(self, callback) -> None:
        """``callback()`` runs once, at the next :meth:`stop_all`, before any process is
        signalled (the last registered first): a graceful stop, such as a lifecycle
        shutdown. What it raises is reported; the processes are stopped all the same."""
        self._before_stop.append(callback)

    def stop_all(self, timeout: float = 5.0) -> dict[str, int]:
        callbacks, self._before_stop = self._before_stop, []
        try:
            for callback in reversed(callbacks):
                try:
                    callback()
                except Exception as exc:  # noqa: BLE001 - the signals stop the processes
                    print(f'launch: before stopping: {exc!r}', file=sys.stderr)
        finally:
            codes = {}
            for proc in reversed(self.processes):
                codes[proc.name] = proc.stop(timeout)
        return codes

    def __enter__(self):
        for sig in STOP_SIGNALS:
            self._previous_handlers[sig] = signal.signal(sig, _interrupt)
        return self

    def __exit__(self, *exc):
        stopped = any(signal.getsignal(sig) is _stopping for sig in STOP_SIGNALS)
        ignore_stop_signals()
        try:
            self.stop_all()
        finally:
            if not stopped:    # after a stop signal they stay ignored: the process ends
                for sig, handler in self._previous_handlers.items():
                    signal.signal(sig, handler)
        return False


def exit_on_stop(program: str, main, *args) -> int:
    """``main(*args)``; on Ctrl-C, SIGTERM or SIGHUP (a KeyboardInterrupt), one line and exit
    code 130, every process of a Launch already stopped, no traceback."""
    try:
        return main(*args)
    except KeyboardInterrupt:
        ignore_stop_signals()
        print(f'\n{program}: interrupted; all node processes stopped', file=sys.stderr)
        return 130


def launcher_main(program: str, body) -> int:
    """A launcher's ``main``: rclpy up (no rclpy signal handler: Launch turns the signals
    into KeyboardInterrupt), ``body()`` (:func:`exit_on_stop`), rclpy down whatever
    happened."""
    import rclpy
    from rclpy.signals import SignalHandlerOptions
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        return exit_on_stop(program, body)
    finally:
        rclpy.try_shutdown()


def wait_until(predicate, timeout: float, interval: float = 0.05) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(interval)
    return bool(predicate())
