"""The shared checkpoint parameters: refused by name, and where a node starts from."""
from dataclasses import dataclass

import pytest

from rl_core.checkpoint_config import CheckpointConfig
from rl_core.config import ConfigError, param


@dataclass(frozen=True)
class NodeConfig(CheckpointConfig):
    checkpoint_every: int = param(0, 'Updates between checkpoints.', low=0, high=100)


def test_inconsistent_checkpoint_parameters_are_refused_by_name():
    with pytest.raises(ConfigError, match="'resume'"):
        NodeConfig(resume=True)
    with pytest.raises(ConfigError, match="'save_path'"):
        NodeConfig(checkpoint_every=5)
    with pytest.raises(ConfigError, match="'save_path'"):
        CheckpointConfig(checkpoint_period=1.0)


def test_where_a_node_starts_from(tmp_path):
    saved = tmp_path / 'state.npz'
    assert NodeConfig().start_path() is None
    assert NodeConfig(load_path='old.npz').start_path() == ('old.npz', 'load_path')
    resume = NodeConfig(save_path=str(saved), resume=True, load_path='old.npz')
    assert resume.start_path() == ('old.npz', 'load_path')      # nothing saved yet
    saved.write_bytes(b'')
    assert resume.start_path() == (str(saved), 'save_path')
    with pytest.raises(ConfigError, match="'save_path'.*does not exist"):
        NodeConfig(save_path=str(tmp_path / 'missing' / 'state.npz')).start_path()
