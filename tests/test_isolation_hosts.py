"""A run kept on this machine is out of reach of another host, even one that names it as a
static peer (issue 25, item 8).

The victim (env and agent) runs on host a with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``;
the attacker on host b uses ``SUBNET``, UDP only and ``ROS_STATIC_PEERS=<a's address>``,
counts the run's descriptions and states it receives and answers every state with an action
(tests/rogue.py eavesdrop). LOCALHOST alone limits automatic discovery only, and the attacker
gets the run; with the loopback profile our scripts and launchers give instead, nothing
crosses, and every UDP socket of the victim's host is bound to 127.0.0.1.
"""
import json
import os
import subprocess
import sys

import numpy as np
import pytest

from fault_suite import NUM_ENVS, ROGUE, agent_parameters, stop_rogue
from netns import UDP_ONLY_PROFILE, TwoHosts, netns_available
from ros_harness import in_process_q_table
from rl_runtime.isolation import PROFILE_VARIABLES, isolated_environment
from rl_runtime.launching import NodeProcess, node_command, wait_until

SEED, EPISODES = 17, 300
PROBE = os.path.join(os.path.dirname(__file__), 'two_host_probe.py')
# The attacker announces itself to its static peer every 50 ms (Fast DDS: every 3 s after a
# first burst), so it finds the victim as soon as the victim's participants exist, however
# short the run.
ATTACKER_PROFILE = UDP_ONLY_PROFILE.replace(
    '<useBuiltinTransports>false</useBuiltinTransports>',
    '<useBuiltinTransports>false</useBuiltinTransports><builtin><discovery_config>'
    '<leaseAnnouncement><sec>0</sec><nanosec>50000000</nanosec></leaseAnnouncement>'
    '</discovery_config></builtin>')

pytestmark = pytest.mark.skipif(netns_available() is not None,
                                reason=f'no network namespaces: {netns_available()}')


def received(log: str) -> dict:
    """The attacker's ``rogue: received D descriptions S states`` and ``rogue: sent N``."""
    words = log.rsplit('rogue: received', 1)[-1].split()
    return {'descriptions': int(words[0]), 'states': int(words[2]), 'actions': int(words[6])}


def udp_sockets(hosts, host: str) -> list[str]:
    """The local addresses of the UDP sockets open on ``host`` (``ss``, part of iproute2)."""
    out = subprocess.run(hosts.command(host, ['ss', '-Hunl']), capture_output=True, text=True,
                         check=True).stdout
    return [line.split()[3] for line in out.splitlines()]


def attack(ros_domain, tmp_path, victim_env):
    """Runs the victim on host a under ``victim_env`` and the attacker on host b; returns (what
    the attacker received and sent, the probe's view of the victim's run, the addresses of the
    UDP sockets on host a once the run has trained)."""
    out = tmp_path / 'seen.json'
    procs = {}
    with TwoHosts(str(tmp_path)) as hosts:
        (tmp_path / 'attacker.xml').write_text(ATTACKER_PROFILE)
        attacker_env = {**hosts.env(ros_domain), 'ROS_STATIC_PEERS': hosts.addresses['a'],
                        'FASTRTPS_DEFAULT_PROFILES_FILE': str(tmp_path / 'attacker.xml')}

        def start(host, name, cmd, env):
            procs[name] = NodeProcess(name, hosts.command(host, cmd), env=env,
                                      log_path=str(tmp_path / f'{name}.log'))
        try:
            start('b', 'attacker', [sys.executable, ROGUE, '/victim', 'eavesdrop'], attacker_env)
            assert wait_until(lambda: 'rogue: eavesdropping' in procs['attacker'].log(), 60), \
                procs['attacker'].log()
            start('a', 'env', node_command('rl_env_node', 'env_node', namespace='/victim',
                                           parameters={'seed': SEED, 'num_envs': NUM_ENVS}),
                  victim_env)
            start('a', 'agent', node_command('rl_agent_node', 'agent_node',
                                             namespace='/victim',
                                             parameters=agent_parameters(SEED, EPISODES)),
                  victim_env)
            start('a', 'probe', [sys.executable, PROBE, '/victim', '1', str(out), '120'],
                  victim_env)
            code = procs['probe'].wait(timeout=180)
            sockets = udp_sockets(hosts, 'a')
            attacker_log = stop_rogue(procs['attacker'])
        finally:
            for proc in reversed(procs.values()):
                proc.stop()
    assert code == 0, procs['agent'].log(2000) + procs['probe'].log(2000)
    return received(attacker_log), json.loads(out.read_text()), sockets


def on_localhost(env: dict) -> dict:
    """``env`` as a user has it who chose LOCALHOST and no Fast DDS profile."""
    return {**{k: v for k, v in env.items() if k not in PROFILE_VARIABLES},
            'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}


def test_localhost_alone_lets_a_static_peer_in(ros_domain, tmp_path):
    """The attack of the issue: the premise of the next test (its attacker can reach a run)."""
    got, seen, sockets = attack(ros_domain, tmp_path, on_localhost(ros_domain))
    print(f'\nISOLATION localhost_only: {got}, env action_publishers='
          f'{seen["env_status"]["action_publishers"]}, udp sockets {sockets}')
    assert got['descriptions'] >= 1 and got['states'] > 0 and got['actions'] > 0
    assert seen['env_status']['action_publishers'] == 2
    assert any(not address.startswith('127.0.0.1:') for address in sockets)


def test_the_loopback_profile_lets_nothing_cross(ros_domain, tmp_path):
    """The environment a user who chose LOCALHOST gets from scripts/ros_env.sh or our
    launchers."""
    got, seen, sockets = attack(ros_domain, tmp_path, isolated_environment(
        on_localhost(ros_domain)))
    print(f'\nISOLATION loopback_profile: {got}, udp sockets {sockets}')
    assert got == {'descriptions': 0, 'states': 0, 'actions': 0}
    assert sockets and all(address.startswith('127.0.0.1:') for address in sockets)
    env_status = seen['env_status']
    assert env_status['action_publishers'] == 1 and env_status['rejected_foreign'] == 0
    # The run is the undisturbed one: exactly the same seeded run without ROS.
    assert np.array_equal(np.array(seen['q_table']),
                          in_process_q_table(SEED, EPISODES, num_envs=NUM_ENVS))
