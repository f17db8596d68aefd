"""scripts/setup.sh: a clear message when there is no Python 3.12, and a quick no-op re-run."""
import os
import subprocess
import time

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.mark.skipif(any(os.path.exists(p) for p in ('/usr/bin/python3.12',
                                                     '/usr/local/bin/python3.12')),
                    reason='a system Python 3.12 exists here')
def test_without_python_312_it_says_what_to_install(tmp_path):
    env = {'PATH': '/usr/bin:/bin', 'HOME': str(tmp_path), 'PYENV_ROOT': str(tmp_path / 'no'),
           'RL_VENV': str(tmp_path / 'venv')}
    result = subprocess.run(['bash', os.path.join(ROOT, 'scripts', 'setup.sh')], env=env,
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 1
    assert 'no CPython 3.12 found' in result.stderr
    assert 'pyenv install 3.12' in result.stderr and 'PYTHON312=' in result.stderr
    assert not (tmp_path / 'venv').exists()


def test_rerun_with_nothing_changed_is_quick():
    setup = ['bash', os.path.join(ROOT, 'scripts', 'setup.sh')]
    subprocess.run(setup, capture_output=True, text=True, timeout=600, check=True)
    start = time.monotonic()
    result = subprocess.run(setup, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    # Nothing to install and nothing to build: neither step announces itself.
    assert 'installing' not in result.stdout and 'colcon build' not in result.stdout
    print(f'no-op setup took {time.monotonic() - start:.1f} s')


# (without a range, the loopback profile and SYSTEM_DEFAULT: rl_runtime/test/test_launching.py)
@pytest.mark.parametrize('chosen,expected', [(None, 'SYSTEM_DEFAULT'), ('SUBNET', 'SUBNET')])
def test_ros_env_keeps_discovery_on_this_machine_unless_the_user_chose(chosen, expected):
    env = {k: v for k, v in os.environ.items() if k != 'ROS_AUTOMATIC_DISCOVERY_RANGE'}
    if chosen:
        env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = chosen
    result = subprocess.run([os.path.join(ROOT, 'scripts', 'ros_env.sh'), 'printenv',
                             'ROS_AUTOMATIC_DISCOVERY_RANGE'], env=env, capture_output=True,
                            text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == expected
