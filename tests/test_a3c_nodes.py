"""A3C through node processes: a learner and asynchronous workers (env node + agent node
each) learn slippery FrozenLake 4x4, and CartPole-v1 from its observation vectors; gradients
off the contract are refused and counted, and so are a poisoner's above the workers' clip while
four workers learn from scratch beside it; a worker killed mid-run leaves the others training,
and a late one starts from the current parameters; workers on two hosts feed a learner on a
third."""
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import rclpy
from std_msgs.msg import Float64MultiArray

from netns import Hosts, netns_available
from rl_agent_node.a3c import ActorCriticLearner
from rl_agent_node.actor_critic import ActorCriticConfig
from rl_env_node.envs.frozen_lake import FrozenLakeConfig
from rl_experiments.a2c_in_process import LakeScore
from rl_experiments.a3c_nodes import policy_return, read_learner, start_learner, start_worker
from rl_experiments.deep_rl_study import PRESETS
from rl_msgs_py import a3c_codec, contract
from rl_runtime.launching import Launch, node_command

ROGUE = os.path.join(os.path.dirname(os.path.abspath(__file__)), 'rogue.py')
SCORE = LakeScore(FrozenLakeConfig())
TARGET = 0.70
LEARN_TIMEOUT = 170.0
# Envs of each worker's env node: rows of 4 envs in every message, the same learning in a
# quarter of the round trips.
WORKER_ENVS = {'num_envs': 4}


def learner_parameters(path: str) -> dict:
    return {'save_path': path, 'checkpoint_period': 1.0}


# CartPole-v1 from its observation vectors: the study's A3C preset (MLPs of 64 x 2) for the
# learner and every worker. Learned: pi itself (sampled) returns CARTPOLE_SAMPLED_TARGET over
# the evaluation episodes, about three times a random policy's return (about 22), and its
# greedy policy CARTPOLE_TARGET. The greedy policy alone proves nothing: the logits start
# near ties, so a few gradients flip it to another policy, and some balance the pole by
# chance (so does the initial network of some seeds; of this learner seed, not: asserted).
CARTPOLE_NETWORK = PRESETS[('a3c', 'CartPole-v1')][2]
CARTPOLE_CONFIG = ActorCriticConfig(**CARTPOLE_NETWORK)
CARTPOLE_TARGET = 100.0
CARTPOLE_SAMPLED_TARGET = 60.0
CARTPOLE_EVAL_EPISODES = 10
CARTPOLE_SAMPLED_EPISODES = 20
CARTPOLE_LEARNER_SEED = 0


def lake_worth(learner) -> float:
    return SCORE(learner.greedy_policy())


def cartpole_worth(learner, explore: bool = False) -> float:
    episodes = CARTPOLE_SAMPLED_EPISODES if explore else CARTPOLE_EVAL_EPISODES
    return policy_return(learner.config, learner.params, learner.n_states, learner.n_actions,
                         'CartPole-v1', episodes, explore=explore)


def cartpole_learned(learner) -> float:
    """The greedy return once pi's sampled return reached CARTPOLE_SAMPLED_TARGET, else 0."""
    if cartpole_worth(learner, explore=True) < CARTPOLE_SAMPLED_TARGET:
        return 0.0
    return cartpole_worth(learner)


def wait_learned(path: str, alive, timeout: float = LEARN_TIMEOUT, worth=lake_worth,
                 target: float = TARGET, **network):
    """Polls the learner's checkpoint (of ``network``: read_learner's) until its greedy
    policy is worth ``target`` (exactly); returns (learner, value)."""
    deadline = time.monotonic() + timeout
    learner, value, scored = None, 0.0, None
    while time.monotonic() < deadline:
        for proc in alive:
            assert proc.poll() is None, proc.log(3000)
        learner = read_learner(path, **network)
        if learner is not None and learner.version != scored:   # each checkpoint once
            value, scored = worth(learner), learner.version
            if value >= target:
                return learner, value
        time.sleep(0.5)
    pytest.fail(f'not learned within {timeout:.0f} s: version '
                f'{None if learner is None else learner.version}, greedy value {value:.3f}')


def wait_version(path: str, version: int, alive, timeout: float = 120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in alive:
            assert proc.poll() is None, proc.log(3000)
        learner = read_learner(path)
        if learner is not None and learner.version >= version:
            return learner
        time.sleep(0.5)
    pytest.fail(f'the learner did not reach version {version} within {timeout:.0f} s')


def joined_lines(learner_proc) -> list[str]:
    return [line for line in learner_proc.log().splitlines() if 'joined at version' in line]


def wait_joined(learner_proc, count: int, alive, timeout: float = 120.0) -> None:
    """Until ``count`` workers have sent the learner a gradient (its log says so)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        for proc in alive:
            assert proc.poll() is None, proc.log(3000)
        if len(joined_lines(learner_proc)) >= count:
            return
        time.sleep(0.2)
    pytest.fail(f'{len(joined_lines(learner_proc))} of {count} workers joined within '
                f'{timeout:.0f} s')


def test_four_workers_learn_and_rogue_gradients_are_refused_and_counted(ros_domain, tmp_path):
    path = str(tmp_path / 'learner.npz')
    rclpy.init()
    rogue = rclpy.create_node('rogue_worker')
    try:
        with Launch(str(tmp_path), ros_domain) as launch:
            learner_proc = start_learner(launch, '/a3c', learner_parameters(path))
            for w in range(4):
                start_worker(launch, '/a3c', w, seed=w, env_parameters=WORKER_ENVS)
            wait_version(path, 50, launch.processes)
            publisher = rogue.create_publisher(Float64MultiArray, '/a3c/a3c_gradients',
                                               contract.STREAM_QOS)
            deadline = time.monotonic() + 30
            while publisher.get_subscription_count() < 1 and time.monotonic() < deadline:
                rclpy.spin_once(rogue, timeout_sec=0.1)
            good_size = 80
            rogues = {
                'shape': a3c_codec.encode_gradient(0, 5, 1, np.zeros(good_size - 3)),
                'non-finite': a3c_codec.encode_gradient(0, 5, 1, np.full(good_size, np.nan)),
                'norm': a3c_codec.encode_gradient(0, 5, 1, np.full(good_size, 1e6)),
                'malformed': Float64MultiArray(data=[1.0, 2.0, 3.0]),
                'version': a3c_codec.encode_gradient(10**9, 5, 1, np.zeros(good_size)),
            }
            for _ in range(20):
                for msg in rogues.values():
                    publisher.publish(msg)
                rclpy.spin_once(rogue, timeout_sec=0.02)
            publisher.wait_for_all_acked(rclpy.duration.Duration(seconds=10))
            learner, value = wait_learned(path, launch.processes)
            launch.stop_all()
            assert learner_proc.poll() == 0, learner_proc.log(3000)
        final = read_learner(path)
    finally:
        rogue.destroy_node()
        rclpy.try_shutdown()
    print(f'4 workers: greedy {value:.3f} at version {learner.version}, staleness '
          f'{ {k: v for k, v in final.staleness().items() if k != "histogram"} }, '
          f'rejected {dict(final.rejected)}')
    assert value >= TARGET
    assert dict(final.rejected) == {kind: 20 for kind in rogues}
    staleness = final.staleness()
    # Four workers ran asynchronously: gradients computed against older parameters arrived.
    assert staleness['count'] == final.version and staleness['max'] >= 1


def test_four_workers_learn_beside_a_poisoner_whose_gradients_are_refused(ros_domain,
                                                                          tmp_path):
    """The issue's poisoner (tests/rogue.py poison-gradients: gradients of the current version,
    norm 462, toward every state's worst action, 200 a second) from before the first
    gradient on: four workers learn from scratch all the same, every poisoned gradient is
    refused as above the workers' clip, and no node exits."""
    path = str(tmp_path / 'learner.npz')
    with Launch(str(tmp_path), ros_domain) as launch:
        learner_proc = start_learner(launch, '/a3c', learner_parameters(path))
        rogue = launch.start('rogue', [sys.executable, ROGUE, '/a3c', 'poison-gradients',
                                       '--rate', '200'])
        deadline = time.monotonic() + 120
        while 'rogue: poisoning' not in rogue.log() and time.monotonic() < deadline:
            assert rogue.poll() is None and learner_proc.poll() is None, rogue.log(3000)
            time.sleep(0.2)
        assert 'rogue: poisoning' in rogue.log(), rogue.log(3000)
        for w in range(4):
            start_worker(launch, '/a3c', w, seed=40 + w, env_parameters=WORKER_ENVS)
        learner, value = wait_learned(path, launch.processes)
        for proc in launch.processes:
            assert proc.poll() is None, proc.log(3000)     # every process up to the end
        rogue.popen.send_signal(signal.SIGTERM)
        assert rogue.wait(30) == 0, rogue.log(3000)
        launch.processes.remove(rogue)
        launch.stop_all()
        assert learner_proc.poll() == 0, learner_proc.log(3000)
    final = read_learner(path)
    sent = int(rogue.log().rsplit('rogue: sent', 1)[1].split()[0])
    print(f'4 workers beside a poisoner: greedy {value:.3f} at version {learner.version}; '
          f'poisoner sent {sent}, rejected {dict(final.rejected)}')
    assert value >= TARGET
    # The poisoner's gradients reached the learner and none was applied.
    assert set(final.rejected) == {'clip'} and final.rejected['clip'] >= min(sent // 2, 1000)
    assert not any('worker 24301 joined' in line for line in joined_lines(learner_proc))
    assert learner_proc.log().count('refusing its gradients above max_grad_norm') == 1


def test_two_workers_learn_cartpole_from_its_observation_vectors(ros_domain, tmp_path):
    path = str(tmp_path / 'learner.npz')
    network = dict(config=CARTPOLE_CONFIG, n_states=4, n_actions=2)
    start = ActorCriticLearner(CARTPOLE_CONFIG, 4, 2, CARTPOLE_LEARNER_SEED)
    initial = cartpole_worth(start), cartpole_worth(start, explore=True)
    # Before any gradient: neither the greedy policy nor pi is near its target.
    assert initial[0] < CARTPOLE_TARGET / 4 and initial[1] < CARTPOLE_SAMPLED_TARGET * 2 / 3
    with Launch(str(tmp_path), ros_domain) as launch:
        learner_proc = start_learner(launch, '/a3c', {
            **learner_parameters(path), **CARTPOLE_NETWORK, 'n_states': 4, 'n_actions': 2,
            'seed': CARTPOLE_LEARNER_SEED})
        for w in range(2):
            start_worker(launch, '/a3c', w, seed=30 + w, agent_parameters=CARTPOLE_NETWORK,
                         env_parameters={'env_id': 'CartPole-v1'})
        wait_joined(learner_proc, 2, launch.processes)
        learner, value = wait_learned(path, launch.processes, worth=cartpole_learned,
                                      target=CARTPOLE_TARGET, **network)
        for proc in launch.processes:
            assert proc.poll() is None, proc.log(3000)     # every process up to the end
        launch.stop_all()
        assert learner_proc.poll() == 0, learner_proc.log(3000)
        joined = joined_lines(learner_proc)
    print(f'2 workers on CartPole-v1: greedy {value:.1f}, sampled '
          f'{cartpole_worth(learner, explore=True):.1f} (initial {initial}) at version '
          f'{learner.version}, '
          f'{learner.transitions} transitions, staleness '
          f'{ {k: v for k, v in learner.staleness().items() if k != "histogram"} }')
    assert value >= CARTPOLE_TARGET and learner.version > 0
    assert 'observation vectors of 4 reals x 2 actions' in learner_proc.log()
    # Both workers' gradients were applied (the learner logs a worker at its first applied).
    assert len({re.search(r'worker (\d+) joined', line)[1] for line in joined}) == 2, joined
    assert not read_learner(path, **network).rejected


def test_a_killed_worker_leaves_the_others_learning_and_a_late_one_joins_current(
        ros_domain, tmp_path):
    path = str(tmp_path / 'learner.npz')
    with Launch(str(tmp_path), ros_domain) as launch:
        learner_proc = start_learner(launch, '/a3c', learner_parameters(path))
        pairs = [start_worker(launch, '/a3c', w, seed=10 + w,
                              env_parameters=WORKER_ENVS) for w in range(3)]
        # The worker killed must have joined: two fast ones can take the learner to version
        # 300 before the third has sent anything (seen in CI).
        wait_joined(learner_proc, 3, launch.processes)
        wait_version(path, 300, launch.processes)
        killed_env, killed = pairs[0]
        killed.popen.send_signal(signal.SIGKILL)       # one worker dies mid-run
        killed.wait(10)
        launch.processes.remove(killed)
        at_kill = read_learner(path).version
        late_env, late = start_worker(launch, '/a3c', 3, seed=13,
                                        env_parameters=WORKER_ENVS)
        # Awaited on its own: the two left can reach the target before the late one has
        # started and been discovered (seen in CI: 3 joins of 4).
        wait_joined(learner_proc, 4, launch.processes)
        learner, value = wait_learned(path, launch.processes)
        joined = joined_lines(learner_proc)
    assert value >= TARGET and learner.version > at_kill
    # Four workers joined: the three first, then the late one, from the current parameters.
    assert len(joined) == 4, joined
    assert int(joined[-1].rsplit(' ', 1)[1]) >= at_kill


@pytest.mark.skipif(netns_available() is not None,
                    reason=f'no network namespaces: {netns_available()}')
def test_workers_on_two_hosts_feed_a_learner_on_a_third(ros_domain, tmp_path):
    path = str(tmp_path / 'learner.npz')
    with Hosts(str(tmp_path), 'abc') as hosts, \
            Launch(str(tmp_path), hosts.env(ros_domain)) as launch:
        start_learner(launch, '/a3c', learner_parameters(path), prefix=hosts.command('c', []))
        for w, host in enumerate('aabb'):
            start_worker(launch, '/a3c', w, seed=20 + w, env_parameters=WORKER_ENVS,
                         prefix=hosts.command(host, []))
        learner, value = wait_learned(path, launch.processes)
        sent = hosts.bytes_sent('a'), hosts.bytes_sent('b'), hosts.bytes_sent('c')
    print(f'workers on a and b, learner on c: greedy {value:.3f} at version '
          f'{learner.version}; bytes sent {sent}')
    assert value >= TARGET
    assert min(sent) > 100_000      # gradients from a and b, parameters from c, all on the link


def test_the_learner_refuses_a_missing_checkpoint_by_name(ros_domain):
    # The learner's other checks are the config layer's (rl_agent_node/test/
    # test_agent_node_parameters.py); the node loads the checkpoint: this is its one start.
    cmd = node_command('rl_agent_node', 'a3c_learner',
                       parameters={'load_path': '/nonexistent/learner.npz'})
    result = subprocess.run(cmd, env=ros_domain, capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert "invalid parameter 'load_path'" in result.stderr and 'Traceback' not in result.stderr


def test_a_worker_whose_learner_has_another_network_stops_naming_it(ros_domain, tmp_path):
    with Launch(str(tmp_path), ros_domain) as launch:
        start_learner(launch, '/a3c', {'n_states': 8})
        _, agent = start_worker(launch, '/a3c', 0, seed=0)
        assert agent.wait(60) == 2, agent.log(3000)
    assert "invalid parameter 'algorithm'" in agent.log()
    assert 'the learner\'s parameters have 40 values' in agent.log()
