"""What a bag needs to tell about its run so the run can be repeated. Pure: no rclpy.

Collected once by the recorder and stored as MCAP metadata records: the git commit of the
sources, the host and ROS environment, and the versions of every installed package.
"""
from __future__ import annotations

import importlib.metadata
import json
import os
import platform
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

from ament_index_python.packages import get_packages_with_prefixes

RUN_RECORD = 'rl_bag.run'
PACKAGES_RECORD = 'rl_bag.packages'
PARAMETERS_RECORD = 'rl_bag.parameters'
DESCRIPTION_RECORD = 'rl_bag.env_description'
RECORDER_STATS_RECORD = 'rl_bag.recorder_stats'
_ENV_KEYS = ('ROS_DISTRO', 'RMW_IMPLEMENTATION', 'ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE',
             'ROS_LOCALHOST_ONLY', 'PYTHONHASHSEED', 'OPENBLAS_CORETYPE')


def _git(args, cwd) -> str:
    try:
        out = subprocess.run(['git', *args], cwd=cwd, capture_output=True, text=True,
                             timeout=5, check=True)
    except (OSError, subprocess.SubprocessError):
        return ''
    return out.stdout.strip()


def git_state(directory: str | None = None) -> dict[str, str]:
    """Commit, branch and whether the work tree had uncommitted changes ('' when no git)."""
    cwd = directory or os.getcwd()
    commit = _git(['rev-parse', 'HEAD'], cwd)
    if not commit:
        return {'git_commit': '', 'git_branch': '', 'git_dirty': ''}
    return {'git_commit': commit, 'git_branch': _git(['rev-parse', '--abbrev-ref', 'HEAD'], cwd),
            # Recordings are data, not sources: a bag being rewritten is no local change.
            'git_dirty': 'true' if _git(['status', '--porcelain', '--untracked-files=no', '--',
                                         '.', ':(exclude)bags'], cwd) else 'false'}


# What a rerun does not depend on: recordings and prose.
NOT_SOURCES = (':(top,exclude)bags', ':(top,exclude)docs', ':(top,exclude)*.md')


def sources_differ(commit: str, other: str, directory: str | None = None) -> bool | None:
    """Whether any source file differs between two commits (recordings and docs aside); None
    when git cannot tell (a commit unknown to this repository, no git)."""
    try:
        out = subprocess.run(['git', 'diff', '--quiet', commit, other, '--', ':(top)',
                              *NOT_SOURCES], cwd=directory or os.getcwd(),
                             capture_output=True, timeout=30)
    except (OSError, subprocess.SubprocessError):
        return None
    return {0: False, 1: True}.get(out.returncode)


def workspace_packages(prefix_marker: str = 'rl_') -> dict[str, str]:
    """Version (from package.xml) of each ament package named ``rl_*`` in the ament index."""
    try:
        packages = get_packages_with_prefixes()
    except OSError:      # no AMENT_PREFIX_PATH
        return {}
    out = {}
    for name, prefix in sorted(packages.items()):
        if not name.startswith(prefix_marker):
            continue
        try:
            root = ET.parse(Path(prefix, 'share', name, 'package.xml')).getroot()
            out[name] = (root.findtext('version') or '').strip()
        except (OSError, ET.ParseError):
            out[name] = ''
    return out


def python_packages() -> dict[str, str]:
    found = {}
    for dist in importlib.metadata.distributions():
        name = dist.metadata['Name']
        if name:
            found.setdefault(name, dist.version)
    return dict(sorted(found.items(), key=lambda kv: kv[0].lower()))


def run_record(git_dir: str | None, recorder_parameters: dict, argv: list[str]) -> dict:
    record = {
        'started_at_ns': str(time.time_ns()),
        'started_at': time.strftime('%Y-%m-%dT%H:%M:%S%z'),
        'hostname': platform.node(),
        'platform': platform.platform(),
        'python': sys.version.split()[0],
        'command': json.dumps(argv),
        'working_directory': os.getcwd(),
        'recorder_parameters': json.dumps(recorder_parameters, sort_keys=True),
        **git_state(git_dir),
    }
    record.update({key.lower(): os.environ.get(key, '') for key in _ENV_KEYS})
    return record


def packages_record() -> dict:
    return {'workspace': json.dumps(workspace_packages(), sort_keys=True),
            'python': json.dumps(python_packages(), sort_keys=True)}
