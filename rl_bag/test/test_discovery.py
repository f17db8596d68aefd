"""The recorder's profiles: fast announcements, and for a run kept on this machine exactly the
transports and locators of rl_runtime's loopback profile."""
import os
import xml.etree.ElementTree as ET

from rl_bag.recorder import use_fast_announcements
from rl_runtime.isolation import loopback_profile

NS = {'f': 'http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles'}


def _without_announcements(path: str) -> str:
    """The profile as text with its participant's name and the announcement period left out."""
    root = ET.parse(path).getroot()
    participant = root.find('f:participant', NS)
    participant.set('profile_name', '')
    builtin = participant.find('f:rtps/f:builtin', NS)
    for config in builtin.findall('f:discovery_config', NS):
        builtin.remove(config)
    return ET.canonicalize(ET.tostring(root), strip_text=True)


def test_a_loopback_run_gets_the_loopback_recorder_profile():
    environ = {'FASTRTPS_DEFAULT_PROFILES_FILE': loopback_profile()}
    profile = use_fast_announcements(environ)
    assert os.path.basename(profile) == 'recorder_fastdds_loopback.xml'
    assert environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == profile
    assert _without_announcements(profile) == _without_announcements(loopback_profile())
    assert ET.parse(profile).getroot().find(
        'f:participant/f:rtps/f:builtin/f:discovery_config/f:leaseAnnouncement/f:nanosec',
        NS).text == '50000000'


def test_an_open_run_gets_the_open_profile_and_a_users_profile_is_kept():
    environ = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET'}
    assert os.path.basename(use_fast_announcements(environ)) == 'recorder_fastdds.xml'
    environ = {'FASTRTPS_DEFAULT_PROFILES_FILE': '/mine.xml'}
    assert use_fast_announcements(environ) == '' and \
        environ['FASTRTPS_DEFAULT_PROFILES_FILE'] == '/mine.xml'
