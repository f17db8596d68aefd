"""Where the middleware gives no writer ids, a node says so, or refuses to start if asked."""
import pytest

from rl_core.config import ConfigError
from rl_runtime import writer_ids


class Logger:
    def __init__(self):
        self.errors = []

    def error(self, text):
        self.errors.append(text)


def test_without_writer_ids_a_node_refuses_to_start_when_required_else_says_so(monkeypatch):
    monkeypatch.setattr(writer_ids, '_libraries', lambda: None)
    with pytest.raises(ConfigError, match="invalid parameter 'require_writer_ids'"):
        writer_ids.require(Logger(), required=True)
    logger = Logger()
    assert writer_ids.require(logger, required=False) is False
    assert logger.errors == [writer_ids.UNBOUND]


def test_with_writer_ids_nothing_is_said(monkeypatch):
    monkeypatch.setattr(writer_ids, '_libraries', lambda: (object(), object()))
    logger = Logger()
    assert writer_ids.require(logger, required=True) is True
    assert logger.errors == []


def test_both_nodes_declare_the_parameter():
    from rl_agent_node.agent_node import AgentNodeConfig
    from rl_env_node.env_node import EnvNodeConfig
    for config in (AgentNodeConfig(), EnvNodeConfig()):
        assert config.require_writer_ids is False
