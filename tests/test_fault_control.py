"""Control from outside cannot go unnoticed (issue 25, item 9): a runtime parameter change of
the agent (`mode := eval` stops training) and every env `reset` are logged at WARN and
counted; a reset flood costs a bounded number of log lines; with `lock_control` on, both are
refused (and `release_env` too) and training goes on."""
import re
import time

import pytest
from fault_suite import AGENT_STATUS, ENV_STATUS, NUM_ENVS, report
from std_srvs.srv import Trigger

from rl_runtime.control import LOCK_PARAMETER, LOG_PERIOD
from rl_runtime.run_launch import RunDescription, start_run

FLOOD = 20


def start(run_harness, namespace: str, lock: bool):
    monitor = run_harness.monitor(namespace)
    locked = {LOCK_PARAMETER: lock}
    # on_reset: the launcher's reset starts the episodes, accepted even when locked.
    env, agent = start_run(run_harness.launch, monitor, RunDescription(
        namespace, {'num_envs': NUM_ENVS, **locked}, {'seed': 3, **locked}))
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= 50, 60), agent.log()
    return monitor, env, agent


def reset_flood(monitor) -> list:
    """FLOOD reset calls, each answered before the next."""
    replies = []
    for _ in range(FLOOD):
        future = monitor.env_reset.call_async(Trigger.Request())
        assert monitor.spin_until(future.done, 10)
        replies.append(future.result())
    return replies


def reset_lines(env) -> list[str]:
    return [line for line in env.log().splitlines() if 'reset called: ' in line]


def accounted(lines) -> int:
    """The calls the lines account for: the one each names and those it says it skipped."""
    return sum((0 if re.search(r'reset called: \d+ more call', line) else 1) +
               sum(int(n) for n in re.findall(r'(\d+) more call', line)) for line in lines)


def test_parameter_changes_and_resets_are_logged_and_counted(run_harness):
    started = time.monotonic()
    monitor, env, agent = start(run_harness, '/steered', lock=False)
    monitor.set_agent_parameters(mode='eval')
    assert monitor.spin_until(
        lambda: monitor.counter(AGENT_STATUS, 'parameter_changes') == 1, 10)
    assert "parameter change: mode := 'eval'" in agent.log()
    assert re.search(r"\[WARN\].*parameter change: mode := 'eval'", agent.log())

    replies = reset_flood(monitor)
    assert all(r.success and 'episodes restarted' in r.message for r in replies)
    # The launcher's start and the flood, every one counted; the lines, LOG_PERIOD apart at
    # least, account for every call once the last period is over.
    assert monitor.spin_until(lambda: monitor.counter(ENV_STATUS, 'resets') == FLOOD + 1, 10)
    assert monitor.spin_until(lambda: accounted(reset_lines(env)) == FLOOD + 1,
                              LOG_PERIOD + 5), reset_lines(env)
    lines = reset_lines(env)
    assert len(lines) <= 1 + (time.monotonic() - started) / LOG_PERIOD, lines
    assert all('[WARN]' in line for line in lines)
    assert monitor.counter(ENV_STATUS, 'resets_refused') == 0
    report('control_unlocked', parameter_changes=1, resets=FLOOD + 1, reset_log_lines=len(lines))
    assert agent.poll() is None and env.poll() is None


def test_a_locked_run_refuses_them_and_trains_on(run_harness):
    monitor, env, agent = start(run_harness, '/locked', lock=True)
    with pytest.raises(RuntimeError, match=LOCK_PARAMETER):
        monitor.set_agent_parameters(mode='eval')
    release = monitor.create_client(Trigger, '/locked/agent_node/release_env')
    assert release.wait_for_service(timeout_sec=10)
    reply = release.call_async(Trigger.Request())
    assert monitor.spin_until(reply.done, 10)
    assert not reply.result().success and LOCK_PARAMETER in reply.result().message
    replies = reset_flood(monitor)
    assert not any(r.success for r in replies)
    assert all(LOCK_PARAMETER in r.message for r in replies)

    # Training goes on, undisturbed.
    done = len(monitor.training_episodes())
    assert monitor.spin_until(lambda: len(monitor.training_episodes()) >= done + 50, 30)
    assert monitor.spin_until(
        lambda: monitor.counter(ENV_STATUS, 'resets_refused') == FLOOD
        and monitor.counter(AGENT_STATUS, 'parameter_changes_refused') == 1
        and monitor.counter(AGENT_STATUS, 'env_releases_refused') == 1, 10)
    assert monitor.counter(ENV_STATUS, 'resets') == 1          # the launcher's start
    assert monitor.counter(AGENT_STATUS, 'parameter_changes') == 0
    assert monitor.counter(AGENT_STATUS, 'env_releases') == 0
    log = agent.log()
    assert re.search(r"\[WARN\].*parameter change: mode := 'eval' refused", log), log
    assert 'mode train -> eval' not in log
    report('control_locked', parameter_changes_refused=1, resets_refused=FLOOD,
           reset_log_lines=len(reset_lines(env)))
    assert agent.poll() is None and env.poll() is None
