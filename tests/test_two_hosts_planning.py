"""A planning agent on one host, the env on another: only ROS messages carry the model."""
import json
import math
import os
import sys

import numpy as np
import pytest

from netns import TwoHosts, netns_available
from rl_agent_node.finite_horizon import best_stationary_return, optimal_return, policy_return
from rl_agent_node.planning import ValueIteration, ValueIterationConfig
from rl_runtime.launching import NodeProcess, node_command
from rl_env_node.envs.frozen_lake import FrozenLakeConfig, make_frozen_lake, tabular_model

EPISODES = 400
PROBE = os.path.join(os.path.dirname(__file__), 'two_host_probe.py')

pytestmark = pytest.mark.skipif(netns_available() is not None,
                                reason=f'no network namespaces: {netns_available()}')


def test_value_iteration_agent_on_another_host_reaches_the_optimum(ros_domain, tmp_path):
    model = tabular_model(make_frozen_lake(FrozenLakeConfig()))
    out = tmp_path / 'seen.json'
    logs = {name: open(tmp_path / f'{name}.log', 'w') for name in ('env', 'agent', 'probe')}
    procs = []
    with TwoHosts(str(tmp_path)) as hosts:
        env = hosts.env(ros_domain)

        def start(host, name, cmd):
            procs.append(NodeProcess(name, hosts.command(host, cmd), env=env,
                                     stdout=logs[name], stderr=logs[name]))
            return procs[-1]
        try:
            start('a', 'env', node_command('rl_env_node', 'env_node', namespace='/far',
                                           parameters={'seed': 11}))
            # The agent is told the algorithm only: no map, no slipperiness, no step limit.
            start('b', 'agent', node_command('rl_agent_node', 'agent_node', namespace='/far',
                                             parameters={'algorithm': 'value_iteration',
                                                         'discount': 0.999, 'mode': 'eval'}))
            probe = start('b', 'probe', [sys.executable, PROBE, '/far', str(EPISODES),
                                         str(out), '600'])
            code = probe.wait(timeout=700)
            sent = hosts.bytes_sent('a')
        finally:
            for proc in reversed(procs):
                proc.stop()
    agent_log = (tmp_path / 'agent.log').read_text()
    assert code == 0, agent_log[-2000:] + (tmp_path / 'probe.log').read_text()[-2000:]
    seen = json.loads(out.read_text())
    assert 'model received: 16 states x 4 actions' in agent_log
    # Every byte crossed the link (UDP only): the model alone is a row per transition.
    assert sent > 8 * 6 * np.count_nonzero(model.transition)

    # The agent's plan is the plan made here from the env's own model...
    q = np.array(seen['q_table'])
    here = ValueIteration(ValueIterationConfig(discount=0.999)).plan(model)
    assert np.array_equal(q, here.q)
    # ...which is the best any stationary policy does within the step limit,
    policy = q.argmax(axis=1)
    exact = policy_return(model, policy, 100)
    best, _ = best_stationary_return(model, 100, incumbent=policy)
    assert exact == pytest.approx(best, abs=1e-12)
    assert exact <= optimal_return(model, 100)
    # ...and what the episodes across the link showed agrees with it.
    rate = float(np.mean(np.array(seen['returns']) > 0))
    stderr = math.sqrt(exact * (1 - exact) / EPISODES)
    print(f'two hosts: {EPISODES} greedy episodes, success {rate:.3f} (exact {exact:.4f} ± '
          f'{stderr:.3f}), {sent} bytes sent by the env host')
    assert len(seen['returns']) == EPISODES
    assert abs(rate - exact) < 4 * stderr
