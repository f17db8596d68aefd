"""Fast DDS participant announcements for the recorder and the player.

A DDS participant learns of another one from that one's announcements. Fast DDS sends a few at
start-up, then one every 3 s; a node started while the recorder already runs may therefore
publish for seconds before it knows the recorder, and those messages never reach the bag. The
recorder (and player) announce every 50 ms instead (config/recorder_fastdds.xml), so any node
started after them finds them before it publishes. Only our own process is affected, and only
when no other Fast DDS profile or RMW is configured.
"""
from __future__ import annotations

import os

from rl_bag.msgdefs import share_directory

PROFILE_VARIABLES = ('FASTRTPS_DEFAULT_PROFILES_FILE', 'FASTDDS_DEFAULT_PROFILES_FILE')


def use_fast_announcements(environ=os.environ) -> str:
    """Points Fast DDS at the recorder's profile (see config/recorder_fastdds.xml) unless
    another RMW or profile is configured; returns the profile used ('' if none)."""
    if any(environ.get(v) for v in PROFILE_VARIABLES) or \
            environ.get('RMW_IMPLEMENTATION', 'rmw_fastrtps_cpp') != 'rmw_fastrtps_cpp':
        return ''
    share = share_directory('rl_bag')
    profile = '' if share is None else str(share / 'config' / 'recorder_fastdds.xml')
    if profile and os.path.isfile(profile):
        environ[PROFILE_VARIABLES[0]] = profile
        return profile
    return ''
