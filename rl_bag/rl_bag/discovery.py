"""Fast DDS participant announcements for the recorder and the player.

A DDS participant learns of another one from that one's announcements. Fast DDS sends a few at
start-up, then one every 3 s; a node started while the recorder already runs may therefore
publish for seconds before it knows the recorder, and those messages never reach the bag. The
recorder (and player) announce every 50 ms instead (config/recorder_fastdds.xml), so any node
started after them finds them before it publishes. Only our own process is affected, and only
when no other Fast DDS profile or RMW is configured, or the one configured is rl_runtime's
loopback profile (then config/recorder_fastdds_loopback.xml: the same, announcing every 50 ms).
"""
from __future__ import annotations

import os

from rl_bag.msgdefs import share_directory
from rl_runtime.isolation import FAST_DDS_RMW, PROFILE_VARIABLES, uses_loopback_profile


def use_fast_announcements(environ=os.environ) -> str:
    """Points Fast DDS at the recorder's profile (see config/recorder_fastdds.xml) unless
    another RMW or profile is configured; returns the profile used ('' if none)."""
    if environ.get('RMW_IMPLEMENTATION', FAST_DDS_RMW) != FAST_DDS_RMW:
        return ''
    if uses_loopback_profile(environ):
        name = 'recorder_fastdds_loopback.xml'
    elif any(environ.get(v) for v in PROFILE_VARIABLES):
        return ''
    else:
        name = 'recorder_fastdds.xml'
    share = share_directory('rl_bag')
    profile = '' if share is None else str(share / 'config' / name)
    if profile and os.path.isfile(profile):
        environ[PROFILE_VARIABLES[0]] = profile
        return profile
    return ''
