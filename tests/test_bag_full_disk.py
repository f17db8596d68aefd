"""A full disk stops nothing else: the recorder, its disk full mid-run, closes its bag (readable
without recover), says so in one line and exits 74, and the run goes on without it, as the
demo runs it; the agent's checkpoints, on another full disk, fail, are logged once and counted,
and training goes on. Needs root (two small tmpfs); skipped otherwise."""
import os
import subprocess

import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader

from rl_bag.launch import Recording
from rl_bag.metadata import BagMetadata
from rl_runtime.run_launch import AGENT_STATUS, RunDescription, start_run

NS = '/full'
AFTER_CUT = 100     # training episodes the run must go on for once the bag is cut


@pytest.fixture
def small_disks(tmp_path):
    """mount(name, size): a directory on its own tmpfs of ``size``; unmounted at the end."""
    if os.geteuid() != 0:
        pytest.skip('mounting a small tmpfs needs root')
    mounted = []

    def mount(name: str, size: str):
        path = tmp_path / name
        path.mkdir()
        done = subprocess.run(['mount', '-t', 'tmpfs', '-o', f'size={size}', 'tmpfs',
                               str(path)], capture_output=True, text=True)
        if done.returncode != 0:
            pytest.skip(f'mount -t tmpfs is not permitted here: {done.stderr.strip()}')
        mounted.append(path)
        return path
    try:
        yield mount
    finally:
        for path in mounted:
            subprocess.run(['umount', '-l', str(path)], check=False)


def fill(directory) -> None:
    with open(directory / 'filler', 'wb', buffering=0) as f:
        try:
            while True:
                f.write(b'\0' * 4096)
        except OSError:
            pass


def test_a_full_disk_cuts_the_bag_and_the_checkpoints_but_not_the_run(small_disks,
                                                                       run_harness, tmp_path):
    # The recorder's 1 MiB reserve plus a little: full within seconds of the run.
    bags = small_disks('bags', '1200k')
    checkpoints = small_disks('checkpoints', '64k')
    fill(checkpoints)
    recording = Recording(str(bags), name='cut', namespace=NS, ready_dir=str(tmp_path))
    monitor = run_harness.monitor(NS)
    ended = []
    start_run(run_harness.launch, monitor, RunDescription(
        NS, {'seed': 3}, {'seed': 3, 'train_episodes': 100000,
                          'save_path': str(checkpoints / 'agent.npz'),
                          'checkpoint_every': 20, 'epsilon_decay': 0.99},
        recording=recording, on_recorder_end=ended.append))
    recorder, env, agent = run_harness.processes

    def alive(predicate):
        def check() -> bool:
            run_harness.launch.check_alive()    # any other end fails the test here
            return predicate()
        return check
    assert monitor.spin_until(alive(lambda: recorder.poll() is not None), 120)
    at_cut = len(monitor.training_episodes())
    assert monitor.spin_until(alive(lambda: len(monitor.training_episodes()) >= at_cut + AFTER_CUT),
                              120)
    assert recorder.poll() == 74 and ended == [recorder]
    assert env.poll() is None and agent.poll() is None

    said = recorder.log()
    assert 'Traceback' not in said
    line = [x for x in said.splitlines() if x.startswith('recorder: ')]
    assert len(line) == 1 and 'No space left on device' in line[0] \
        and 'closed the bag after its last whole chunk' in line[0], said
    metadata = BagMetadata.read(recording.bag_dir)
    with AnyReader([bags / 'cut']) as reader:
        assert reader.message_count == metadata.message_count > 0
    with open(bags / 'cut' / 'cut_0.mcap', 'rb') as f:
        reader = make_reader(f)
        assert reader.get_summary().statistics.message_count == metadata.message_count
        assert sum(1 for _ in reader.iter_messages()) == metadata.message_count

    assert monitor.spin_until(
        lambda: monitor.status(AGENT_STATUS).get('checkpoint_failures', 0) >= 2, 10)
    errors = [x for x in agent.log().splitlines() if 'not written' in x]
    assert len(errors) == 1 and 'ERROR' in errors[0] and 'No space left' in errors[0]
    assert not os.path.exists(checkpoints / 'agent.npz')
    assert os.listdir(checkpoints) == ['filler']   # no temporary file left
    print(f'FULL DISK: {metadata.message_count} messages kept in the cut bag; '
          f'{monitor.status(AGENT_STATUS)["checkpoint_failures"]} checkpoints refused; '
          f'cut after {at_cut} training episodes, '
          f'{len(monitor.training_episodes()) - at_cut} since')
