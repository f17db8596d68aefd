"""The agent's checkpoint: its algorithm's state and where training stands, in one ``.npz``.

Written atomically by :mod:`rl_core.checkpoint` (format version, kind ``agent``, no pickle).
``agent_node`` writes it (``save_path``: periodically, when training ends and at shutdown) and
starts from one (``load_path``, or ``save_path`` with ``resume``); ``bag learn`` writes one
from a recorded run, so an agent can start from what was learned offline.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from rl_core import checkpoint

KIND = 'agent'
_ALGO = 'algorithm.'
_RULE = 'convergence.'


@dataclass
class AgentState:
    """Where training stands (beside the algorithm's own state)."""
    algorithm: str
    train_episodes_done: int = 0
    episodes_done: int = 0
    mode: str = 'train'
    extra: dict = field(default_factory=dict)
    convergence: dict = field(default_factory=dict)   # the stopping rule's state, if any


def save(path: str, state: AgentState, algorithm) -> None:
    values = {_ALGO + k: v for k, v in algorithm.state_dict().items()}
    values.update({_RULE + k: v for k, v in state.convergence.items()})
    values.update(algorithm_name=state.algorithm, train_episodes_done=state.train_episodes_done,
                  episodes_done=state.episodes_done, mode=state.mode, extra=state.extra)
    checkpoint.save(path, KIND, values)


def load(path: str) -> tuple[AgentState, dict]:
    """(where training stood, the algorithm's state); CheckpointError names what is wrong."""
    values = checkpoint.load(path, KIND)
    try:
        state = AgentState(str(values['algorithm_name']), int(values['train_episodes_done']),
                           int(values['episodes_done']), str(values['mode']),
                           dict(values.get('extra') or {}),
                           {k[len(_RULE):]: v for k, v in values.items() if k.startswith(_RULE)})
    except KeyError as exc:
        raise checkpoint.CheckpointError(f'{path}: agent checkpoint without {exc}') from None
    algorithm_state = {k[len(_ALGO):]: v for k, v in values.items() if k.startswith(_ALGO)}
    return state, algorithm_state
