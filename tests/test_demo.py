"""The main job end to end (short settings), the same run twice, and Ctrl-C, SIGTERM or SIGHUP
leaving nothing running."""
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from rl_bag.run_data import ACTION, load_run
from rl_msgs_py import codec
from rl_runtime.serialized import decode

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


def counted_steps(bag) -> tuple[int, int]:
    """The action rows of the bag (each (env, episode, step) once: an answer sent again is not
    a step) chosen in training and in evaluation mode: the agent switches within one message,
    whose answer is the first to hold a row of an evaluation episode (it starts the episode
    that follows the last one trained)."""
    run = load_run(str(bag))
    evaluation = {(int(e['env_index']), int(e['episode_id'])) for e in run.episodes
                  if e['evaluation']}
    seen, steps, switched = set(), {False: 0, True: 0}, False
    for message in run.actions:
        batch = decode(message.data, run.topic(ACTION).type, codec.decode_action)
        rows = set(zip(batch.env_index.tolist(), batch.episode_id.tolist(),
                       batch.step_id.tolist()))
        switched = switched or any(row[:2] in evaluation for row in rows)
        steps[switched] += len(rows - seen)
        seen |= rows
    return steps[False], steps[True]


def assert_the_printed_steps_are_the_bags(out: str, analysis: str, bag, num_envs: int):
    """The env steps the demo prints are the agent's count of its actions in each mode, and
    so the bag's: exactly for training (over when the demo prints it); for evaluation, the
    bag's count goes on to the stop, and its last diagnostics' count is the bag's exactly."""
    printed = {m.group(1): (int(m.group(3)), m.group(2)) for m in re.finditer(
        r'^  (training|evaluation) +((\d+) env steps in \S+ s of stepping, \d+ steps/s)',
        out, re.M)}
    train, evaluation = counted_steps(bag)
    assert printed['training'][0] == train, (printed, train, evaluation)
    assert 0 < printed['evaluation'][0] <= evaluation
    run = load_run(str(bag))
    final = {mode: run.agent_stepping(mode) for mode in ('train', 'eval')}
    assert (final['train'].steps, final['eval'].steps) == (train, evaluation)
    # The rate printed is those steps over those seconds (training's do not change after it).
    assert printed['training'][1] == final['train'].text()
    assert f'training {final["train"].text()}; evaluation {final["eval"].text()}' in analysis
    # Every env step the bag's rewards carry is one of the agent's actions; each env has at
    # most one action it had not taken when the nodes stopped.
    assert train + evaluation - num_envs <= run.env_steps.steps <= train + evaluation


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
