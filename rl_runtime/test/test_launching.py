"""The children of our launchers stay on this machine unless the user chose otherwise: LOCALHOST
discovery and the loopback-only Fast DDS profile (rl_runtime.isolation)."""
import os
import subprocess
import xml.etree.ElementTree as ET

import pytest

from rl_runtime.isolation import PROFILE_VARIABLES, isolated_environment, loopback_profile
from rl_runtime.launching import launch_environment

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def test_a_member_ending_with_a_code_it_may_end_with_fails_nothing_and_is_reported_once(
        tmp_path):
    """What the demo does with a recorder whose bag was cut short (exit 74): the run goes on,
    and the end is reported once; any other member's error (or its own other codes) still
    ends the launch."""
    import sys

    from rl_runtime.launching import Launch, NodeExited

    def member(code: int) -> list[str]:
        return [sys.executable, '-c', f'import sys; print("recorder: disk full"); '
                                      f'sys.exit({code})']

    ended = []
    with Launch(str(tmp_path)) as launch:
        recorder = launch.start('recorder', member(74), may_end=(74,), on_end=ended.append)
        recorder.wait()
        assert launch.failed() == []
        launch.check_alive()
        launch.check_alive()
        assert ended == [recorder] and 'recorder: disk full' in recorder.log()
        other = launch.start('other', member(74))      # no may_end: a failure
        other.wait()
        with pytest.raises(NodeExited, match='other exited with 74'):
            launch.check_alive()
        assert ended == [recorder]
    with Launch(str(tmp_path / 'again')) as launch:
        crashed = launch.start('recorder', member(1), may_end=(74,), on_end=ended.append)
        crashed.wait()
        assert launch.failed() == [crashed]
        with pytest.raises(NodeExited, match='recorder exited with 1'):
            launch.check_alive()


@pytest.mark.parametrize('chosen', [{}, {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}])
def test_discovery_stays_on_this_machine_by_default(chosen):
    env = launch_environment(chosen)
    assert env['FASTRTPS_DEFAULT_PROFILES_FILE'] == loopback_profile()
    # (LOCALHOST would make rmw_fastrtps add a UDP transport on every interface)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SYSTEM_DEFAULT'
    assert launch_environment(env) == env


@pytest.mark.parametrize('chosen', [{'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'},
                                    {'FASTRTPS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                                    {'FASTDDS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                                    {'RMW_IMPLEMENTATION': 'rmw_cyclonedds_cpp'}])
def test_what_the_user_chose_is_kept_and_opts_out_of_the_profile(chosen):
    env = launch_environment({**chosen, 'ROS_DOMAIN_ID': '42'})
    assert {k: env[k] for k in chosen} == chosen and env['ROS_DOMAIN_ID'] == '42'
    assert all(env.get(v) in (None, chosen.get(v)) for v in PROFILE_VARIABLES)
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == chosen.get('ROS_AUTOMATIC_DISCOVERY_RANGE',
                                                              'LOCALHOST')


def test_subnet_opens_a_run_that_inherited_the_profile():
    """A shell started through scripts/ros_env.sh has the profile; SUBNET chosen there wins."""
    inherited = launch_environment({})
    env = launch_environment({**inherited, 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'})
    assert env['ROS_AUTOMATIC_DISCOVERY_RANGE'] == 'SUBNET'
    assert not any(env.get(v) for v in PROFILE_VARIABLES)


def test_the_profile_uses_only_loopback_udp_and_shared_memory():
    profile = ET.parse(loopback_profile()).getroot()
    kinds = {d.findtext('f:transport_id', namespaces=NS): d
             for d in profile.iterfind('f:transport_descriptors/f:transport_descriptor', NS)}
    participant, = profile.iterfind('f:participant', NS)
    assert participant.get('is_default_profile') == 'true'
    rtps = participant.find('f:rtps', NS)
    assert rtps.findtext('f:useBuiltinTransports', namespaces=NS) == 'false'
    used = [t.text for t in rtps.iterfind('f:userTransports/f:transport_id', NS)]
    assert sorted(kinds[t].findtext('f:type', namespaces=NS) for t in used) == ['SHM', 'UDPv4']
    udp, = (kinds[t] for t in used if kinds[t].findtext('f:type', namespaces=NS) == 'UDPv4')
    assert [a.text for a in udp.iterfind('f:interfaceWhiteList/f:address', NS)] == ['127.0.0.1']
    # Discovery: unicast to this host's loopback only (no multicast locator, no other peer).
    builtin = rtps.find('f:builtin', NS)
    assert builtin.find('f:metatrafficMulticastLocatorList', NS) is None
    for locators in ('metatrafficUnicastLocatorList', 'initialPeersList'):
        assert [a.text for a in builtin.iterfind(f'f:{locators}/f:locator/f:udpv4/f:address',
                                                 NS)] == ['127.0.0.1']


@pytest.mark.parametrize('chosen,expected', [({}, 'fastdds_loopback.xml'),
                                             ({'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}, ''),
                                             ({'FASTRTPS_DEFAULT_PROFILES_FILE': '/mine.xml'},
                                              '/mine.xml')])
def test_ros_env_applies_the_same_rule(chosen, expected):
    env = {k: v for k, v in os.environ.items() if k not in PROFILE_VARIABLES
           and k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    result = subprocess.run([os.path.join(ROOT, 'scripts', 'ros_env.sh'), 'sh', '-c',
                             'echo "$FASTRTPS_DEFAULT_PROFILES_FILE"'], env={**env, **chosen},
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().endswith(expected) and (expected or not result.stdout.strip())
    assert isolated_environment({**env, **chosen}).get(
        'FASTRTPS_DEFAULT_PROFILES_FILE', '').endswith(expected)
