# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Test session set-up: every session gets its own ROS domain, restricted to this host.

Set at import, before any test starts a node or a process, so children inherit it and two test
runs on one machine (or a developer's twin beside the tests) never see each other's topics.
"""

import os
import random

import pytest

# Domain IDs 1-101 are valid on Linux with the default port mapping; 0 is everybody's default.
os.environ['ROS_DOMAIN_ID'] = str(random.SystemRandom().randint(1, 101))
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
os.environ.pop('ROS_STATIC_PEERS', None)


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
