"""An agent killed mid-training (SIGKILL: nothing is saved on the way out) and started again
with the very same command line continues from its last periodic checkpoint: the episode count
and epsilon go on from there, training ends at the budget, and the policy is near-optimal."""
import signal

import numpy as np
from fault_suite import CONVERGED, exact_value, report
from ros_harness import TRAINING_PARAMS

from rl_agent_node import checkpoints

# 16 envs in every message: the same training in a sixteenth of the round trips.
EPISODES, EVERY, NUM_ENVS = 3000, 100, 16
AGENT_STATUS = 'agent_node: env input'


def test_a_killed_agent_restarted_with_the_same_command_line_resumes(run_harness, tmp_path):
    ns = '/resume'
    path = str(tmp_path / 'agent.npz')
    # resume: load the checkpoint when it exists, start fresh when it does not.
    # The stopping rule only keeps the best policy it evaluated (no stop before the budget): a
    # constant step size leaves the learner's last table below 0.70 in about one run of ten.
    parameters = {'seed': 5, 'train_episodes': EPISODES, 'save_path': path, 'resume': True,
                  'checkpoint_every': EVERY, 'q_table_every': 0, 'stop_rule': 'converged',
                  'min_train_episodes': EPISODES, **TRAINING_PARAMS}
    run_harness.start_env(namespace=ns, parameters={'seed': 5, 'num_envs': NUM_ENVS,
                                                   'republish_period': 0.3})
    agent = run_harness.start_agent(namespace=ns, parameters=parameters)
    monitor = run_harness.monitor(ns)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 4 * EVERY + 50, 300)
    assert 'started from' not in agent.log()              # no checkpoint yet: fresh

    agent.popen.send_signal(signal.SIGKILL)
    agent.wait(10)
    saved, algorithm_state = checkpoints.load(path)
    # Stats the killed agent sent may still be on their way, or held by the monitor until the
    # graph names their writer: read the count once it is still and nothing is held.
    seen = -1
    while seen != len(monitor.episodes) or monitor.held or monitor.standby:
        seen = len(monitor.episodes)
        monitor.spin_until(lambda: False, 1.0)
    seen = len(monitor.training_episodes())
    # Written every EVERY training episodes (by the next 0.2 s housekeeping timer after it).
    assert EVERY <= saved.train_episodes_done <= seen
    saved_epsilon = float(algorithm_state['epsilon'])
    assert saved_epsilon < 1.0

    again = run_harness.start_agent(namespace=ns, parameters=parameters)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) > seen, 60)
    assert f'started from {path} ({saved.train_episodes_done} training episodes done' \
        in again.log()
    # Epsilon goes on from the checkpoint's (decayed once per episode since), not from 1.
    first_after = monitor.training_episodes()[seen]
    assert first_after['epsilon'] <= saved_epsilon + 1e-12
    assert first_after['epsilon'] >= saved_epsilon * TRAINING_PARAMS['epsilon_decay'] ** 5

    # The budget counts the episodes before the kill: the second agent trains only the rest
    # (and the episodes the other envs were in when it reached the budget end as they began).
    assert monitor.spin_until(lambda: bool(monitor.evaluation_episodes()), 600)
    trained_after = len(monitor.training_episodes()) - seen
    assert trained_after <= EPISODES - saved.train_episodes_done + NUM_ENVS - 1 + 5
    final, _ = checkpoints.load(path)
    # Every env's last training episode counts, however many of them the message that
    # reached the budget ended: at most one more per other env.
    assert EPISODES <= final.train_episodes_done <= EPISODES + NUM_ENVS - 1
    assert monitor.spin_until(lambda: monitor.q_tables_received >= 1, 30)
    exact = exact_value(np.asarray(monitor.q_table))
    report('checkpoint_resume', killed_after=seen, resumed_from=saved.train_episodes_done,
           epsilon_saved=saved_epsilon, epsilon_after=first_after['epsilon'],
           trained_after_restart=trained_after, exact_greedy=exact)
    assert exact >= CONVERGED
