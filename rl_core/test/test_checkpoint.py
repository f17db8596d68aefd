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
