"""What the make watcher reads (rl_runtime.stop_signals, no ROS)."""
import signal
import subprocess
import sys

from rl_runtime.stop_signals import handling


def test_the_signal_make_is_handling_is_the_one_in_its_blocked_mask():
    assert handling({'SigBlk': '0000000000010000'}) == []          # SIGCHLD only: waiting
    assert handling({'SigBlk': '0000000000010002'}) == [signal.SIGINT]
    assert handling({'SigBlk': '0000000000010001'}) == [signal.SIGHUP]
    assert handling({'SigBlk': '0000000000004000'}) == []          # SIGTERM: make forwards it


def test_a_process_started_by_make_through_a_shell_finds_it(tmp_path):
    (tmp_path / 'Makefile').write_text(
        't:\n\t@sh -c \'"$(PY)" -c "import os; from rl_runtime.stop_signals import '
        'make_parent; print(make_parent(os.getpid()))"; true\'\n')
    make = subprocess.Popen(['make', '-s', '-C', str(tmp_path), 't', f'PY={sys.executable}'],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    out, err = make.communicate(timeout=60)
    assert make.returncode == 0, err
    assert out.split() == [str(make.pid)]
