"""Two hosts on one machine, for tests: network namespaces joined by a veth pair.

Each host is a network namespace with its own loopback and one end of a veth pair carrying a
link-local address (169.254.<subnet>.1 and .2, made here and nowhere else), plus a multicast
route so DDS discovery (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET) works across the link and only
across it. Nothing else is reachable from either host. Needs root (``ip netns``); everything is
removed on exit, also after a failure.

    with TwoHosts() as hosts:
        env_proc = hosts.start('a', node_command(...), env=hosts.ros_env(domain_id), ...)
        hosts.link_bytes('b')   # bytes received / sent on host b's link
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess

from rl_bringup.processes import NodeProcess


def can_make_hosts() -> tuple[bool, str]:
    if os.geteuid() != 0:
        return False, 'network namespaces need root'
    if shutil.which('ip') is None:
        return False, "no 'ip' command (iproute2)"
    return True, ''


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


class TwoHosts:

    def __init__(self, subnet: int | None = None):
        tag = f'{os.getpid() % 100000}'
        self.netns = {'a': f'rlhost_{tag}_a', 'b': f'rlhost_{tag}_b'}
        self.link = {'a': f'rl{tag}a', 'b': f'rl{tag}b'}      # interface names <= 15 chars
        octet = subnet if subnet is not None else 100 + os.getpid() % 150
        self.address = {'a': f'169.254.{octet}.1', 'b': f'169.254.{octet}.2'}
        self.processes: list[NodeProcess] = []
        self.made: list[str] = []

    def __enter__(self) -> 'TwoHosts':
        try:
            for host in ('a', 'b'):
                _ip('netns', 'add', self.netns[host])
                self.made.append(self.netns[host])
            _ip('link', 'add', self.link['a'], 'type', 'veth', 'peer', 'name', self.link['b'])
            for host in ('a', 'b'):
                ns, dev = self.netns[host], self.link[host]
                _ip('link', 'set', dev, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{self.address[host]}/24', 'dev', dev)
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'link', 'set', dev, 'up')
                _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', dev)
        except BaseException:
            self.close()
            raise
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    def ros_env(self, domain_id: int, base: dict | None = None) -> dict:
        """The environment for ROS processes on either host: discovery over the link."""
        env = dict(os.environ if base is None else base)
        env.update(ROS_DOMAIN_ID=str(domain_id), ROS_AUTOMATIC_DISCOVERY_RANGE='SUBNET')
        env.pop('ROS_STATIC_PEERS', None)
        return env

    def command(self, host: str, cmd: list[str]) -> list[str]:
        return ['ip', 'netns', 'exec', self.netns[host], *cmd]

    def start(self, host: str, name: str, cmd: list[str], **kwargs) -> NodeProcess:
        proc = NodeProcess(name, self.command(host, cmd), **kwargs)
        self.processes.append(proc)
        return proc

    def link_bytes(self, host: str) -> tuple[int, int]:
        """(received, sent) bytes on the host's end of the link."""
        out = subprocess.run(['ip', '-n', self.netns[host], '-s', '-j', 'link', 'show', 'dev',
                              self.link[host]], check=True, capture_output=True, text=True)
        stats = json.loads(out.stdout)[0]['stats64']
        return int(stats['rx']['bytes']), int(stats['tx']['bytes'])

    def close(self) -> None:
        for proc in reversed(self.processes):
            proc.stop()
        self.processes.clear()
        for ns in reversed(self.made):   # deleting a namespace deletes its veth end too
            subprocess.run(['ip', 'netns', 'del', ns], capture_output=True)
        self.made.clear()
