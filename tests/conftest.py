"""Fixtures shared by the cross-package tests: DDS isolation and node processes."""
from __future__ import annotations

import os
import sys

import pytest

TESTS = os.path.dirname(os.path.abspath(__file__))


# The modules whose tests run longest, longest first. On parallel workers (make test) the suite
# ends when its last long test does, so these start first and the short ones fill in around them.
LONGEST_FIRST = ('test_fault_flood', 'test_fault_forgery', 'test_a3c_nodes', 'test_training',
                 'test_checkpoint_resume', 'test_planning_nodes', 'test_learning_settles',
                 'test_minimal_agent', 'test_two_hosts', 'test_bag_learn_rerun',
                 'test_bag_new_envs',
                 'test_two_hosts_planning', 'test_demo', 'test_bandit_cli', 'test_topic_tool',
                 'test_managed_nodes')


def pytest_collection_modifyitems(config, items):
    """Every test of this folder starts nodes or talks DDS: marker ``graph`` (``make
    test-fast`` runs ``-m 'not graph'``: the packages' pure tests). Graph tests run first, the
    longest of them before the rest."""
    def module(item):
        return os.path.splitext(os.path.basename(str(item.fspath)))[0]

    def graph(item):
        return os.path.abspath(str(item.fspath)).startswith(TESTS + os.sep)

    for item in items:
        if graph(item):
            item.add_marker(pytest.mark.graph)
    rank = {name: i for i, name in enumerate(LONGEST_FIRST)}
    order = {id(item): i for i, item in enumerate(items)}
    items.sort(key=lambda item: (not graph(item), rank.get(module(item), len(rank)),
                                 order[id(item)]))

sys.path.insert(0, os.path.dirname(__file__))

from ros_harness import DomainLease, RunHarness, keep_on_this_machine  # noqa: E402


@pytest.fixture
def ros_domain(monkeypatch):
    """A ROS_DOMAIN_ID no other test run on this machine holds, and this machine only: the
    environment a user gets from scripts/ros_env.sh without a range (the loopback profile).

    Sets both in this process's environment (for in-process rclpy) and yields the
    environment for child processes.
    """
    with DomainLease() as domain_id:
        yield keep_on_this_machine(monkeypatch, domain_id)


@pytest.fixture(scope='module')
def module_domain():
    """``ros_domain`` for a whole module: its runs, recorded once, and what reads them."""
    with DomainLease() as domain_id, pytest.MonkeyPatch.context() as patch:
        yield keep_on_this_machine(patch, domain_id)


@pytest.fixture
def run_harness(ros_domain, tmp_path):
    """Starts nodes as processes (resolved like `ros2 run`) and a monitor node in this
    process; stops everything at the end of the test."""
    harness = RunHarness(env=ros_domain, log_dir=tmp_path)
    try:
        yield harness
    finally:
        harness.close()
