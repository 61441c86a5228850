# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The twin spread over three hosts: network namespaces joined by veth links through a switch.

``drive`` runs crank_driver, ``model`` kinematics, ``watch`` the monitor and the recorder, each
in a network namespace of its own with its own address, cabled by veth pairs to a bridge in a
fourth namespace (the switch). DDS is restricted to UDPv4 (``FASTDDS_BUILTIN_TRANSPORTS``), so
Fast DDS's shared-memory transport, which would join the processes through /dev/shm whatever
the network, cannot hide it; the bytes counted on each host's interface show the topics crossed
it. Discovery is the default multicast over the subnet. The bag recorded on ``watch`` must hold
the model's outputs for every crank sample and the monitor's verdicts, and validate.

Needs root and ``ip netns`` (iproute2); without them the test is skipped, saying why.
"""

import json
import os
from pathlib import Path
import random
import shutil
import signal
import subprocess
import sys

from graph import Processes
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from shaker_twin import topics
from shaker_twin.bags.reader import Bag
from shaker_twin.cli.record import READY_LINE
from shaker_twin.cli.validate import main as validate
from shaker_twin.nodes.qos import fast_dds_profiles

pytestmark = pytest.mark.ros_graph
#: The crank's rate here [Hz] (see the test).
RATE_HZ = 250.0
HOSTS = ('drive', 'model', 'watch')


def _ip(*args: str, namespace: str | None = None) -> None:
    command = ['ip', *(('-n', namespace) if namespace else ()), *args]
    subprocess.run(command, check=True, capture_output=True, text=True, timeout=10)


def _why_not() -> str | None:
    if shutil.which('ip') is None:
        return 'needs iproute2 (the ip command) for network namespaces'
    if os.geteuid() != 0:
        return 'needs root to create network namespaces'
    probe = f'shaker_twin_probe_{os.getpid()}'
    try:
        _ip('netns', 'add', probe)
    except subprocess.CalledProcessError as error:
        return f'cannot create a network namespace here: {error.stderr.strip()}'
    _ip('netns', 'del', probe)
    return None


@pytest.fixture
def network():
    """Create the hosts and the switch; yield {host: (namespace, address)}; remove them."""
    reason = _why_not()
    if reason:
        pytest.skip(reason)
    tag = f'{os.getpid() % 10000}{random.randint(0, 99)}'
    subnet = f'10.{random.randint(16, 250)}.{random.randint(0, 255)}'
    switch = f'st{tag}sw'
    hosts = {host: (f'st{tag}{host}', f'{subnet}.{index + 1}')
             for index, host in enumerate(HOSTS)}
    created = []
    try:
        for namespace in (switch, *(ns for ns, _ in hosts.values())):
            _ip('netns', 'add', namespace)
            created.append(namespace)
            _ip('link', 'set', 'lo', 'up', namespace=namespace)
        _ip('link', 'add', 'br0', 'type', 'bridge', 'mcast_snooping', '0', namespace=switch)
        _ip('link', 'set', 'br0', 'up', namespace=switch)
        for index, (namespace, address) in enumerate(hosts.values()):
            port = f'port{index}'
            # the pair is made in the host's namespace; one end moves to the switch
            _ip('link', 'add', 'eth0', 'type', 'veth', 'peer', 'name', port,
                namespace=namespace)
            _ip('link', 'set', port, 'netns', switch, namespace=namespace)
            _ip('link', 'set', port, 'master', 'br0', 'up', namespace=switch)
            _ip('addr', 'add', f'{address}/24', 'dev', 'eth0', namespace=namespace)
            _ip('link', 'set', 'eth0', 'up', namespace=namespace)
            # DDS discovery is multicast: route it out of the host's one cable
            _ip('route', 'add', '224.0.0.0/4', 'dev', 'eth0', namespace=namespace)
        yield hosts
    finally:
        for namespace in created:
            subprocess.run(['ip', 'netns', 'del', namespace], capture_output=True, timeout=10)


def _bytes(namespace: str) -> tuple[int, int]:
    """Return the bytes received and sent on the host's eth0."""
    out = subprocess.run(['ip', '-n', namespace, '-s', '-j', 'link', 'show', 'eth0'],
                         check=True, capture_output=True, text=True, timeout=10).stdout
    stats = json.loads(out)[0]['stats64']
    return stats['rx']['bytes'], stats['tx']['bytes']


def test_the_twin_runs_across_three_hosts_over_udp(network, tmp_path):
    processes = Processes(tmp_path)
    # the discovery settings bringup gives its processes: with Fast DDS's defaults a writer
    # was seen to match a reader on another host seconds late, after the recording had ended
    profiles = tmp_path / 'participant.xml'
    profiles.write_text(fast_dds_profiles([], preallocate=False, shared_memory=False))
    env_overrides = {'ROS_AUTOMATIC_DISCOVERY_RANGE': 'SUBNET',
                     'FASTDDS_BUILTIN_TRANSPORTS': 'UDPv4',
                     'RMW_IMPLEMENTATION': 'rmw_fastrtps_cpp',
                     'FASTRTPS_DEFAULT_PROFILES_FILE': str(profiles)}
    saved = {key: os.environ.get(key) for key in env_overrides}
    os.environ.update(env_overrides)
    bag = tmp_path / 'across'
    try:
        def on(host, name, *argv):
            return processes.command(name, 'ip', 'netns', 'exec', network[host][0],
                                     sys.executable, *argv)

        # at 250 Hz, not 1 kHz: UDP through veth links and a bridge costs several times
        # shared memory, and at 1 kHz the four processes saturated a slower machine's two
        # cores (the driver starved, statuses STALE, a status writer matched too late: 7 of 14
        # runs here); the rate at 1 kHz is the other graph tests' to prove
        on('drive', 'crank_driver', '-m', 'shaker_twin.nodes.crank_driver', '--ros-args',
           '-p', 'ramp_time_s:=0.3', '-p', f'publish_rate_hz:={RATE_HZ!r}')
        on('model', 'kinematics', '-m', 'shaker_twin.nodes.kinematics')
        on('watch', 'monitor', '-m', 'shaker_twin.nodes.monitor')
        on('watch', 'record', '-m', 'shaker_twin.cli.record', '-o', str(bag))
        assert processes.wait_for_output('record', READY_LINE, 60.0), \
            processes.output('record') + processes.output('kinematics')
        # a reliable status writer on another host can match seconds late: eight seconds of
        # the twin's 12 streams in the bag (the condition, not the time: a slow host records
        # them later)
        assert processes.wait_for_recorded('record', round(8 * 12 * RATE_HZ), 120.0), \
            processes.output('record')
        # over UDP between three hosts on two cores the recorder can fall further behind
        # than the publishers' histories: then it must say so (exit 1, per topic), not hide it
        recorded_code = processes.stop('record', signal.SIGINT, timeout=20.0)
        record_output = processes.output('record')
        assert recorded_code == 0 or (recorded_code == 1 and 'record: lost: ' in record_output), \
            record_output
        traffic = {host: _bytes(namespace) for host, (namespace, _) in network.items()}
        for name in ('monitor', 'kinematics', 'crank_driver'):
            assert processes.started[name].poll() is None, processes.output(name)
    finally:
        processes.close()
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    # every crank sample crossed drive -> model and its outputs model -> watch, by the network
    samples = 4 * round(RATE_HZ) * 100   # bytes: > 4 s of ~100-byte crank samples
    assert traffic['drive'][1] > samples and traffic['model'][0] > samples
    assert traffic['model'][1] > 9 * samples and traffic['watch'][0] > 9 * samples
    with Bag(bag) as recorded:
        arrays = recorded.read([topics.CRANK, topics.tray('upper', 'accel')])
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == '/diagnostics']
        statuses = [status for c, _, data in reader.messages(connections=connections)
                    for status in reader.deserialize(data, c.msgtype).status]
    # the monitor's verdicts (from the trays' outputs of the model host) and the kinematics
    # node's own status (sent from the model host)
    upper = [s for s in statuses if s.name == 'monitor: upper tray']
    assert upper and upper[-1].level == 0, [(s.level, s.message) for s in upper]
    assert any(s.name == 'kinematics: crank input' for s in statuses), {s.name for s in statuses}
    crank = np.sort(arrays[topics.CRANK]['stamps'])
    outputs = arrays[topics.tray('upper', 'accel')]['stamps']
    assert len(crank) > 3 * RATE_HZ
    assert set(np.diff(crank).tolist()) == {round(1e9 / RATE_HZ)}
    inside = [s for s in crank.tolist() if outputs.min() <= s <= outputs.max()]
    if 'record: lost: /trays/upper/accel' not in record_output:
        assert set(inside) <= set(outputs.tolist())
    report = tmp_path / 'report.json'
    assert validate([str(bag), '--report', str(report)]) == 0
    assert Path(report).is_file()
