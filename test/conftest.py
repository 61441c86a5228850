# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Test session set-up: every session gets its own ROS domain, restricted to this host.

Set at import, before any test starts a node or a process, so children inherit it and two test
runs on one machine (or a developer's twin beside the tests) never see each other's topics.

Under pytest-xdist (the README's test command: ``-n 2 --dist loadgroup``) every worker gets a
domain of its own, the session's plus its number, and the ROS-graph tests all run in one group,
one after another on one worker, first, while the others share the rest: their bounded waits are
sized for one graph at a time, and the rest of the suite beside them is the kind of other work a
lab PC has.
"""

import os
import random

import pytest

#: Domain IDs 1-101 are valid on Linux with the default port mapping; 0 is everybody's default.
DOMAINS = 101
#: The session's first domain, which pytest-xdist's workers inherit from the controller.
_BASE_VARIABLE = 'SHAKER_TEST_DOMAIN_BASE'
_base = int(os.environ.setdefault(_BASE_VARIABLE,
                                  str(random.SystemRandom().randint(1, DOMAINS))))
# PYTEST_XDIST_WORKER is gw0, gw1, ... in a worker, unset without xdist
_worker = int(os.environ.get('PYTEST_XDIST_WORKER', 'gw-1')[2:]) + 1
os.environ['ROS_DOMAIN_ID'] = str(1 + (_base - 1 + _worker) % DOMAINS)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)
#: The pytest-xdist group of every ROS-graph test (``--dist loadgroup`` keeps it on one worker).
GRAPH_GROUP = 'ros_graph'


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist: the ROS-graph tests in one group, put first (they take longest)."""
    if not getattr(config.option, 'numprocesses', None):
        return
    graph = [item for item in items if item.get_closest_marker('ros_graph')]
    for item in graph:
        item.add_marker(pytest.mark.xdist_group(GRAPH_GROUP))
    others = [item for item in items if not item.get_closest_marker('ros_graph')]
    items[:] = graph + others


@pytest.fixture(scope='module')
def ros_context():
    """Initialise rclpy for the module's tests (the ROS-graph modules use it)."""
    from graph import init_rclpy, shutdown_rclpy
    init_rclpy()
    yield
    shutdown_rclpy()


@pytest.fixture
def processes(tmp_path):
    """Yield a starter of processes; every one is stopped (killed if need be) after the test."""
    from graph import Processes
    started = Processes(tmp_path)
    yield started
    started.close()


@pytest.fixture
def probe(ros_context):
    """Yield a node in the test process that records topics and waits, bounded."""
    from graph import Probe
    node = Probe()
    yield node
    node.close()


@pytest.fixture(scope='module', params=['mcap', 'sqlite3'])
def source(tmp_path_factory, request):
    """Return a rig_sim bag with the twin's outputs, 1.5 s, in each storage (for bag commands)."""
    from shaker_twin.cli.rig_sim import main as rig_sim
    path = tmp_path_factory.mktemp(request.param) / 'bag'
    assert rig_sim(['-o', str(path), '--duration', '1.5', '--with-twin',
                    '--storage', request.param]) == 0
    return path
