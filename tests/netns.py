"""Hosts on one machine: network namespaces on one link (a bridge in a namespace of its own).

Each host gets a link-local address we assign ourselves (169.254.N.1, .2, ...) and a
multicast route, so DDS discovery (multicast) and data (unicast) cross the link exactly as
between machines on one switch. No traffic goes anywhere else: the namespaces have no other
interface than their loopback and their end of a veth pair to the bridge.
"""
from __future__ import annotations

import os
import shutil
import subprocess

# Fast DDS would use shared memory between processes on one machine; a UDP-only profile makes
# every byte cross the virtual link, as it would between two machines.
UDP_ONLY_PROFILE = """<?xml version="1.0" encoding="UTF-8" ?>
<profiles xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <transport_descriptors>
    <transport_descriptor>
      <transport_id>udp_only</transport_id>
      <type>UDPv4</type>
    </transport_descriptor>
  </transport_descriptors>
  <participant profile_name="udp_only_participant" is_default_profile="true">
    <rtps>
      <userTransports><transport_id>udp_only</transport_id></userTransports>
      <useBuiltinTransports>false</useBuiltinTransports>
    </rtps>
  </participant>
</profiles>
"""


def netns_available() -> str | None:
    """None when namespaces can be made here, else why not."""
    if shutil.which('ip') is None:
        return 'iproute2 (ip) is not installed'
    if os.geteuid() != 0:
        return 'creating network namespaces needs root'
    probe = f'rlprobe{os.getpid()}'
    made = subprocess.run(['ip', 'netns', 'add', probe], capture_output=True, text=True)
    if made.returncode != 0:
        return f'ip netns add failed: {made.stderr.strip()}'
    subprocess.run(['ip', 'netns', 'delete', probe], capture_output=True)
    return None


def _ip(*args: str) -> None:
    subprocess.run(['ip', *args], check=True, capture_output=True, text=True)


class Hosts:
    """``with Hosts(workdir, 'abc') as hosts:`` makes one network namespace per host, all on
    one link: a bridge in a namespace of its own (the switch) and a veth pair from each host to
    it, addresses 169.254.N.1, .2, ... that we assign ourselves. ``hosts.command('a', cmd)``
    runs ``cmd`` on host a; ``hosts.env(base_env)`` is the environment their ROS processes
    need. Nothing reaches any other network: a host has its loopback and its veth end only."""

    def __init__(self, workdir: str, names: str = 'ab'):
        tag = f'{os.getpid() % 100000}'
        self.hosts = list(names)
        self.names = {h: f'rl{tag}{h}' for h in self.hosts}
        self.switch = f'rl{tag}sw'
        self.links = {h: f'rlv{tag}{h}' for h in self.hosts}       # the host's end
        self.ports = {h: f'rlp{tag}{h}' for h in self.hosts}       # the switch's end
        subnet = 1 + os.getpid() % 250
        self.addresses = {h: f'169.254.{subnet}.{i + 1}' for i, h in enumerate(self.hosts)}
        self.profile = os.path.join(workdir, 'fastdds_udp_only.xml')

    def __enter__(self):
        with open(self.profile, 'w') as f:
            f.write(UDP_ONLY_PROFILE)
        try:
            _ip('netns', 'add', self.switch)
            _ip('-n', self.switch, 'link', 'add', 'br0', 'type', 'bridge')
            _ip('-n', self.switch, 'link', 'set', 'br0', 'up')
            for host in self.hosts:
                ns, link, port = self.names[host], self.links[host], self.ports[host]
                _ip('netns', 'add', ns)
                _ip('link', 'add', link, 'type', 'veth', 'peer', 'name', port)
                _ip('link', 'set', link, 'netns', ns)
                _ip('link', 'set', port, 'netns', self.switch)
                _ip('-n', self.switch, 'link', 'set', port, 'master', 'br0')
                _ip('-n', self.switch, 'link', 'set', port, 'up')
                _ip('-n', ns, 'addr', 'add', f'{self.addresses[host]}/24', 'dev', link)
                _ip('-n', ns, 'link', 'set', link, 'up', 'multicast', 'on')
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', link)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        # Deleting a namespace deletes the veth ends in it, and so the pairs.
        for ns in [*self.names.values(), self.switch]:
            subprocess.run(['ip', 'netns', 'delete', ns], capture_output=True)
        return False

    def command(self, host: str, cmd: list[str]) -> list[str]:
        return ['ip', 'netns', 'exec', self.names[host], *cmd]

    def env(self, base: dict) -> dict:
        env = dict(base)
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'SUBNET'
        env['FASTRTPS_DEFAULT_PROFILES_FILE'] = self.profile
        env.pop('ROS_LOCALHOST_ONLY', None)
        return env

    def bytes_sent(self, host: str) -> int:
        path = f'/sys/class/net/{self.links[host]}/statistics/tx_bytes'
        out = subprocess.run(['ip', 'netns', 'exec', self.names[host], 'cat', path],
                             capture_output=True, text=True, check=True)
        return int(out.stdout)


class TwoHosts(Hosts):
    """Two hosts on one link (see :class:`Hosts`)."""

    def __init__(self, workdir: str):
        super().__init__(workdir, 'ab')
