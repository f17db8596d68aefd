"""No foreign message can crash or bloat a node (issue 25, item 2): a fuzzer sends 1,500
random mutations of each of seven kinds of message (descriptions, models, states, rewards,
actions, gradients, episode statistics: 10,500 in all, as fast as one publisher goes) into a
live Q-learning run (env and agent, the agent with a stopping rule so that it reads models)
and a live A3C learner with one worker. The fuzzer calls itself ``env_node`` in the run's
namespace, so the agent decodes its descriptions and models instead of refusing them by node.
No node exits, each node's resident memory stays within a bound, each refuses and counts,
and both runs train on."""
import os

from fault_suite import (AGENT_STATUS, ENV_STATUS, agent_parameters, report, rogue_figure,
                         start_rogue, stop_rogue, wait_log)

from rl_experiments.a3c_nodes import LEARNER_STATUS, start_learner, start_worker
from rl_runtime.run_launch import RunDescription, start_run

NS, A3C = '/fuzz', '/fuzz/a3c'
COUNT = 1500
# The most a node's resident memory may grow by under the fuzz: the middleware's histories
# (100 or 1000 samples per reader and writer) grow to the largest messages seen.
RSS_GROWTH_MB = 64


def rss_mb(proc) -> float:
    """Resident memory of a launched process and the processes of its group, in MB."""
    total = 0
    for entry in os.listdir('/proc'):
        if not entry.isdigit():
            continue
        try:
            with open(f'/proc/{entry}/stat') as f:
                group = int(f.read().rsplit(')', 1)[1].split()[2])
            if group != proc.pid:
                continue
            with open(f'/proc/{entry}/status') as f:
                total += next(int(line.split()[1]) for line in f if line.startswith('VmRSS'))
        except (OSError, StopIteration, ValueError, IndexError):
            continue            # gone meanwhile, or a kernel thread
    return total / 1024


def refused(status: dict) -> int:
    return sum(v for k, v in status.items() if k.startswith('rejected_')
               and isinstance(v, int))


def test_ten_thousand_fuzzed_messages_crash_nothing_bloat_nothing_and_training_goes_on(
        run_harness):
    monitor = run_harness.monitor(NS)
    learner_monitor = run_harness.monitor(A3C)
    launch = run_harness.launch
    # A stopping rule that never stops (an optimum above any value): the agent reads models
    # and trains on for as long as the test needs.
    env, agent = start_run(launch, monitor, RunDescription(
        NS, {'seed': 2, 'num_envs': 4}, agent_parameters(
            2, 0, stop_rule='converged', stop_optimum=1.0, plateau_patience=0)))
    learner = start_learner(launch, A3C)
    worker_env, worker = start_worker(launch, A3C, 0, seed=0)
    nodes = {'env': env, 'agent': agent, 'learner': learner, 'worker_env': worker_env,
             'worker': worker}

    def version():
        return learner_monitor.counter(LEARNER_STATUS, 'version')

    def both(predicate):
        learner_monitor.spin_once(0.01)
        return predicate()
    assert monitor.spin_until(lambda: both(lambda: len(monitor.training_episodes()) >= 100
                                           and version() >= 20), 180), \
        {name: proc.log(2000) for name, proc in nodes.items()}
    before = {name: rss_mb(proc) for name, proc in nodes.items()}
    rogue = start_rogue(run_harness, NS, 'fuzz', '--name', 'env_node', '--count', str(COUNT),
                        '--gradients', f'{A3C}/a3c_gradients', name='fuzzer')
    assert wait_log(rogue, 'rogue: fuzzed', monitor, 300), rogue.log()
    seconds = float(rogue.log().rsplit('rogue: fuzzed', 1)[1].split()[2])

    def trained():   # the agent's own count (the fuzz forges episode statistics too)
        return monitor.counter(AGENT_STATUS, 'train_episodes')
    episodes, at = trained(), version()
    # Training goes on after the fuzz: more episodes, more applied gradients.
    assert monitor.spin_until(lambda: both(lambda: trained() >= episodes + 100
                                           and version() >= at + 20), 120)
    monitor.spin_until(lambda: both(lambda: False), 1.5)        # the last diagnostics
    after = {name: rss_mb(proc) for name, proc in nodes.items()}
    log = stop_rogue(rogue)
    for name, proc in nodes.items():
        assert proc.poll() is None, f'{name} exited: {proc.log(3000)}'
        assert 'Traceback' not in proc.log(), proc.log()
    growth = {name: after[name] - before[name] for name in nodes}
    agent_status = monitor.status(AGENT_STATUS)
    env_status = monitor.status(ENV_STATUS)
    learner_status = learner_monitor.status(LEARNER_STATUS)
    report('fuzz', sent=rogue_figure(log, 'sent'), seconds=seconds,
           agent_refused=refused(agent_status),
           agent_lost_foreign=agent_status.get('lost_foreign', 0),
           env_refused=refused(env_status), env_lost=env_status.get('lost', 0),
           learner_refused=refused(learner_status),
           learner_applied=learner_status.get('gradients_applied', 0),
           monitor_refused=monitor.refused + monitor.rejected,
           **{f'{name}_rss_mb': round(after[name]) for name in nodes},
           **{f'{name}_rss_growth_mb': round(growth[name], 1) for name in nodes})
    assert rogue_figure(log, 'sent') == 7 * COUNT
    assert max(growth.values()) <= RSS_GROWTH_MB, growth
    # Each node took the fuzz and refused it, counted by reason.
    assert refused(agent_status) > 0 and refused(env_status) > 0
    assert refused(learner_status) > 0 and monitor.refused + monitor.rejected > 0
