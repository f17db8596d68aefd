"""Either node may disappear and come back: nothing deadlocks and training picks up.

What happens: the env keeps its episode and publishes the awaited state again every
republish_period while no valid action arrives, so a restarted agent is answered within that
period; an agent that loses its env keeps waiting, and when a new env appears (a new run_id in
the latched description) it forgets the old episode and follows the new one from step 0.
"""
import signal


def test_agent_restart_and_env_restart(run_harness):
    ns = '/recover'
    env = run_harness.start_env(namespace=ns, parameters={'republish_period': 0.3})
    agent = run_harness.start_agent(namespace=ns)
    monitor = run_harness.monitor(ns)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 30, 60)

    # 1. The agent dies mid-run; the env keeps serving; a new agent picks up at once.
    agent.popen.send_signal(signal.SIGKILL)
    agent.wait(10)
    monitor.spin_until(lambda: False, 2.0)     # drain what the dead agent had sent
    last_id = max(e['episode_id'] for e in monitor.training_episodes())
    assert env.poll() is None
    run_harness.start_agent(namespace=ns)
    assert monitor.spin_until(
        lambda: monitor.training_episodes()[-1]['episode_id'] > last_id + 20, 60)
    assert 'env found' in run_harness.log(run_harness.processes[-1])
    assert monitor.spin_until(
        lambda: monitor.counter('env_node: action input', 'republished') >= 1, 10)

    # 2. The env dies; the agent waits without error; a new env starts from episode 0.
    env.popen.send_signal(signal.SIGKILL)
    env.wait(10)
    monitor.spin_until(lambda: False, 2.0)     # drain what was sent before the env died
    n_before = len(monitor.training_episodes())
    assert run_harness.processes[-1].poll() is None          # the second agent still runs
    run_harness.start_env(namespace=ns)
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) > n_before + 20, 60)
    new_ids = [e['episode_id'] for e in monitor.training_episodes()[n_before:]]
    assert new_ids[:20] == list(range(20)) or new_ids[1:21] == list(range(1, 21))
    # The new env's latched description reaches the agent too (states may overtake it).
    assert monitor.spin_until(
        lambda: 'env restarted' in run_harness.log(run_harness.processes[-2]), 20)
