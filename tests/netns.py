"""Two hosts on one machine: network namespaces joined by a veth pair.

Each host gets a link-local address we assign ourselves (169.254.N.1 and 169.254.N.2) and a
multicast route, so DDS discovery (multicast) and data (unicast) cross the veth pair exactly as
between two machines on one link. No traffic goes anywhere else: the namespaces have no other
interface than their loopback and their end of the pair.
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


class TwoHosts:
    """``with TwoHosts(workdir) as hosts:`` then ``hosts.command('a', cmd)`` runs ``cmd`` on
    host a; ``hosts.env(base_env)`` is the environment both hosts' ROS processes need."""

    def __init__(self, workdir: str):
        tag = f'{os.getpid() % 100000}'
        self.names = {'a': f'rl{tag}a', 'b': f'rl{tag}b'}
        self.links = {'a': f'rlv{tag}a', 'b': f'rlv{tag}b'}
        subnet = 1 + os.getpid() % 250
        self.addresses = {'a': f'169.254.{subnet}.1', 'b': f'169.254.{subnet}.2'}
        self.profile = os.path.join(workdir, 'fastdds_udp_only.xml')

    def __enter__(self):
        with open(self.profile, 'w') as f:
            f.write(UDP_ONLY_PROFILE)
        try:
            for host in 'ab':
                _ip('netns', 'add', self.names[host])
            _ip('link', 'add', self.links['a'], 'type', 'veth', 'peer', 'name', self.links['b'])
            for host in 'ab':
                ns, link = self.names[host], self.links[host]
                _ip('link', 'set', link, 'netns', ns)
                _ip('-n', ns, 'addr', 'add', f'{self.addresses[host]}/24', 'dev', link)
                _ip('-n', ns, 'link', 'set', link, 'up', 'multicast', 'on')
                _ip('-n', ns, 'link', 'set', 'lo', 'up')
                _ip('-n', ns, 'route', 'add', '224.0.0.0/4', 'dev', link)
        except BaseException:
            self.__exit__()
            raise
        return self

    def __exit__(self, *exc):
        for host in 'ab':   # deleting a namespace deletes its end of the pair, and so the pair
            subprocess.run(['ip', 'netns', 'delete', self.names[host]], capture_output=True)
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
