"""The main job end to end (short settings), and Ctrl-C leaving nothing running."""
import os
import signal
import subprocess
import sys
import time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def demo(env, *args, **kwargs):
    return subprocess.Popen([sys.executable, '-m', 'rl_bringup.demo', *args], env=env,
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kwargs)


def node_pids(namespace):
    out = subprocess.run(['pgrep', '-f', f'__ns:={namespace}'], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def test_demo_trains_evaluates_and_stops_everything(ros_domain, tmp_path):
    ns = f'/demo_test_{os.getpid()}'
    proc = demo(ros_domain, '--namespace', ns, '--min-train-episodes', '300',
                '--tolerance', '1.0', '--patience', '1', '--eval-episodes', '100',
                '--log-dir', str(tmp_path))
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    assert 'optimal success probability 0.744' in out
    assert 'converged after' in out and 'Q-table (states x actions):' in out
    assert 'greedy success rate' in out and 'optimum (dynamic programming, 100 steps)  0.744' in out
    assert 'stopped: agent_node (exit 0), env_node (exit 0)' in out
    assert node_pids(ns) == []


def test_ctrl_c_stops_every_process(ros_domain, tmp_path):
    ns = f'/demo_int_{os.getpid()}'
    proc = demo(ros_domain, '--namespace', ns, '--log-dir', str(tmp_path))
    deadline = time.monotonic() + 120
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if 'episode' in line and 'success rate' in line:
            break
    assert len(node_pids(ns)) == 3, ''.join(lines)     # env, agent and the recorder
    proc.send_signal(signal.SIGINT)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130, out
    assert 'all node processes stopped' in out
    assert node_pids(ns) == []
