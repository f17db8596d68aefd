"""Many env nodes, one learner: two env nodes on two hosts feed one agent on a third; killing
one mid-run leaves the agent training on the other, and the run learns."""
import os
import signal
import time

import numpy as np
import pytest

from netns import Hosts, netns_available
from rl_agent_node import checkpoints
from rl_agent_node.finite_horizon import policy_return
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model
from rl_runtime.launching import Launch

pytestmark = pytest.mark.skipif(netns_available() is not None,
                                reason=f'no network namespaces: {netns_available()}')
EPISODES = 2500


def wait_for(predicate, timeout, alive):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        for proc in alive:
            assert proc.poll() is None, proc.log(3000)
        time.sleep(0.2)
    return predicate()


def test_two_env_nodes_on_two_hosts_feed_one_agent_on_a_third(ros_domain, tmp_path):
    path = str(tmp_path / 'agent.npz')
    with Hosts(str(tmp_path), 'abc') as hosts, Launch(str(tmp_path), hosts.env(ros_domain)) \
            as launch:
        envs = {h: launch.node('rl_env_node', 'env_node', f'env_{h}',
                               namespace=f'/multi/env_{h}', prefix=hosts.command(h, []),
                               parameters={'num_envs': 8, 'seed': 10 * (ord(h) - 96)})
                for h in 'ab'}
        agent = launch.node('rl_agent_node', 'agent_node', namespace='/multi',
                            prefix=hosts.command('c', []), parameters={
                                'env_namespaces': ['env_a', 'env_b'], 'seed': 4,
                                'epsilon_decay': 0.999, 'train_episodes': EPISODES,
                                'save_path': path, 'checkpoint_every': 300,
                                # A constant step size leaves the learner's own greedy policy
                                # below 0.70 in about one run of ten at any one moment; the
                                # rule keeps the best one it evaluated and acts with it.
                                'stop_rule': 'converged'})
        # Both envs are followed, and training is under way on both (under load the second
        # env may be found only just before the first checkpoint: wait for its traffic too).
        assert wait_for(lambda: agent.log().count('env found') == 2 and os.path.exists(path)
                        and min(hosts.bytes_sent(h) for h in 'ab') > 100_000,
                        300, launch.processes), agent.log(3000)
        sent_before = hosts.bytes_sent('a'), hosts.bytes_sent('b')
        first, _ = checkpoints.load(path)
        envs['a'].popen.send_signal(signal.SIGKILL)     # one env host goes away mid-run
        envs['a'].wait(10)
        assert wait_for(lambda: 'training ended' in agent.log(), 900,
                        [agent, envs['b']]), agent.log(3000)
        assert agent.poll() is None and envs['b'].poll() is None
        last, _ = checkpoints.load(path)
        sent_after = hosts.bytes_sent('b')
        launch.processes.remove(envs['a'])    # it was killed on purpose
    rule = last.convergence
    # Stopped after the kill (converged, or at the budget: a batch may end it a few past).
    assert rule['stop'] and first.train_episodes_done < rule['last_episodes']
    assert sent_before[0] > 100_000 and sent_after > sent_before[1] + 100_000
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    exact = policy_return(model, np.asarray(rule['best_table']).argmax(axis=1), 100)
    print(f'two env hosts -> one agent host: greedy exact {exact:.3f}, training stopped '
          f'({rule["reason"]}) after {rule["last_episodes"]} training episodes (env a killed '
          f'after {first.train_episodes_done})')
    assert exact >= 0.70
