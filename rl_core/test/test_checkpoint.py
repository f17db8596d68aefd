"""Checkpoints: no pickle, a format version and a kind, written atomically, clear refusals."""
import os

import numpy as np
import pytest

from rl_core import checkpoint


def test_round_trip_of_arrays_and_plain_values(tmp_path):
    path = str(tmp_path / 'c.npz')
    rng = np.random.default_rng(3)
    checkpoint.save(path, 'thing', {'q': np.arange(6.0).reshape(2, 3), 'epsilon': 0.25,
                                    'rng': rng.bit_generator.state, 'names': ['a', 'b']})
    out = checkpoint.load(path, 'thing')
    assert np.array_equal(out['q'], np.arange(6.0).reshape(2, 3)) and out['epsilon'] == 0.25
    again = np.random.default_rng(0)
    again.bit_generator.state = out['rng']
    assert again.random() == rng.random()
    assert out['names'] == ['a', 'b'] and out['kind'] == 'thing'


def test_refusals_say_what_is_wrong(tmp_path):
    path = str(tmp_path / 'c.npz')
    checkpoint.save(path, 'thing', {'x': np.zeros(1)})
    with pytest.raises(checkpoint.CheckpointError, match='a thing checkpoint, not other'):
        checkpoint.load(path, 'other')
    foreign = str(tmp_path / 'foreign.npz')
    np.savez(foreign, q=np.zeros(3))
    with pytest.raises(checkpoint.CheckpointError, match='not a checkpoint of this project'):
        checkpoint.load(foreign)
    pickled = str(tmp_path / 'pickled.npy')
    np.save(pickled, np.array([{'a': 1}], dtype=object), allow_pickle=True)
    with pytest.raises(checkpoint.CheckpointError, match='not a checkpoint'):
        checkpoint.load(pickled)
    text = str(tmp_path / 'text.npz')
    open(text, 'w').write('hello')
    with pytest.raises(checkpoint.CheckpointError, match='not a checkpoint'):
        checkpoint.load(text)
    with pytest.raises(checkpoint.CheckpointError, match='no such file'):
        checkpoint.load(str(tmp_path / 'missing.npz'))


def test_saving_replaces_atomically_and_leaves_no_temporary(tmp_path):
    path = str(tmp_path / 'c.npz')
    for i in range(3):
        checkpoint.save(path, 'thing', {'i': i})
    assert checkpoint.load(path)['i'] == 2
    assert os.listdir(tmp_path) == ['c.npz']


def test_writability_is_checked_before_anything_runs(tmp_path):
    checkpoint.check_writable(str(tmp_path / 'c.npz'))
    with pytest.raises(checkpoint.CheckpointError, match='does not exist'):
        checkpoint.check_writable('/nonexistent_dir/q.npz')
    with pytest.raises(checkpoint.CheckpointError, match='directory'):
        checkpoint.check_writable(str(tmp_path))


def _no_space(*args, **kwargs):
    import errno
    raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))


class _FullDiskFile:
    """The temporary file of a full disk: writes raise ENOSPC."""

    def __init__(self, f):
        self.f = f

    def write(self, data):
        _no_space()

    def __getattr__(self, name):
        return getattr(self.f, name)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        return self.f.__exit__(*exc)


@pytest.mark.parametrize('failing', ['write', 'fsync'])
def test_a_checkpoint_a_full_disk_refuses_keeps_the_previous_one_and_no_temporary(
        tmp_path, monkeypatch, failing):
    path = str(tmp_path / 'c.npz')
    checkpoint.save(path, 'thing', {'q': np.ones(3)})
    before = open(path, 'rb').read()
    if failing == 'write':
        fdopen = os.fdopen
        monkeypatch.setattr(os, 'fdopen', lambda *a, **k: _FullDiskFile(fdopen(*a, **k)))
    else:
        monkeypatch.setattr(os, 'fsync', _no_space)
    with pytest.raises(OSError, match='No space left on device'):
        checkpoint.save(path, 'thing', {'q': np.zeros(3)})
    monkeypatch.undo()
    assert open(path, 'rb').read() == before
    assert np.array_equal(checkpoint.load(path, 'thing')['q'], np.ones(3))
    assert os.listdir(tmp_path) == ['c.npz']


class _Log:
    def __init__(self):
        self.lines = []

    def error(self, text):
        self.lines.append(('ERROR', text))

    def info(self, text):
        self.lines.append(('INFO', text))


def test_save_failures_are_counted_and_logged_once_per_streak(tmp_path):
    log = _Log()
    failures = checkpoint.SaveFailures(log)
    path = str(tmp_path / 'c.npz')
    assert failures.attempt(path, lambda: None) and log.lines == []
    for _ in range(3):
        assert not failures.attempt(path, _no_space)
    assert failures.count == 3 and failures.streak == 3
    assert [level for level, _ in log.lines] == ['ERROR']
    assert 'not written (No space left on device)' in log.lines[0][1]
    assert failures.attempt(path, lambda: None) and failures.streak == 0
    assert log.lines[-1] == ('INFO', f'checkpoint {path} written again after 3 that could '
                                     f'not be')
    assert not failures.attempt(path, _no_space)        # a new streak: logged again
    assert [level for level, _ in log.lines] == ['ERROR', 'INFO', 'ERROR']
    assert failures.count == 4
    with pytest.raises(ValueError):                     # not a disk's failure: not swallowed
        failures.attempt(path, lambda: int('x'))
