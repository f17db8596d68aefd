"""The main job end to end (short settings), the same run twice, and Ctrl-C, SIGTERM or SIGHUP
leaving nothing running."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from rl_bag.reader import Bag
from rl_bag.run_data import ACTION, load_run
from rl_msgs_py import codec
from rl_runtime.run_launch import AGENT_STATUS
from rl_runtime.serialized import decode
from rl_runtime.stepping import Stepping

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
    assert_the_printed_steps_are_the_bags(out, analysis.stdout, bag, num_envs=4)


def counted_steps(run) -> list[tuple[int, int, int]]:
    """(publish time, training steps, evaluation steps) after each action message of the bag:
    its rows each (env, episode, step) once (an answer sent again is not a step), by the mode
    they were chosen in. The agent switches within one message, whose answer is the first to
    hold a row of an evaluation episode (it starts the episode after the last one trained)."""
    evaluation = {(int(e['env_index']), int(e['episode_id'])) for e in run.episodes
                  if e['evaluation']}
    seen, steps, switched, counts = set(), {False: 0, True: 0}, False, []
    for message in run.actions:
        batch = decode(message.data, run.topic(ACTION).type, codec.decode_action)
        rows = set(zip(batch.env_index.tolist(), batch.episode_id.tolist(),
                       batch.step_id.tolist()))
        switched = switched or any(row[:2] in evaluation for row in rows)
        steps[switched] += len(rows - seen)
        seen |= rows
        counts.append((message.publish_time, steps[False], steps[True]))
    return counts


def agent_diagnostics(bag) -> list[tuple[int, Stepping, Stepping]]:
    """(publish time, training count, evaluation count) of every agent diagnostics message."""
    out = []
    for message in Bag(str(bag)).messages():
        if message.topic.endswith('/diagnostics'):
            statuses = decode(message.data, 'diagnostic_msgs/msg/DiagnosticArray',
                              codec.decode_diagnostics)
            out += [(message.publish_time, Stepping.of(values, 'train'),
                     Stepping.of(values, 'eval'))
                    for name, values in statuses.items() if name.endswith(AGENT_STATUS)]
    return out


def assert_the_printed_steps_are_the_bags(out: str, analysis: str, bag, num_envs: int):
    """The env steps the demo prints are the agent's count of its actions in each mode, and
    so the bag's: at every diagnostics message of the agent, its counts are the action rows of
    each mode it had published by then (the same process stamps both), and the demo printed
    those of one of them."""
    printed = dict(re.findall(
        r'^  (training|evaluation) +(\d+ env steps in \S+ s of stepping, \d+ steps/s)',
        out, re.M))
    run = load_run(str(bag))
    counts = counted_steps(run)
    diagnostics = agent_diagnostics(bag)
    for stamp, train, evaluation in diagnostics:
        before = [c for c in counts if c[0] < stamp]
        assert (train.steps, evaluation.steps) == (before[-1][1:] if before else (0, 0))
    assert any(printed == {'training': train.text(), 'evaluation': evaluation.text()}
               for _, train, evaluation in diagnostics), (printed, diagnostics[-3:])
    # Its last one (sent as it stopped) counts every action of the bag; analyze prints it.
    _, train, evaluation = diagnostics[-1]
    assert (train.steps, evaluation.steps) == counts[-1][1:]
    assert f'training {train.text()}; evaluation {evaluation.text()}' in analysis
    # Every env step the bag's rewards carry is one of the agent's actions; each env has at
    # most one action it had not taken when the nodes stopped.
    steps = train.steps + evaluation.steps
    assert steps - num_envs <= run.env_steps.steps <= steps


def run_of(out: str) -> str:
    """What a run decided and learned, without its timings."""
    stop = re.search(r'^training stopped .*$', out, re.M).group(0)
    table = out[out.index('Q-table (states x actions):'):out.index('greedy success rate')]
    rate = re.search(r'greedy success rate +\S+ ± \S+ +\(\d+/\d+ episodes', out).group(0)
    return '\n'.join([stop, table, rate])


# The evaluation's steps run to a diagnostics message after the sample: their count varies
# from run to run (training's does not).
EVALUATION_STEPS = '  evaluation  '


def readme_excerpt() -> list[str]:
    """The lines of `make demo`'s output the README shows (after its ``demo excerpt`` mark)."""
    text = open(os.path.join(ROOT, 'README.md'), encoding='utf-8').read()
    block = text[text.index('<!-- demo excerpt -->'):].split('```')[1]
    return [line for line in block.splitlines()
            if line.strip() and not line.startswith(EVALUATION_STEPS)]


def recording_doc_excerpt() -> list[str]:
    """The lines of docs/recording.md's `make demo ARGS='--bag demo_doc'` excerpt that any
    seeded run prints: not those naming its bag, the elided ones, nor the two timed runs (the
    training steps counted when the first evaluation episode arrives vary with delivery)."""
    text = open(os.path.join(ROOT, 'docs', 'recording.md'), encoding='utf-8').read()
    command = "$ make demo ARGS='--bag demo_doc'\n"
    block = text[text.index(command) + len(command):].split('\n$ ')[0]
    return [line for line in block.splitlines() if line.strip() and 'demo_doc' not in line
            and '...' not in line and not line.startswith(EVALUATION_STEPS)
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
