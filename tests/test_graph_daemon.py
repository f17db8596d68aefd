"""The graph daemon: started on first use of a list verb, it answers topic, node, service and
param list, and the lifecycle verbs, as the tools do without it, and stops on `daemon stop`
(and at the end of every test: tests/ros_harness.DomainLease)."""
from __future__ import annotations

import os
import subprocess
import time

from rl_runtime.launching import resolve_executable
from rl_tools import daemon


def tool(env, name, *args) -> str:
    result = subprocess.run([resolve_executable('rl_tools', name), *args], env=env,
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    return result.stdout


def ours(listing: str) -> str:
    """The lines of the test's namespace (with a param list's indented lines under them): a
    participant of an earlier test on this domain, killed, stays in the graph until its lease
    ends."""
    kept, keep = [], False
    for line in listing.splitlines(keepends=True):
        if not line.startswith(' '):
            keep = line.startswith('/gd/')
        if keep:
            kept.append(line)
    return ''.join(kept)


def test_list_verbs_answer_from_the_daemon_as_without_it(run_harness):
    env = run_harness.env
    run_harness.start_agent(namespace='/gd')
    domain = int(env['ROS_DOMAIN_ID'])
    assert tool(env, 'daemon', 'status') == 'The daemon is not running\n'
    # The first list call discovers the graph itself and starts the daemon for the next.
    direct = ours(tool(env, 'node', 'list'))
    assert direct == '/gd/agent_node\n'
    deadline = time.monotonic() + 60
    while (running := daemon.status(domain)) is None:   # it is still starting
        assert time.monotonic() < deadline, 'the daemon did not start'
        time.sleep(0.1)
    assert running is not None and running['discovery'] == daemon.discovery_setting(env)
    assert tool(env, 'daemon', 'start') == 'The daemon is already running\n'
    # Its own node is hidden, as the tools' are; -a shows it.
    assert ours(tool(env, 'node', 'list')) == direct
    assert '/_ros2cli_daemon_rl_tools' in tool(env, 'node', 'list', '-a').splitlines()
    for verb in (['topic', 'list', '-t'], ['service', 'list'], ['param', 'list', '--param-type']):
        from_daemon = ours(tool(env, *verb))
        assert from_daemon and from_daemon == ours(tool(env, *verb, '--no-daemon')), verb
    assert '/gd/action [std_msgs/msg/Int64MultiArray]' in tool(env, 'topic', 'list', '-t')
    assert '  mode (type: string)' in tool(env, 'param', 'list', '--param-type')
    # `param list | head -3`: the reader has gone before the tool writes; no error for that.
    read_end, write_end = os.pipe()
    lister = subprocess.Popen([resolve_executable('rl_tools', 'param'), 'list'], env=env,
                              stdout=write_end, stderr=subprocess.PIPE, text=True)
    os.close(write_end)
    os.close(read_end)
    stderr = lister.communicate(timeout=120)[1]
    assert (lister.returncode, stderr) == (0, '')
    assert tool(env, 'daemon', 'stop') == 'The daemon has been stopped\n'
    assert daemon.process_gone(running['pid'])
    assert tool(env, 'daemon', 'status') == 'The daemon is not running\n'


def test_lifecycle_verbs_answer_from_the_daemon_as_without_it(run_harness):
    env = run_harness.env
    run_harness.start_env(namespace='/gd', parameters={'autostart': False})
    domain = int(env['ROS_DOMAIN_ID'])
    assert tool(env, 'daemon', 'start') == 'The daemon has been started\n'
    # Through the daemon, which waits for the node as the direct call does.
    assert tool(env, 'lifecycle', 'get', '/gd/env_node') == 'unconfigured [1]\n'
    assert tool(env, 'lifecycle', 'set', '/gd/env_node', 'configure') == \
        'Transitioning successful\n'
    assert tool(env, 'lifecycle', 'list', '/gd/env_node').startswith(
        '- cleanup [2]\n\tStart: inactive\n\tGoal: cleaningup\n')
    assert ours(tool(env, 'lifecycle', 'nodes')) == '/gd/env_node\n'
    every = subprocess.run([resolve_executable('rl_tools', 'lifecycle'), 'get'], env=env,
                           capture_output=True, text=True, timeout=120)
    assert ours(every.stdout) == '/gd/env_node: inactive [2]\n', every.stderr
    # The nodes that get asked: those that answered (stdout), and any lifecycle node a killed
    # participant of an earlier test left in the graph: its call fails (said on stderr), in
    # the daemon (not counted as answered) or in the verb after the daemon's answer.
    states = len(every.stdout.splitlines())
    failed = every.stderr.count('Exception while calling service of node')
    answered = daemon.status(domain)['answered']
    # get; set: transitions, change; list; get of every node
    assert answered['wait_for_node'] == 3, answered
    assert 4 + states <= answered['lifecycle'] <= 4 + states + failed, (answered, every.stderr)
    # Without it: the same answers, and the daemon asked nothing more.
    for verb, lines in ((['get', '/gd/env_node'], str), (['list', '/gd/env_node', '-a'], str),
                        (['nodes'], ours)):
        from_daemon = lines(tool(env, 'lifecycle', *verb))
        assert from_daemon and from_daemon == lines(
            tool(env, 'lifecycle', *verb, '--no-daemon')), verb
    answered_after = daemon.status(domain)['answered']
    assert answered_after['lifecycle'] == answered['lifecycle'] + 2
    assert answered_after['wait_for_node'] == answered['wait_for_node'] + 2


def test_a_daemon_stopped_while_it_starts_is_stopped(ros_domain):
    """The lock is taken before the daemon's process starts: a stop (a test's end, after a
    verb that started one) does not miss a daemon that does not answer yet."""
    domain = int(ros_domain['ROS_DOMAIN_ID'])
    daemon.spawn(ros_domain)
    assert daemon.lock_held(domain)
    assert daemon.stop(domain)   # it did not answer yet: stop waits for it, then stops it
    assert not daemon.lock_held(domain) and daemon.status(domain) is None
