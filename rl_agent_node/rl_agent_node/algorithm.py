"""The one interface every algorithm of the agent node offers, and what it is built from.

An algorithm is driven a batch of rows at a time, by the agent node and by the in-process
rollout loop alike (``rl_agent_node.agent_server.AgentServer`` does the driving):

    actions = algo.act(rows, states, explore)      # one action per row
    algo.learn(transitions)                        # rl_core.batches.Transitions, row order
    algo.end_episodes(rows)                        # training episodes that ended, in order

Rows are the agent's env rows (an agent following several env nodes numbers their rows one
after the other). Two rows of one batch that update the same table entry are applied in row
order, with targets taken from the table as it was before the batch (see ``tabular.py``).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Protocol, runtime_checkable

import numpy as np

from rl_core.batches import Transitions
from rl_msgs_py import spaces


class DescriptionError(ValueError):
    """The env's description does not fit the algorithm (say a continuous observation)."""


def _space_name(space: dict) -> str:
    try:
        return spaces.describe(space)
    except (KeyError, TypeError):
        return str(space.get('type'))


@dataclass(frozen=True)
class EnvSpec:
    """What an algorithm needs to know of the env, from its latched description."""
    env_id: str
    n_states: int
    n_actions: int
    reward_range: tuple[float | None, float | None] = (None, None)
    map: tuple[str, ...] = ()              # a grid env's rows (for display)
    action_names: tuple[str, ...] = ()
    # A row's observation is its state index, its action one integer (VectorSpec's differ).
    observation_size = None
    action_size = None

    @classmethod
    def from_description(cls, description: dict) -> 'EnvSpec':
        obs = description.get('observation_space', {})
        act = description.get('action_space', {})
        if obs.get('type') != 'Discrete' or act.get('type') != 'Discrete' \
                or obs.get('start', 0) != 0 or act.get('start', 0) != 0:
            raise DescriptionError(
                f'tabular algorithms need Discrete observation and action spaces (from 0); '
                f'{description.get("env_id")} has {_space_name(obs)} observations and '
                f'{_space_name(act)} actions (dqn, ppo, a2c, td3 and a3c_worker with inputs: '
                f'vector learn from Box observations)')
        low, high = description.get('reward_range') or [None, None]
        return cls(str(description.get('env_id', '')), int(obs['n']), int(act['n']),
                   (low, high), tuple(description.get('map') or ()),
                   tuple(description.get('action_names') or ()))


@dataclass(frozen=True)
class VectorSpec:
    """What a learner over observation vectors needs of the env, from its description: a Box
    observation, its ``observation_size`` elements flat in C order (how they travel in a
    state row), and ``n_actions`` Discrete actions from 0, or a Box action of ``action_size``
    elements within ``action_low`` .. ``action_high``."""
    env_id: str
    observation_size: int
    n_actions: int
    action_low: np.ndarray | None = None     # a Box action's bounds (None: Discrete)
    action_high: np.ndarray | None = None
    n_states = None      # no state index to bound

    @property
    def action_size(self) -> int | None:
        """Values of a Box action (None: one integer action)."""
        return None if self.action_low is None else self.n_actions

    @property
    def actions(self):
        """What the learners' constructors take: n (Discrete) or (low, high) (Box)."""
        return self.n_actions if self.action_low is None else (self.action_low,
                                                               self.action_high)

    @classmethod
    def from_description(cls, description: dict, algorithm: str,
                         action_types: tuple[str, ...]) -> 'VectorSpec':
        """DescriptionError when ``algorithm``, which acts in ``action_types`` spaces, cannot
        serve the env: an observation other than a Box, or an action it cannot take."""
        obs = description.get('observation_space', {})
        act = description.get('action_space', {})
        env_id = description.get('env_id')
        if obs.get('type') != 'Box':
            raise DescriptionError(
                f'{algorithm} learns from Box observations; {env_id} has {_space_name(obs)} '
                f'observations (a tabular learner serves a Discrete one: q_learning, ...)')
        kind = act.get('type')
        if kind not in action_types or (kind == 'Discrete' and act.get('start', 0) != 0):
            takes = ' or '.join(f'{t} actions' + (' (from 0)' if t == 'Discrete' else '')
                                for t in action_types)
            raise DescriptionError(f'{algorithm} takes {takes}; {env_id} has '
                                   f'{_space_name(act)} actions')
        size = spaces.flat_size(obs)
        if kind == 'Discrete':
            return cls(str(env_id), size, int(act['n']))
        low, high = spaces.box_bounds(act)
        return cls(str(env_id), size, low.size, low, high)


# The agent's generators are derived from its seed with this tag, so an agent and an env given
# the same seed never draw the same stream.
AGENT_STREAM_TAG = 0x61676E74   # 'agnt'


def agent_generator(seed: int) -> np.random.Generator:
    return np.random.default_rng(np.random.SeedSequence(int(seed), spawn_key=(AGENT_STREAM_TAG,)))


@runtime_checkable
class Algorithm(Protocol):
    """What the agent node and the rollout loop drive."""

    # Needs the env's exact model (the latched ``model`` topic) to be built: a planner.
    needs_model: ClassVar[bool]
    # Each env row is an independent run with its own state (a bandit testbed's seeds);
    # otherwise every row feeds one shared learner.
    per_row: ClassVar[bool]

    def act(self, rows: np.ndarray, states: np.ndarray, explore: bool) -> np.ndarray:
        """One action per row (int64), exploring or greedy."""

    def learn(self, batch: Transitions) -> None:
        """Learns from the batch's transitions, in row order."""

    def end_episodes(self, rows: np.ndarray) -> None:
        """The training episodes of these rows ended (in this order): decay schedules."""

    def table(self) -> np.ndarray:
        """The snapshot published as the Q-table: states x actions (per_row: rows x actions)."""

    @property
    def epsilon(self) -> float | None:
        """The current exploration rate, if the algorithm has one."""

    def counts(self) -> np.ndarray | None:
        """How often each entry of the table was learned from, or None."""

    def state_dict(self) -> dict:
        """Everything a checkpoint needs to resume exactly: arrays and JSON-able values."""

    def load_state_dict(self, state: dict) -> None:
        """Restores :meth:`state_dict`; raises ValueError naming what does not fit."""


def generator_state(rng: np.random.Generator) -> dict:
    """A generator's state, JSON-able (numpy's bit generator state is a dict of ints)."""
    return rng.bit_generator.state


def restore_generator(rng: np.random.Generator, state: dict) -> None:
    if state.get('bit_generator') != rng.bit_generator.state.get('bit_generator'):
        raise ValueError(f'generator {state.get("bit_generator")!r} in the checkpoint, '
                         f'{rng.bit_generator.state.get("bit_generator")!r} here')
    rng.bit_generator.state = state
