"""``EXE --help`` for every executable the project installs: usage on standard output, exit 0,
and no ROS context, node or socket (tests/help_probe/sitecustomize.py, loaded by each process,
records any, and stops a process that initialises ROS before it can join a graph)."""
from __future__ import annotations

import importlib.metadata
import os
import subprocess

import pytest

from rl_runtime.launching import resolve_executable

HERE = os.path.dirname(__file__)
PROBE_PATH = os.path.join(HERE, 'help_probe')
# The commands that are nodes: their --help lists the node's parameters.
NODES = {'env_node', 'agent_node', 'a3c_learner', 'foxglove_bridge', 'bag record', 'bag play'}


def installed_executables() -> list[tuple[str, str]]:
    """(package, executable) for every console script of the workspace's packages."""
    found = set()
    for dist in importlib.metadata.distributions():
        package = dist.metadata['Name'].replace('-', '_')
        if package.startswith('rl_'):
            found.update((package, ep.name) for ep in dist.entry_points
                         if ep.group == 'console_scripts')
    return sorted(found)


EXECUTABLES = installed_executables()
# Every executable, and each verb of the bag command (ros2 bag's).
COMMANDS = [(p, e, ()) for p, e in EXECUTABLES] + [
    ('rl_bag', 'bag', (verb,)) for verb in ('record', 'play', 'info', 'analyze', 'learn',
                                            'rerun', 'recover', 'reindex')]


def test_every_node_executable_is_found():
    assert NODES <= {' '.join((exe, *verb)) for _, exe, verb in COMMANDS}


@pytest.mark.parametrize('package,executable,verb', COMMANDS,
                         ids=[' '.join((f'{p}/{e}', *v)) for p, e, v in COMMANDS])
def test_help_prints_usage_and_starts_no_ros(package, executable, verb, tmp_path):
    probe = tmp_path / 'probe'
    env = dict(os.environ, RL_HELP_PROBE=str(probe),
               PYTHONPATH=os.pathsep.join([PROBE_PATH, os.environ.get('PYTHONPATH', '')]))
    # ROS arguments that would make a node join a run, or bind a port, if --help started it.
    command = [resolve_executable(package, executable), *verb, '--help', '--ros-args',
               '-r', '__ns:=/help_probe', '-p', 'port:=8765']
    result = subprocess.run(command, env=env, capture_output=True, text=True, timeout=120)
    recorded = probe.read_text() if probe.exists() else ''
    name = ' '.join((executable, *verb))
    assert recorded == '', f'{name} --help: {recorded}'
    assert result.returncode == 0, result.stderr
    assert result.stdout.startswith('usage: '), result.stdout[:200]
    if name in NODES:
        assert f'{name} parameters' in result.stdout


@pytest.mark.parametrize('package,executable', [('rl_agent_node', 'agent_node'),
                                                ('rl_tools', 'topic')])
def test_help_into_a_reader_that_has_gone_is_no_error(package, executable):
    """``agent_node --help | head -3``: the reader closes the pipe before the text is out."""
    read_end, write_end = os.pipe()
    process = subprocess.Popen([resolve_executable(package, executable), '--help'],
                               stdout=write_end, stderr=subprocess.PIPE, text=True)
    os.close(write_end)
    os.close(read_end)      # long before the interpreter has started and written anything
    _, stderr = process.communicate(timeout=120)
    assert (process.returncode, stderr) == (0, '')
