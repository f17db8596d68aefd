"""Every algorithm the agent node offers implements the one declared interface
(``rl_agent_node.algorithm.Algorithm``) and saves in the one format, the agent's checkpoint."""
import numpy as np
import pytest

from rl_agent_node import checkpoints
from rl_agent_node.a3c import ActorCriticLearner
from rl_agent_node.algorithm import Algorithm, DescriptionError
from rl_agent_node.algorithms import ALGORITHMS, build_algorithm
from rl_core.batches import Transitions
from rl_core.tabular_model import TabularModel

N_STATES, N_ACTIONS = 5, 3
GRID = {'env_id': 'Grid-v0', 'observation_space': {'type': 'Discrete', 'n': N_STATES},
        'action_space': {'type': 'Discrete', 'n': N_ACTIONS}, 'reward_range': [0.0, 1.0]}
BANDIT = dict(GRID, env_id='Bandit-v0', observation_space={'type': 'Discrete', 'n': 1})


def model() -> TabularModel:
    transition = np.zeros((N_STATES, N_ACTIONS, N_STATES))
    for s in range(N_STATES):
        transition[s, :, min(s + 1, N_STATES - 1)] = 1.0
    reward = np.zeros_like(transition)
    reward[:, :, -1] = 1.0
    terminal = np.zeros(N_STATES, dtype=bool)
    terminal[-1] = True
    reward[-1] = 0.0
    return TabularModel(transition, reward, terminal, start=0)


def build(name: str, seed: int = 0):
    """``name`` for the first of the test envs it serves (skipped where it serves neither)."""
    entry = ALGORITHMS[name]
    for description in (BANDIT, GRID) if entry.per_row else (GRID, BANDIT):
        try:
            algo = build_algorithm(name, entry.config_cls(), description, seed, 2,
                                   model() if entry.needs_model else None)
        except DescriptionError:
            continue
        if entry.sends_gradients:    # acts with the parameters its learner publishes
            algo.set_parameters(*ActorCriticLearner(entry.config_cls(), N_STATES, N_ACTIONS,
                                                    seed=seed).parameters())
        return algo
    pytest.skip(f'{name} serves neither a grid nor a bandit')


@pytest.mark.parametrize('name', sorted(ALGORITHMS))
def test_every_algorithm_is_the_declared_interface_and_round_trips_its_checkpoint(name,
                                                                                   tmp_path):
    algo = build(name)
    assert isinstance(algo, Algorithm)
    rows = np.arange(2)
    states = np.zeros(2, dtype=np.int64)
    actions = algo.act(rows, states, True)
    assert actions.shape == (2,) and ((actions >= 0) & (actions < N_ACTIONS)).all()
    algo.learn(Transitions.of(rows, states, actions, [1.0, 0.0], [0, 0], [False, True]))
    algo.end_episodes(rows[1:])
    path = str(tmp_path / 'agent.npz')
    checkpoints.save(path, checkpoints.AgentState(name), algo)
    other = build(name, seed=1)
    other.load_state_dict(checkpoints.load(path)[1])
    assert np.array_equal(other.table(), algo.table())
    assert other.epsilon == algo.epsilon
