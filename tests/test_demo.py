"""The main job end to end (short settings), the same run twice, and Ctrl-C, SIGTERM or SIGHUP
leaving nothing running."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def demo(env, *args, **kwargs):
    return subprocess.Popen([sys.executable, '-m', 'rl_bringup.demo', *args], env=env,
                            cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True, **kwargs)


def node_pids(namespace):
    out = subprocess.run(['pgrep', '-f', f'__ns:={namespace}'], capture_output=True, text=True)
    return [int(p) for p in out.stdout.split()]


def test_demo_trains_evaluates_and_stops_everything(ros_domain, tmp_path):
    """... and its bag, closed when the evaluation ended, sums up to what the demo printed."""
    ns = f'/demo_test_{os.getpid()}'
    bag = tmp_path / 'bag'
    proc = demo(ros_domain, '--namespace', ns, '--num-envs', '4', '--min-train-episodes', '300',
                '--tolerance', '1.0', '--patience', '1', '--eval-episodes', '100',
                '--log-dir', str(tmp_path), '--bag', str(bag))
    out, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, out
    assert 'optimal success probability 0.744' in out
    assert 'training stopped (converged) after' in out and 'Q-table (states x actions):' in out
    assert 'greedy success rate' in out and 'optimum (dynamic programming, 100 steps)  0.744' in out
    # Every process (the recorder last) stopped before the results and the in-process timing.
    stopped = out.index('stopped: agent_node (exit 0), env_node (exit 0), recorder (exit 0)')
    assert stopped < out.index('greedy success rate') < out.index('in one process with one env')
    assert node_pids(ns) == []

    rate, se, wins, episodes, per_env = re.search(
        r'greedy success rate +(\S+) ± (\S+) +\((\d+)/(\d+) episodes, the first (\d+) each',
        out).groups()
    trained = re.search(r'^training episodes +(\d+)', out, re.M).group(1)
    analysis = subprocess.run([sys.executable, '-m', 'rl_bag.bag_cli', 'analyze', str(bag), '-o',
                               str(tmp_path / 'out')], capture_output=True, text=True,
                              timeout=120)
    assert analysis.returncode == 0, analysis.stderr
    assert (f'Success rate:         {rate} ± {se} over {episodes} evaluation episodes, the '
            f'first {per_env} each of 4 envs started (the launcher\'s sample) ({wins} '
            'reached the goal') in analysis.stdout
    assert f' over all {trained} training episodes\n' in analysis.stdout


def run_of(out: str) -> str:
    """What a run decided and learned, without its timings."""
    stop = re.search(r'^training stopped .*$', out, re.M).group(0)
    table = out[out.index('Q-table (states x actions):'):out.index('greedy success rate')]
    rate = re.search(r'greedy success rate +\S+ ± \S+ +\(\d+/\d+ episodes', out).group(0)
    return '\n'.join([stop, table, rate])


def readme_excerpt() -> list[str]:
    """The lines of `make demo`'s output the README shows (after its ``demo excerpt`` mark)."""
    text = open(os.path.join(ROOT, 'README.md'), encoding='utf-8').read()
    block = text[text.index('<!-- demo excerpt -->'):].split('```')[1]
    return [line for line in block.splitlines() if line.strip()]


def recording_doc_excerpt() -> list[str]:
    """The lines of docs/recording.md's `make demo ARGS='--bag demo_doc'` excerpt that any
    seeded run prints: not those naming its bag, the elided ones, nor the two timed runs (the
    training steps counted when the first evaluation episode arrives vary with delivery)."""
    text = open(os.path.join(ROOT, 'docs', 'recording.md'), encoding='utf-8').read()
    command = "$ make demo ARGS='--bag demo_doc'\n"
    block = text[text.index(command) + len(command):].split('\n$ ')[0]
    return [line for line in block.splitlines() if line.strip() and 'demo_doc' not in line
            and '...' not in line
            and not line.startswith(('  in one process', '  through the nodes'))]


def without_timings(line: str) -> str:
    return re.sub(r'\d+(\.\d+)? (steps/s|s\b)', r'T \2', line)


def test_a_seeded_demo_is_the_same_run_every_time_and_the_readme_shows_it(ros_domain, tmp_path):
    """Training stops on episodes, not on time: two runs of `make demo`'s settings stop at the
    same episode with the same Q-table and evaluate the same episodes, and the excerpts of the
    README and of docs/recording.md are what such a run prints (its timings aside)."""
    runs, outputs = [], []
    for i, recording in enumerate((['--bag', str(tmp_path / 'bag')], ['--no-record'])):
        proc = demo(ros_domain, '--namespace', f'/demo_same_{os.getpid()}_{i}', *recording,
                    '--no-compare', '--log-dir', str(tmp_path / str(i)))
        out, _ = proc.communicate(timeout=600)
        assert proc.returncode == 0, out
        runs.append(run_of(out))
        outputs.append(out)
    assert runs[0] == runs[1]
    printed = {without_timings(line) for line in outputs[0].splitlines()}
    stale = [line for line in readme_excerpt() if without_timings(line) not in printed]
    assert not stale, f'README lines the demo no longer prints: {stale}\n{outputs[0]}'
    stale = [line for line in recording_doc_excerpt() if without_timings(line) not in printed]
    assert not stale, f'docs/recording.md lines the demo no longer prints: {stale}'


@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM, signal.SIGHUP],
                         ids=['ctrl_c', 'sigterm', 'sighup'])
def test_every_stop_signal_stops_every_process(ros_domain, tmp_path, stop):
    """Ctrl-C, and what `timeout`, CI, systemd (SIGTERM) and a closed terminal (SIGHUP) send."""
    ns = f'/demo_{stop.name.lower()}_{os.getpid()}'
    # One env: slow enough to be interrupted while training.
    proc = demo(ros_domain, '--namespace', ns, '--num-envs', '1', '--log-dir', str(tmp_path),
                '--bag', str(tmp_path / 'bag'))
    deadline = time.monotonic() + 120
    lines = []
    while time.monotonic() < deadline:
        line = proc.stdout.readline()
        lines.append(line)
        if 'episode' in line and 'success rate' in line:
            break
    assert len(node_pids(ns)) == 3, ''.join(lines)     # env, agent and the recorder
    proc.send_signal(stop)
    out, _ = proc.communicate(timeout=30)
    assert proc.returncode == 130, out
    assert 'all node processes stopped' in out
    assert node_pids(ns) == []
