"""The algorithm interface driven one transition at a time: one-row batches of row 0."""
import numpy as np

from rl_core.batches import Transitions

ROW_0 = np.zeros(1, np.int64)


def learn_one(agent, s, a, r, s2, terminated):
    """Learns one transition; returns its TD error (the target minus Q(s, a) before it)."""
    before = float(agent.table()[s, a])
    return float(agent.learn(Transitions.of(0, s, a, r, s2, terminated))[0]) - before


def act_one(agent, s, explore=True):
    return int(agent.act(ROW_0, np.array([s]), explore)[0])


def end_one_episode(agent):
    agent.end_episodes(ROW_0)
