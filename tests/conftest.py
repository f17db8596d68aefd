"""Fixtures shared by the cross-package tests: DDS isolation and node processes."""
from __future__ import annotations

import os
import sys

import pytest

TESTS = os.path.dirname(os.path.abspath(__file__))


def pytest_collection_modifyitems(config, items):
    """Every test of this folder starts nodes or talks DDS: marker ``graph`` (``make
    test-fast`` runs ``-m 'not graph'``: the packages' pure tests)."""
    for item in items:
        if os.path.abspath(str(item.fspath)).startswith(TESTS + os.sep):
            item.add_marker(pytest.mark.graph)

sys.path.insert(0, os.path.dirname(__file__))

from ros_harness import DomainLease, RunHarness  # noqa: E402


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID no other test run on this machine holds, localhost-only discovery.

    Sets both in this process's environment (for in-process rclpy) and yields the
    environment for child processes.
    """
    with DomainLease() as domain_id:
        monkeypatch.setenv('ROS_DOMAIN_ID', str(domain_id))
        monkeypatch.setenv('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
        monkeypatch.delenv('ROS_STATIC_PEERS', raising=False)
        yield dict(os.environ)


@pytest.fixture
def run_harness(ros_domain, tmp_path):
    """Starts nodes as processes (resolved like `ros2 run`) and a monitor node in this
    process; stops everything at the end of the test."""
    harness = RunHarness(env=ros_domain, log_dir=tmp_path)
    try:
        yield harness
    finally:
        harness.close()
