"""Forged and replayed messages cannot take over or stall a run.

The agent follows the DDS participant that published the run's description
(rl_runtime.writer_ids): state and reward messages of any other writer are foreign, whatever
run id they carry. So a rogue that knows the run id (it is in the latched description) and
answers every action at once with "reward 1, terminated", a forged description of another env,
or a replayed bag (our own recording of another run, or bags/sample) leave the
training exactly what it is without them: the Q-table is the in-process run's with the same
seeds, and its greedy policy is near-optimal.
"""
import os
import re
import time

import numpy as np
from fault_suite import (AGENT_STATUS, CONVERGED, ENV_STATUS, agent_parameters,
                         exact_value, report, rogue_figure, rogue_hook, stop_rogue, train,
                         undisturbed_q_table, wait_log)
from std_msgs.msg import String

from rl_agent_node.agent_node import DESCRIPTION_GRACE, RESUBSCRIBE_PERIOD
from rl_bag.launch import Recording, bag_command
from rl_msgs_py import contract
from rl_runtime.run_launch import RunDescription, start_run

SAMPLE = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), 'bags',
                      'sample')
STREAM_TOPICS = ('state', 'reward', 'action', 'description')
REFUSED_RUN = re.compile(r'run ([0-9a-f]+) comes from a participant the graph does not show as '
                         r'/live/env_node')


def agent_log(run_harness):
    """The log of the agent started last (the live run's)."""
    return [p for p in run_harness.processes if p.name == 'agent_node'][-1].log()


def test_a_rogue_answering_every_action_with_a_forged_terminal_changes_nothing(run_harness):
    seed = 17
    start_forger, rogue = rogue_hook(run_harness, '/forged', 'forge-terminal',
                                     'forging terminals')
    monitor, _ = train(run_harness, '/forged', seed, start_forger)
    state_publishers = monitor.counter(AGENT_STATUS, 'state_publishers')   # env and rogue
    log = stop_rogue(rogue[0])
    answered = rogue_figure(log, 'answered')
    # Every forged reward and state is refused as another writer's (two per answer), or was
    # dropped by the middleware before the agent could take it: under load a repaired loss
    # delivers a burst of the rogue's answers at once, more than the reader's history holds.
    def refused_or_lost():
        return (monitor.counter(AGENT_STATUS, 'rejected_foreign')
                + monitor.counter(AGENT_STATUS, 'lost_foreign'))
    monitor.spin_until(lambda: refused_or_lost() >= 2 * answered, 10)
    foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
    lost_foreign = monitor.counter(AGENT_STATUS, 'lost_foreign')
    q = monitor.q_table
    exact = exact_value(q)
    report('forged_terminal', forged_answers=answered, agent_rejected_foreign=foreign,
           agent_lost_foreign=lost_foreign, agent_lost=monitor.counter(AGENT_STATUS, 'lost'),
           state_publishers=state_publishers,
           republished=monitor.counter(ENV_STATUS, 'republished'), exact_greedy=exact)
    assert answered > 1000, log        # most of the run's action messages (16 envs each)
    assert state_publishers == 2 and '2 publishers on state' in agent_log(run_harness)
    # (+2: a reward and a state sent just before the rogue stopped, not yet counted by it)
    assert 2 * answered <= foreign + lost_foreign <= 2 * answered + 2, \
        (foreign, lost_foreign, answered)
    assert np.array_equal(q, undisturbed_q_table(seed))
    assert exact >= CONVERGED


def test_a_forged_description_of_another_env_is_never_followed(run_harness):
    seed = 4
    start_forger, rogue = rogue_hook(run_harness, '/described', 'forge-description',
                                     'forged description')
    monitor, _ = train(run_harness, '/described', seed, start_forger)
    log = stop_rogue(rogue[0])
    q = monitor.q_table
    exact = exact_value(q)
    foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
    report('forged_description', forged_states=rogue_figure(log, 'sent'),
           agent_rejected_foreign=foreign, exact_greedy=exact)
    assert rogue_figure(log, 'sent') > 100 and foreign > 100
    assert 'env restarted' not in agent_log(run_harness)
    assert q.shape == (16, 4)
    assert np.array_equal(q, undisturbed_q_table(seed))
    assert exact >= CONVERGED


def record_short_run(run_harness, tmp_path) -> str:
    """A contract-2 bag of a short run in /recorded (100 training episodes)."""
    recording = Recording(str(tmp_path), name='recorded', namespace='/recorded',
                          ready_dir=str(tmp_path))
    monitor = run_harness.monitor('/recorded')
    env, agent = start_run(run_harness.launch, monitor, RunDescription(
        '/recorded', {'seed': 5}, agent_parameters(5, 100), recording=recording))
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 100, 300)
    recorder = next(p for p in run_harness.processes if p.name == 'recorder')
    for proc in (agent, env, recorder):
        assert proc.stop() == 0, proc.log()
    return recording.bag_dir


def player(run_harness, bag, source, target, name):
    topics = [f'{source}/{t}' for t in STREAM_TOPICS]
    cmd = [*bag_command('play'), bag, '--loop', '-r', '2.0',
           '--topics', *topics,
           '--remap', *[f'{source}/{t}:={target}/{t}' for t in STREAM_TOPICS]]
    return run_harness.launch.start(name, cmd)


def test_replayed_bags_are_foreign_to_the_live_run(run_harness, tmp_path):
    """Our own recording of another run, looping into the live namespace from before the env
    and agent start (so its description, latched, is the first one the agent sees), and
    bags/sample (a run of /sample/env_node) from when they are up, until training has ended.
    Both are another run's messages: refused as foreign, their descriptions as replayed."""
    bag = record_short_run(run_harness, tmp_path)
    seed, players = 13, []

    def start_player(monitor, *args):
        players.append(player(run_harness, *args))
        assert wait_log(players[-1], 'playing', monitor), players[-1].log()

    monitor, _ = train(run_harness, '/live', seed,
                       before_nodes=lambda m: start_player(m, bag, '/recorded', '/live',
                                                           'player_v2'),
                       before_start=lambda m: start_player(m, SAMPLE, '/sample', '/live',
                                                           'player_v1'))
    # Both players' descriptions reached the agent and were refused (two runs named).
    monitor.spin_until(lambda: len(set(REFUSED_RUN.findall(agent_log(run_harness)))) >= 2, 10)
    for proc in players:
        assert proc.poll() is None, proc.log()       # still looping: replayed throughout
    q = monitor.q_table
    exact = exact_value(q)
    agent_foreign = monitor.counter(AGENT_STATUS, 'rejected_foreign')
    env_foreign = monitor.counter(ENV_STATUS, 'rejected_foreign')
    # (a republish after a loss is the same message: the run stays the undisturbed one)
    report('replayed_bags', agent_rejected_foreign=agent_foreign,
           env_rejected_foreign=env_foreign, agent_lost=monitor.counter(AGENT_STATUS, 'lost'),
           republished=monitor.counter(ENV_STATUS, 'republished'), exact_greedy=exact)
    log = agent_log(run_harness)
    assert 'env restarted' not in log
    assert len(set(REFUSED_RUN.findall(log))) == 2, log   # each bag's run, refused
    assert 'a replayed bag' in log
    assert agent_foreign > 100 and env_foreign > 100  # the bags' states and actions
    assert np.array_equal(q, undisturbed_q_table(seed))
    assert exact >= CONVERGED


def test_a_description_writer_never_heard_from_is_subscribed_again_for_once(run_harness):
    """A latched description pushed out of the agent's reader is never sent again to it; the
    agent notices a description writer it never heard from and subscribes again, which also
    redelivers the env's. A writer that never publishes stands for the lost one here: it costs
    one new subscription, not one every period, and the run goes on."""
    monitor = run_harness.monitor('/silent')
    silent = monitor.create_publisher(String, '/silent/description', contract.LATCHED_QOS)
    start_run(run_harness.launch, monitor,
              RunDescription('/silent', {'seed': 3}, agent_parameters(3, 100)))
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 100, 300)
    patience = DESCRIPTION_GRACE + RESUBSCRIBE_PERIOD + 2
    assert monitor.spin_until(
        lambda: monitor.counter(AGENT_STATUS, 'description_resubscriptions') == 1, patience), \
        monitor.status(AGENT_STATUS)
    deadline = time.monotonic() + patience        # and no second one for the same writer
    monitor.spin_until(lambda: time.monotonic() > deadline, patience + 1)
    assert monitor.counter(AGENT_STATUS, 'description_resubscriptions') == 1
    log = agent_log(run_harness)
    assert log.count('writer(s) never arrived; subscribing again') == 1, log
    assert 'env found' in log and 'env restarted' not in log
    assert silent.get_subscription_count() >= 1
