"""Learning a Q-table from recorded transitions alone (no env, no ROS).

Two methods, both over the same rebuilt transitions (:mod:`rl_bag.recorded_stream`):

* ``replay``: the agent's own update (``learn`` of its tabular learner) replayed over the transitions,
  ``passes`` times, each pass in the recorded order and in the batches the agent learned them
  in (one ``state`` message each), episodes' ends decaying the step size as online. One pass
  over the training episodes with the recorded parameters IS the online agent's learning: it
  ends at the online Q-table.
* ``fitted_q``: fitted Q iteration, Q_{j+1}(s, a) = mean over the recorded (s, a, r, s') of
  r + gamma max_a' Q_j(s', a') (no bootstrap after ``terminated``). On a table the regression is
  that per-entry mean, and the mean is an expectation under the empirical model (transition
  counts, mean rewards), so the iteration is value iteration on that model, run to its fixed
  point by ``rl_agent_node.planning.ValueIteration``: the certainty-equivalent Q of the data,
  which online Q-learning with a constant step only fluctuates around. An (s, a) never taken
  leads to an extra absorbing state worth 0, the value an untouched table entry starts at.
"""
from __future__ import annotations

import numpy as np

from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_core.batches import Transitions
from rl_core.tabular_model import TabularModel

METHODS = ('replay', 'fitted_q')


def learning_batches(transitions: Transitions, groups: np.ndarray) -> list[Transitions]:
    """The transitions cut where ``groups`` changes: one batch per recorded learning step."""
    cuts = np.flatnonzero(np.diff(groups)) + 1
    starts = np.concatenate([[0], cuts]).astype(np.int64)
    ends = np.concatenate([cuts, [len(transitions)]]).astype(np.int64)
    return [transitions.select(slice(a, b)) for a, b in zip(starts.tolist(), ends.tolist())]


def replay(learner, batches: list[Transitions], passes: int = 1) -> None:
    """Feeds the batches to ``learner`` ``passes`` times, as the agent server would: learn the
    batch, then end the episodes it finished (a one-row batch takes the learner's one-row
    twin, which tests hold equal to its batch path)."""
    one_row = hasattr(learner, 'learn_one')
    for _ in range(passes):
        for batch in batches:
            if one_row and len(batch) == 1:
                learner.learn_one(int(batch.rows[0]), int(batch.states[0]),
                                  int(batch.actions[0]), float(batch.rewards[0]),
                                  int(batch.next_states[0]), bool(batch.terminated[0]),
                                  bool(batch.truncated[0]))
            else:
                learner.learn(batch)
            ended = batch.terminated | batch.truncated
            if ended.any():
                learner.end_episodes(batch.rows[ended])


def visit_counts(transitions: Transitions, n_states: int, n_actions: int) -> np.ndarray:
    """How often each (s, a) was taken."""
    counts = np.zeros((n_states, n_actions), dtype=np.int64)
    np.add.at(counts, (transitions.states, transitions.actions), 1)
    return counts


def empirical_model(transitions: Transitions, n_states: int, n_actions: int) -> TabularModel:
    """The MDP the transitions estimate, with one extra absorbing state (index ``n_states``)
    that every (s, a) never taken leads to: T(s' | s, a) = n(s, a, s') / n(s, a), R(s, a, s')
    the mean reward of those moves; a state is terminal once entered with ``terminated``."""
    unknown = n_states
    size = n_states + 1
    counts = np.zeros((size, n_actions, size))
    rewards = np.zeros((size, n_actions, size))
    index = (transitions.states, transitions.actions, transitions.next_states)
    np.add.at(counts, index, 1.0)
    np.add.at(rewards, index, transitions.rewards)
    terminal = np.zeros(size, dtype=bool)
    terminal[transitions.next_states[transitions.terminated]] = True
    terminal[unknown] = True
    taken = counts.sum(axis=2) > 0
    counts[:, :, unknown] += ~taken
    mean_reward = np.divide(rewards, counts, out=np.zeros_like(rewards), where=counts > 0)
    start = int(transitions.states[0]) if len(transitions) else 0
    return TabularModel(counts / counts.sum(axis=2, keepdims=True), mean_reward, terminal,
                        start)


def fitted_q(transitions: Transitions, n_states: int, n_actions: int, discount: float,
             tolerance: float = 1e-10, max_iterations: int = 100_000) -> tuple[np.ndarray, bool]:
    """(Q of fitted Q iteration on a table, whether the iteration converged)."""
    model = empirical_model(transitions, n_states, n_actions)
    plan = ValueIteration(ValueIterationConfig(discount=discount, tolerance=tolerance,
                                               max_iterations=max_iterations)).plan(model)
    return plan.q[:n_states].copy(), plan.converged
