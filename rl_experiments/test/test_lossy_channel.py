"""The lock-step protocol loses nothing to a lossy channel: with every message (reward, state,
action) dropped at random and the env republishing what stalls, a seeded run learns exactly
what it learns without a loss, episode endings included, with one env or a batch of them (a
republished message keeps the rows' order, which the agent's exploration draws follow)."""
import numpy as np
import pytest

from rl_agent_node.q_learning import QLearningConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.in_process import make_servers

EPISODES = 300


def lossy_run(loss: float, seed: int, num_envs: int = 1):
    """(Q-table, env counters, agent counters) after EPISODES training episodes, each message
    lost with probability ``loss``; when nothing is in flight, time moves on until the env
    republishes."""
    env, agent = make_servers(FrozenLakeConfig(), 0, 'q_learning', QLearningConfig(), 1,
                              num_envs=num_envs, train_episodes=EPISODES)
    now = [100.0]
    env.clock = lambda: now[0]
    rng = np.random.default_rng(seed)

    def arrives() -> bool:
        return rng.random() >= loss
    outputs = env.start()
    while agent.core.train_episodes_done < EPISODES:
        answers = []
        for out in outputs:
            if out.reward is not None and arrives():
                answers += agent.on_reward(out.reward)
            if arrives():
                answers += agent.on_state(out.state)
        outputs = []
        for actions, _ in answers:
            if actions is not None and arrives():
                outputs += env.on_action(actions)
        if not outputs:
            now[0] += 60.0                    # past any republish period
            outputs = env.stalled()
            assert outputs, 'nothing awaited: the run would have stalled for good'
    return agent.core.table().copy(), env.counters, agent.counters


@pytest.mark.parametrize('num_envs', [1, 16])
@pytest.mark.parametrize('seed', range(3))
def test_a_lossy_channel_learns_exactly_what_a_lossless_one_learns(seed, num_envs):
    lossless, _, _ = lossy_run(0.0, seed, num_envs)
    lossy, env, agent = lossy_run(0.2, seed, num_envs)
    assert env['republished'] > 100
    assert np.array_equal(lossy, lossless)
    # every step learned once and every episode ended once: at most one step per env is in
    # flight when training ends
    assert env['steps'] - num_envs <= agent['transitions'] <= env['steps']
    assert env['episodes'] - num_envs <= agent['episodes'] <= env['episodes']
