"""Every way to stop stops the bag tools: SIGINT and SIGTERM, with and without --loop, also in a
process started with SIGINT ignored (a background job of a shell without job control)."""
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from rl_bag.launch import Recording, bag_command
from rl_bag.reader import Bag
from rl_runtime.launching import wait_until

SAMPLE = Path(__file__).resolve().parents[1] / 'bags' / 'sample'
# Generous: the tools stop in well under a second; this only bounds a hang.
STOP_LIMIT = 30


def ignore_sigint():
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def wait_for_line(log: Path, text: str, proc, timeout: float = 60) -> None:
    deadline = time.monotonic() + timeout
    while text not in log.read_text():
        assert proc.poll() is None, log.read_text()
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.05)


@pytest.mark.parametrize('loop', [False, True], ids=['once', 'loop'])
@pytest.mark.parametrize('stop', [signal.SIGINT, signal.SIGTERM], ids=['SIGINT', 'SIGTERM'])
@pytest.mark.parametrize('sigint_ignored', [False, True], ids=['', 'sigint-ignored'])
def test_the_player_stops_on_a_signal(ros_domain, tmp_path, loop, stop, sigint_ignored):
    log = tmp_path / 'player.log'
    # At rate 0.5 the sample plays for 12 s (forever with --loop): it is stopped mid-way.
    cmd = [*bag_command('play'), str(SAMPLE), '-r', '0.5'] + \
        (['--loop'] if loop else [])
    with open(log, 'w') as out:
        proc = subprocess.Popen(cmd, env=ros_domain, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL,
                                preexec_fn=ignore_sigint if sigint_ignored else None)
    try:
        wait_for_line(log, 'playing', proc)
        time.sleep(1.0)                        # mid-playback, the publishing thread busy
        proc.send_signal(stop)
        assert proc.wait(STOP_LIMIT) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = log.read_text()
    assert 'stopped after' in text and 'Traceback' not in text, text


def test_sigterm_closes_the_recording_with_its_metadata(run_harness, tmp_path):
    recording = Recording(str(tmp_path), name='stopped', namespace='/stop',
                          ready_dir=str(tmp_path))
    bag = Path(recording.bag_dir)
    recorder = run_harness.launch.start('recorder', recording.command())
    assert wait_until(lambda: recording.matched() or recorder.poll() is not None, 60) \
        and recording.matched(), run_harness.log(recorder)
    env = run_harness.start_env(namespace='/stop')
    assert wait_until(lambda: recording.matched(('description',)) or env.poll() is not None,
                      60) and recording.matched(('description',)), run_harness.log(env)
    # Matched is not yet received: wait until the latched description is in the file (the
    # recorder flushes twice a second; the reader reads a file still being written).
    deadline = time.monotonic() + 30
    while '/stop/description' not in {m.topic for m in Bag(str(bag)).messages()}:
        assert time.monotonic() < deadline, 'the description never reached the bag'
        time.sleep(0.2)
    os.killpg(recorder.pid, signal.SIGTERM)
    assert recorder.wait(STOP_LIMIT) == 0, run_harness.log(recorder)
    assert sorted(os.listdir(bag)) == ['metadata.yaml', 'stopped_0.mcap']
    reader = Bag(str(bag))
    topics = {m.topic for m in reader.messages()}
    assert reader.complete and '/stop/description' in topics


def test_the_recorder_started_with_options_stops_on_sigterm_with_sigint_ignored(ros_domain,
                                                                              tmp_path):
    bag, ready = tmp_path / 'cli', tmp_path / 'cli.ready'
    log = tmp_path / 'recorder.log'
    with open(log, 'w') as out:
        proc = subprocess.Popen([*bag_command('record'), '-o', str(bag),
                                 '--ready-file', str(ready), '--compression', 'none'],
                                env=ros_domain, stdout=out, stderr=subprocess.STDOUT,
                                stdin=subprocess.DEVNULL, preexec_fn=ignore_sigint)
    try:
        wait_for_line(log, 'recording to', proc)
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(STOP_LIMIT) == 0, log.read_text()
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert (bag / 'metadata.yaml').exists() and ready.exists()
    assert Bag(str(bag)).read_all() == [] and 'closed' in log.read_text()
