"""The run monitor (what the demos, launchers and tests read a run through) cannot be fed
forged statistics or diagnostics (issue 25, item 5): it binds the agent and the env to their
writers' participants as the agent binds its env (rl_runtime.node_binding). Two rogues, one
calling itself ``agent_node`` in the run's namespace, one named ``rogue``, both started once
the monitor has heard from the agent and the env, publish 1,000 successful evaluation
episodes in one ``episode_stats`` message and diagnostics under the env's and the agent's status names, ten times a second,
through a whole training run: every one is refused and counted, the monitor's episodes are
the agent's alone, its counters the nodes' own, and the Q-table the undisturbed run's."""
import numpy as np
from fault_suite import (AGENT_STATUS, CONVERGED, ENV_STATUS, EPISODES, exact_value, report,
                         rogue_figure, start_rogue, stop_rogue, train, undisturbed_q_table,
                         wait_log)


def test_forged_episode_stats_and_diagnostics_are_refused_by_the_monitor(run_harness):
    seed, ns, rogues = 17, '/watched', []

    def start_rogues(monitor):
        # Once the monitor has heard from both nodes: of two participants of one name, the
        # first one heard from is followed (identification, not authentication).
        assert monitor.spin_until(lambda: monitor.status(AGENT_STATUS)
                                  and monitor.status(ENV_STATUS), 60)
        for name in ('agent_node', 'rogue'):
            rogues.append(start_rogue(run_harness, ns, 'forge-stats', '--name', name,
                                      name=f'forger_{name}'))
        for proc in rogues:
            assert wait_log(proc, 'forging statistics', monitor), proc.log()
    monitor, _ = train(run_harness, ns, seed, start_rogues)
    sent = sum(rogue_figure(stop_rogue(proc), 'sent') for proc in rogues)
    episodes = [(e['env_index'], e['episode_id']) for e in monitor.episodes]
    q = monitor.q_table
    exact = exact_value(q)
    report('forged_monitoring', forged_sent=sent, monitor_refused=monitor.refused,
           monitor_episodes=len(episodes), exact_greedy=exact)
    assert sent > 100 and monitor.refused > 100
    # Every episode once: none of the forged (env 0, episodes 0..999, all evaluation, won).
    assert len(set(episodes)) == len(episodes)
    # (the batch that reaches EPISODES may end a few more: 16 envs)
    trained = len(monitor.training_episodes())
    # (the agent's diagnostics, once a second, may come later than its last statistics)
    assert trained >= EPISODES and monitor.spin_until(
        lambda: monitor.counter(AGENT_STATUS, 'train_episodes') == trained, 30), \
        (trained, monitor.counter(AGENT_STATUS, 'train_episodes'))
    assert monitor.counter(ENV_STATUS, 'rejected_foreign') != 999
    assert np.array_equal(q, undisturbed_q_table(seed))
    assert exact >= CONVERGED
