"""Every stop stops everything: SIGINT, SIGTERM or SIGHUP, once or twice in quick succession,
sent to make's PID or to its whole process group, while a make target's node processes run,
leaves no process of the run and no traceback, for every make target (``demo`` of every
``DEMO``, ``bench``, ``play --loop``, ``bandits``) and the launchers they start.

Each case starts ``make TARGET`` in a session of its own (its process group is make's PID),
waits until the target's node processes are up, signals, and then requires every process that
carries the case's marker in its environment (everything the target started, also a process
left behind and adopted by init) gone within STOP_BOUND seconds, and no ``Traceback`` in the
target's output or its nodes' logs.

Each case costs the start of a target (seconds of CPU), so the suite runs each target once
with the signal, its recipient and its repetition rotating (:func:`cases`);
``RL_STOP_MATRIX=signals`` runs each target with each signal, ``RL_STOP_MATRIX=full`` every
target with every pattern."""
from __future__ import annotations

import os
import signal
import subprocess
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MARKER = 'RL_STOP_SIGNAL_CASE'
STOP_BOUND = 30.0
UP_TIMEOUT = 120.0

# target name -> (make arguments, its Python processes (the program and its nodes) once it
# runs). {tmp} is the case's folder.
TARGETS = {
    'demo': (['demo', 'ARGS=--log-dir {tmp} --bag {tmp}/bag --num-envs 1'], 4),
    'demo_q_network': (['demo', 'DEMO=q_network', 'ARGS=--log-dir {tmp} --bag {tmp}/bag'], 4),
    'demo_value_iteration': (['demo', 'DEMO=value_iteration',
                              'ARGS=--log-dir {tmp} --bag {tmp}/bag'], 4),
    'demo_policy_iteration': (['demo', 'DEMO=policy_iteration',
                               'ARGS=--log-dir {tmp} --bag {tmp}/bag'], 4),
    'demo_bandit': (['demo', 'DEMO=bandit', 'ARGS=--log-dir {tmp} --bag {tmp}/bag'], 4),
    'demo_a3c': (['demo', 'DEMO=a3c', 'ARGS=--log-dir {tmp} --workers 2'], 6),
    'bench': (['bench', 'ARGS=--quick --out {tmp}/bench.json --doc='], 2),
    'play': (['play', 'BAG=bags/sample', 'ARGS=--loop'], 1),
    'bandits': (['bandits', 'ARGS=--out {tmp} --runs 2 --horizon 200 --node-seeds 2 --quiet'],
                3),
}
SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)
PATTERNS = [(sig, times, to) for sig in SIGNALS for times in (1, 2) for to in ('make', 'group')]


def cases():
    """Each target once, the pattern rotating: each signal on three targets, each time with
    another recipient or repetition, the double signals on five. RL_STOP_MATRIX=signals: each
    target with each signal; full: every target with every pattern."""
    matrix = os.environ.get('RL_STOP_MATRIX', '')
    if matrix == 'full':
        return [(t, *p) for t in TARGETS for p in PATTERNS]
    combos = [(2, 'make'), (2, 'group'), (1, 'make'), (1, 'group')]
    if matrix == 'signals':
        return [(t, sig, *combos[(i + k) % 4]) for i, t in enumerate(TARGETS)
                for k, sig in enumerate(SIGNALS)]
    return [(t, SIGNALS[i % 3], *combos[i % 4]) for i, t in enumerate(TARGETS)]


def case_id(case) -> str:
    target, sig, times, to = case
    return f'{target}-{sig.name}{"x2" if times == 2 else ""}-to_{to}'


def marked_pids(marker: str) -> list[int]:
    """Every live process whose environment holds MARKER=marker."""
    needle = f'{MARKER}={marker}'.encode()
    found = []
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/environ', 'rb') as f:
                environ = f.read().split(b'\0')
            with open(f'/proc/{entry}/stat', 'rb') as f:
                state = f.read().rsplit(b')', 1)[1].split()[0]
        except OSError:
            continue
        if needle in environ and state != b'Z':
            found.append(int(entry))
    return found


def _cmdline(pid: int) -> bytes:
    with open(f'/proc/{pid}/cmdline', 'rb') as f:
        return f.read()


def _parent(pid: int) -> int:
    with open(f'/proc/{pid}/stat', 'rb') as f:
        return int(f.read().rsplit(b')', 1)[1].split()[1])


def started_pythons(pids: list[int]) -> int | None:
    """How many of ``pids`` are Python programs (the make watcher of rl_runtime.stop_signals
    aside: forked by isolation before it runs the program, it keeps isolation's command line
    and has the program, a Python process, as its parent; a program isolation runs in its
    own process has make or a shell), or None while one of them has no socket yet: a node
    has one once its DDS participant exists, after its imports (a signal during its imports
    ends it with Python's KeyboardInterrupt traceback, before any code of ours)."""
    count = 0
    for pid in pids:
        try:
            cmd = _cmdline(pid).split(b'\0')
            if b'python' not in cmd[0] or (b'rl_runtime.isolation' in cmd
                                           and b'python' in _cmdline(_parent(pid)).split(
                                               b'\0')[0]):
                continue
            fds = [os.readlink(f'/proc/{pid}/fd/{fd}') for fd in os.listdir(f'/proc/{pid}/fd')]
        except OSError:
            continue
        if not any(fd.startswith('socket:') for fd in fds):
            return None
        count += 1
    return count


def signal_state(pid: int) -> str:
    """The signal masks of /proc/PID/status (what a stop that did not arrive needs)."""
    try:
        with open(f'/proc/{pid}/status') as f:
            return ' '.join(line.replace(':\t', '=') for line in f.read().splitlines()
                            if line.startswith(('State', 'Sig', 'ShdPnd')))
    except OSError as exc:
        return f'gone ({exc.strerror})'


def describe(pids: list[int]) -> list[str]:
    out = []
    for pid in pids:
        try:
            with open(f'/proc/{pid}/cmdline', 'rb') as f:
                out.append(f'{pid}: {f.read().replace(b"\0", b" ").decode()[:160]}')
        except OSError:
            pass
    return out


@pytest.mark.parametrize('case', cases(), ids=case_id)
def test_a_stop_signal_leaves_nothing_running(ros_domain, tmp_path, case):
    target, sig, times, to = case
    make_args, up = TARGETS[target]
    marker = f'{os.getpid()}_{tmp_path.name}'
    env = dict(ros_domain, **{MARKER: marker})
    output = tmp_path / 'output.txt'
    with open(output, 'w') as out:
        # make keeps ignoring a signal it was started with ignored (as a shell's background
        # job is, SIGINT and SIGQUIT), and so would every test runner's child: these cases
        # are about a make that handles them.
        make = subprocess.Popen(['env', '--default-signal=INT,QUIT,HUP', 'make',
                                 '--no-print-directory',
                                 *[a.format(tmp=tmp_path) for a in make_args]],
                                cwd=ROOT, env=env, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, start_new_session=True)
    try:
        deadline = time.monotonic() + UP_TIMEOUT
        while time.monotonic() < deadline:
            assert make.poll() is None, output.read_text()
            if (started_pythons(marked_pids(marker)) or 0) >= up:
                break
            time.sleep(0.1)
        else:
            pytest.fail(f'{target} not up within {UP_TIMEOUT:.0f} s: '
                        f'{describe(marked_pids(marker))}\n{output.read_text()}')
        running = describe(marked_pids(marker))
        started = time.monotonic()
        for k in range(times):
            if k:
                time.sleep(0.5)
            if to == 'make':
                os.kill(make.pid, sig)
            else:
                os.killpg(make.pid, sig)
        left = marked_pids(marker)
        while left and time.monotonic() - started < STOP_BOUND:
            time.sleep(0.1)
            left = marked_pids(marker)
        stopped_in = time.monotonic() - started
        assert not left, (f'left running {stopped_in:.1f} s after the signal: '
                          f'{describe(left)}\nwere running: {running}\n'
                          f'make: {signal_state(make.pid)}\n{output.read_text()}')
        make.wait(10)
    finally:
        for pid in marked_pids(marker):
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        if make.poll() is None:
            make.kill()
            make.wait()
    print(f'STOP {case_id(case)}: everything stopped within {stopped_in:.1f} s, make exit '
          f'{make.returncode}')
    texts = {'output': output.read_text()}
    for path in tmp_path.rglob('*.log'):
        texts[str(path.relative_to(tmp_path))] = path.read_text(errors='replace')
    tracebacks = {name: text[text.index('Traceback'):][:2000]
                  for name, text in texts.items() if 'Traceback' in text}
    assert not tracebacks, tracebacks
