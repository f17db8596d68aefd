"""The env node on one host, the agent node on another: training succeeds across the link."""
import os
import time

import numpy as np
import pytest

from netns import TwoHosts, netns_available
from rl_agent_node import checkpoints
from rl_agent_node.finite_horizon import policy_return
from rl_runtime.launching import NodeProcess, node_command
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_msgs_py import codec, contract
from ros_harness import TRAINING_PARAMS, in_process_run

# 16 envs in every message: the same learning in a sixteenth of the round trips.
SEED, EPISODES, NUM_ENVS = 2, 1500, 16

pytestmark = pytest.mark.skipif(netns_available() is not None,
                                reason=f'no network namespaces: {netns_available()}')


def test_env_and_agent_on_two_hosts(ros_domain, tmp_path):
    q_path = str(tmp_path / 'q.npz')
    with TwoHosts(str(tmp_path)) as hosts:
        env = hosts.env(ros_domain)
        logs = {h: open(tmp_path / f'{h}.log', 'w') for h in 'ab'}
        env_node = NodeProcess('env', hosts.command('a', node_command(
            'rl_env_node', 'env_node', parameters={'seed': SEED, 'num_envs': NUM_ENVS})),
            env=env, stdout=logs['a'], stderr=logs['a'])
        agent_node = NodeProcess('agent', hosts.command('b', node_command(
            'rl_agent_node', 'agent_node', parameters={
                'seed': SEED, 'train_episodes': EPISODES, 'save_path': q_path,
                **TRAINING_PARAMS})), env=env, stdout=logs['b'], stderr=logs['b'])
        try:
            deadline = time.monotonic() + 900
            while not os.path.exists(q_path) and time.monotonic() < deadline:
                assert env_node.poll() is None and agent_node.poll() is None, \
                    (tmp_path / 'a.log').read_text() + (tmp_path / 'b.log').read_text()
                time.sleep(0.5)
            sent = {h: hosts.bytes_sent(h) for h in 'ab'}
        finally:
            codes = [agent_node.stop(), env_node.stop()]
    assert os.path.exists(q_path), (tmp_path / 'b.log').read_text()
    assert codes == [0, 0]
    _, algorithm_state = checkpoints.load(q_path)
    q = algorithm_state['table_q']
    # The run learned, and exactly as the same seeded run on one machine would.
    here = in_process_run(SEED, EPISODES, num_envs=NUM_ENVS)
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    assert policy_return(model, q.argmax(axis=1), 100) >= 0.70
    assert np.array_equal(q, here.algo.table())
    # Every step crossed the link both ways: at least a state and a reward row from the env's
    # host and an action row from the agent's per transition of that run (headers aside).
    steps = sum(here.lengths)
    state, reward, action = (codec.stream_message_sizes(topic, 1)[1] for topic in (
        contract.TOPIC_STATE, contract.TOPIC_REWARD, contract.TOPIC_ACTION))
    assert sent['a'] > steps * (state + reward) and sent['b'] > steps * action, (sent, steps)
