# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Test session set-up: every session gets its own ROS domain, restricted to this host.

Set at import, before any test starts a node or a process, so children inherit it and two test
runs on one machine (or a developer's twin beside the tests) never see each other's topics.

Under pytest-xdist (the README's test command: ``-n 2 --dist loadgroup``) every worker gets a
domain of its own, the session's plus its number, and the ROS-graph tests all run in one group,
one after another on one worker, first, while the others share the rest: their bounded waits are
sized for one graph at a time, and the rest of the suite beside them is the kind of other work a
lab PC has. A test marked ``alone`` sets its own load (busy loops, a stopped process): while it
runs, the other workers finish the test they are in and wait, so the load is the one it names.
"""

import fcntl
import os
from pathlib import Path
import random
import re
import tempfile
import time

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
#: The session's lock files for ``alone`` tests, named by the controller, inherited by workers.
_LOCK_VARIABLE = 'SHAKER_TEST_LOCK'
_lock = Path(os.environ.setdefault(_LOCK_VARIABLE, os.path.join(
    tempfile.gettempdir(), f'shaker_twin-tests-{os.getpid()}.lock')))


def _under_xdist() -> bool:
    # in a worker (where tests are collected and run) xdist clears numprocesses and dist
    return 'PYTEST_XDIST_WORKER' in os.environ


def _alone(node) -> bool:
    """Return whether a test is marked ``alone`` (it sets its own load)."""
    return node.get_closest_marker('alone') is not None


def pytest_collection_modifyitems(config, items):
    """Under pytest-xdist: the ROS-graph tests in one group, put first (they take longest)."""
    if not _under_xdist():
        return
    graph = [item for item in items if item.get_closest_marker('ros_graph')]
    for item in graph:
        item.add_marker(pytest.mark.xdist_group(GRAPH_GROUP))
    others = [item for item in items if not item.get_closest_marker('ros_graph')]
    items[:] = graph + others


#: Where Fast DDS keeps its shared-memory ports on Linux: per port a segment
#: (``fastrtps_port<N>``), a lock file its listening process holds (``_el`` or ``_sl``) and a
#: named semaphore.
_SHARED_MEMORY = Path('/dev/shm')
_PORT_SEGMENT = re.compile(r'fastrtps_port(\d+)')
#: boost.interprocess's first word of a segment once its creator has set it up.
_INITIALISED_SEGMENT = 2


def _clean_shared_memory_ports(domain: int) -> None:
    """Remove the Fast DDS shared-memory ports no process can use: stuck ones, and dead ones.

    A process killed while it created a port leaves the segment empty (or its set-up word
    unset), and every later process given that port number spins in boost.interprocess's
    open-or-create for ever, before its first line: a fresh clone's suite had a node silent
    from its start in test after test (caught with py-spy). Such a port is removed whatever
    its number (besides the domain's, 7400 + 250 per domain, each process has one numbered from
    7000, the first free, in every domain), once it is still stuck half a second later (not
    one being set up just now). Of ``domain``'s numbers, every port whose lock no process holds
    is removed too, as ``fastdds shm clean`` does. Run between tests, when the domain's
    processes are stopped.
    """
    lowest = 7400 + 250 * domain
    ports = {int(match.group(1)): match.group(0) for path in _SHARED_MEMORY.glob('fastrtps_port*')
             if (match := _PORT_SEGMENT.fullmatch(path.name))}
    stuck = [name for name in ports.values() if _half_made(_SHARED_MEMORY / name)]
    if stuck:
        time.sleep(0.5)
        stuck = [name for name in stuck if _half_made(_SHARED_MEMORY / name)]
    dead = [name for number, name in ports.items()
            if lowest <= number < lowest + 250 and not _listened(name)]
    for name in {*stuck, *dead}:
        for path in (name, f'{name}_el', f'{name}_sl', f'sem.{name}_mutex'):
            (_SHARED_MEMORY / path).unlink(missing_ok=True)


def _half_made(segment: Path) -> bool:
    try:
        with open(segment, 'rb') as data:
            head = data.read(4)
    except OSError:
        return False
    return len(head) < 4 or int.from_bytes(head, 'little') != _INITIALISED_SEGMENT


def _listened(port: str) -> bool:
    """Return whether a live process holds ``port``'s lock (its listener)."""
    for suffix in ('_el', '_sl'):
        try:
            with open(_SHARED_MEMORY / f'{port}{suffix}', 'rb') as lock:
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except FileNotFoundError:
            continue
        except OSError:
            return True
    return False


@pytest.fixture(autouse=True)
def _shared_memory_cleaned():
    """Leave no dead process's shared-memory port of this worker's domain to the next test."""
    yield
    _clean_shared_memory_ports(int(os.environ['ROS_DOMAIN_ID']))


def pytest_sessionstart(session):
    """Start with no dead process's shared-memory port in this process's domain."""
    _clean_shared_memory_ports(int(os.environ['ROS_DOMAIN_ID']))


def pytest_unconfigure(config):
    """In the controller (or a run without workers): remove the session's lock files."""
    if not _under_xdist():
        for path in (_lock, _lock.with_suffix('.gate')):
            path.unlink(missing_ok=True)


@pytest.fixture(autouse=True)
def _share_of_the_machine(request):
    """Under pytest-xdist: an ``alone`` test holds every other worker off while it runs.

    A reader-writer lock over two files: every test but a ROS-graph one (those run one after
    another on one worker) holds the run lock shared; an ``alone`` test holds it exclusively.
    The gate, taken first by both, keeps new shared holders out while an ``alone`` test waits
    for the running ones to finish (flock alone would let them starve it).
    """
    alone = _alone(request.node)
    if not _under_xdist() or (not alone and request.node.get_closest_marker('ros_graph')):
        yield
        return
    with open(_lock.with_suffix('.gate'), 'a') as gate, open(_lock, 'a') as run:
        fcntl.flock(gate, fcntl.LOCK_EX)
        try:
            fcntl.flock(run, fcntl.LOCK_EX if alone else fcntl.LOCK_SH)
        finally:
            if not alone:
                fcntl.flock(gate, fcntl.LOCK_UN)
        yield   # closing the files releases both locks, whatever the test did


@pytest.fixture(scope='module')
def ros_context():
    """Initialise rclpy for the module's tests (the ROS-graph modules use it)."""
    from graph import init_rclpy, shutdown_rclpy
    init_rclpy()
    yield
    shutdown_rclpy()


@pytest.fixture
def processes(tmp_path, request):
    """Yield a starter of processes; every one is stopped (killed if need be) after the test."""
    from graph import Processes
    started = Processes(tmp_path, alone=_alone(request.node))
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
