# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The Fast DDS profiles that allocate stream histories up front match what the nodes create;
every process of the package takes them; QoS overrides files are read as rosbag2 reads them."""

import os
from pathlib import Path
import tempfile
import xml.etree.ElementTree as ElementTree

import pytest
from rclpy.duration import Duration
from rclpy.qos import DurabilityPolicy, HistoryPolicy, ReliabilityPolicy

from shaker_twin import topics
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.qos_overrides import load_qos_overrides
from shaker_twin.cli.record import TWIN_TOPICS
from shaker_twin.nodes.qos import (ANNOUNCEMENT_PERIOD_S, fast_dds_profiles, INITIAL_ANNOUNCEMENTS,
                                   LEASE_ANNOUNCEMENT_PERIOD_S, profiles_environment,
                                   PROFILES_VARIABLE, QOS_FROM_XML_VARIABLE, RECORDER_DEPTH,
                                   SHARED_MEMORY_HEALTH_TIMEOUT_MS, STATUS, STREAM_DEPTH,
                                   STREAM_ENDPOINTS, use_twin_discovery, users_profiles_file,
                                   with_overrides)

FASTDDS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def _profiles(roles, preallocate=True):
    """Return {(kind, topic): allocated samples} of the profiles file for ``roles``."""
    root = ElementTree.fromstring(fast_dds_profiles(roles, preallocate))
    assert root.tag == f'{FASTDDS}dds'
    found = {}
    for profile in root.find(f'{FASTDDS}profiles'):
        kind = profile.tag.removeprefix(FASTDDS)
        if kind in ('participant', 'transport_descriptors') or not profile.get(
                'profile_name').startswith('/'):
            continue                     # (the default endpoint profiles name no topic)
        allocated = profile.find(f'{FASTDDS}topic/{FASTDDS}resourceLimitsQos/'
                                 f'{FASTDDS}allocated_samples')
        assert (kind, profile.get('profile_name')) not in found
        found[kind, profile.get('profile_name')] = int(allocated.text)
    return found


def _transports(monkeypatch, discovery_range=None, builtin=None, **options):
    """Return (the participant's transport ids, {id: (type, health timeout)}) of a profile."""
    for name, value in (('ROS_AUTOMATIC_DISCOVERY_RANGE', discovery_range),
                        ('FASTDDS_BUILTIN_TRANSPORTS', builtin)):
        if value is None:
            monkeypatch.delenv(name, raising=False)
        else:
            monkeypatch.setenv(name, value)
    root = ElementTree.fromstring(fast_dds_profiles([], **options))
    used = [item.text for item in root.iter(f'{FASTDDS}userTransports')
            for item in item.iter(f'{FASTDDS}transport_id')]
    builtin_off = [item.text for item in root.iter(f'{FASTDDS}useBuiltinTransports')]
    described = {item.findtext(f'{FASTDDS}transport_id'): (
        item.findtext(f'{FASTDDS}type'), item.findtext(f'{FASTDDS}healthy_check_timeout_ms'))
        for item in root.iter(f'{FASTDDS}transport_descriptor')}
    assert builtin_off == (['false'] if used else [])
    assert set(used) == set(described)
    return used, described


def test_the_twins_shared_memory_ports_outlast_a_stopped_reader(monkeypatch):
    timeout = str(SHARED_MEMORY_HEALTH_TIMEOUT_MS)
    # as Fast DDS's defaults, shared memory first and UDPv4 beside it; only the ports' health
    # check is the twin's (a reader stopped for 0.5-3 s must not get its ports rebuilt)
    used, described = _transports(monkeypatch)
    assert [described[name] for name in used] == [('SHM', timeout), ('UDPv4', None)]
    assert int(timeout) >= 3000
    assert _transports(monkeypatch, 'SUBNET') == (used, described)
    # transports chosen elsewhere are left alone: by rmw_fastrtps for LOCALHOST (it adds its
    # own), by the user (several hosts: UDPv4 only), or when asked
    assert _transports(monkeypatch, 'LOCALHOST') == ([], {})
    assert _transports(monkeypatch, 'SUBNET', 'UDPv4') == ([], {})
    assert _transports(monkeypatch, shared_memory=False) == ([], {})


@pytest.mark.ros_graph
@pytest.mark.usefixtures('ros_context')
@pytest.mark.parametrize('role', ['crank_driver', 'kinematics', 'monitor', 'rig'])
def test_profiles_name_every_stream_endpoint_a_node_creates(role):
    # rmw_fastrtps applies a profile only to the endpoint of exactly that topic name: each
    # stream a node creates (a history of STREAM_DEPTH) must have one, and no profile may be
    # for a topic the node does not have
    from shaker_twin.nodes.crank_driver import CrankDriver
    from shaker_twin.nodes.kinematics import KinematicsNode
    from shaker_twin.nodes.monitor import MonitorNode
    from shaker_twin.nodes.rig import RigNode
    node = {'crank_driver': CrankDriver, 'kinematics': KinematicsNode,
            'monitor': MonitorNode, 'rig': RigNode}[role]()
    # the monitor's accelerometer readers are on its reader node, in the same process
    nodes = [node, *([node._reader] if role == 'monitor' else [])]
    try:
        created = {('data_writer', p.topic_name): p.qos_profile.depth for each in nodes
                   for p in each.publishers if p.qos_profile.depth >= STREAM_DEPTH}
        created.update({('data_reader', s.topic_name): s.qos_profile.depth for each in nodes
                        for s in each.subscriptions if s.qos_profile.depth >= STREAM_DEPTH})
    finally:
        node.destroy_node()
    assert created and _profiles([role]) == created


def _memory_policies(roles, preallocate=True):
    """Return {profile name: (history memory policy, data sharing)} of the endpoint profiles."""
    root = ElementTree.fromstring(fast_dds_profiles(roles, preallocate))
    return {profile.get('profile_name'): (
        profile.findtext(f'{FASTDDS}historyMemoryPolicy'),
        profile.findtext(f'{FASTDDS}qos/{FASTDDS}data_sharing/{FASTDDS}kind'))
        for profile in root.find(f'{FASTDDS}profiles')
        if profile.tag in (f'{FASTDDS}data_writer', f'{FASTDDS}data_reader')}


def test_the_recorders_readers_free_each_payload_once_it_is_taken():
    # each stream reader of the recorder takes a payload per sample and frees it (DYNAMIC);
    # every other endpoint of its process gets what rmw_fastrtps gives without the file
    policies = _memory_policies(['record'])
    streams = {name: value for name, value in policies.items() if name.startswith('/')}
    assert set(streams) == {'/' + topic for topic in STREAM_ENDPOINTS['record'][1]}
    assert set(streams.values()) == {('DYNAMIC', 'OFF')}
    assert {value for name, value in policies.items() if not name.startswith('/')} == {
        ('PREALLOCATED_WITH_REALLOC', 'OFF')}
    # and the process is told to take the policy from the file; the nodes' files set none
    assert profiles_environment(['record'], 'f.xml') == {PROFILES_VARIABLE: 'f.xml',
                                                         QOS_FROM_XML_VARIABLE: '1'}
    # the others are told not to (a recorder's 1 left in a script's environment must not reach
    # the nodes it then starts: their files name no policy)
    for role in ('crank_driver', 'kinematics', 'monitor', 'rig', 'material'):
        assert set(_memory_policies([role]).values()) <= {(None, None)}
        assert profiles_environment([role], 'f.xml') == {PROFILES_VARIABLE: 'f.xml',
                                                         QOS_FROM_XML_VARIABLE: '0'}
    # without preallocation, nothing of it
    assert _memory_policies(['record'], False) == {}
    assert profiles_environment(['record'], 'f.xml', False)[QOS_FROM_XML_VARIABLE] == '0'


def test_recorder_profiles_cover_its_streams_at_its_depth():
    streams = [topic for topic in TWIN_TOPICS if topic in (topics.CRANK, *topics.OUTPUTS)]
    streams += [topics.rig_imu(tray) for tray in ('lower', 'intermediate', 'upper')]
    assert len(streams) == 15
    assert _profiles(['record']) == {('data_reader', '/' + topic): RECORDER_DEPTH
                                     for topic in streams}


def test_one_process_of_several_roles_gets_each_endpoint_once():
    # bringup --single-process: kinematics and monitor both read the crank in one process
    together = _profiles(list(STREAM_ENDPOINTS)[:3])
    separate = {}
    for role in list(STREAM_ENDPOINTS)[:3]:
        separate.update(_profiles([role]))
    assert together == separate


@pytest.mark.parametrize('preallocate', [True, False])
def test_every_profiles_file_sets_the_default_participants_initial_announcements(preallocate):
    root = ElementTree.fromstring(fast_dds_profiles(['kinematics'], preallocate))
    participant = root.find(f'{FASTDDS}profiles/{FASTDDS}participant')
    assert participant.get('is_default_profile') == 'true'
    announcements = participant.find(f'{FASTDDS}rtps/{FASTDDS}builtin/{FASTDDS}discovery_config/'
                                     f'{FASTDDS}initialAnnouncements')
    assert int(announcements.find(f'{FASTDDS}count').text) == INITIAL_ANNOUNCEMENTS
    assert int(announcements.find(f'{FASTDDS}period/{FASTDDS}nanosec').text) == round(
        ANNOUNCEMENT_PERIOD_S * 1e9)
    # and announces itself again every LEASE_ANNOUNCEMENT_PERIOD_S after that
    lease = participant.find(f'{FASTDDS}rtps/{FASTDDS}builtin/{FASTDDS}discovery_config/'
                             f'{FASTDDS}leaseAnnouncement')
    assert int(lease.find(f'{FASTDDS}sec').text) * 10**9 + int(
        lease.find(f'{FASTDDS}nanosec').text) == round(LEASE_ANNOUNCEMENT_PERIOD_S * 1e9)
    assert bool(_profiles(['kinematics'], preallocate)) == preallocate


@pytest.fixture
def clean_environment(monkeypatch, tmp_path):
    # set first, so that monkeypatch restores the variable's absence: what use_twin_discovery
    # sets must not reach the tests after these (a later bringup took it for the user's file)
    for name in (PROFILES_VARIABLE, QOS_FROM_XML_VARIABLE):
        monkeypatch.setenv(name, 'unset at the end')
        monkeypatch.delenv(name)
    monkeypatch.setattr(tempfile, 'tempdir', str(tmp_path))
    return tmp_path


def test_a_process_without_a_profiles_file_is_given_the_twins(clean_environment):
    assert use_twin_discovery(['record']) == '' and os.environ[QOS_FROM_XML_VARIABLE] == '1'
    os.environ.pop(PROFILES_VARIABLE)
    assert use_twin_discovery(['kinematics']) == '' and os.environ[QOS_FROM_XML_VARIABLE] == '0'
    os.environ.pop(PROFILES_VARIABLE)
    assert use_twin_discovery(['kinematics']) == ''
    path = Path(os.environ[PROFILES_VARIABLE])
    assert path.is_relative_to(clean_environment)
    assert path.read_text() == fast_dds_profiles(['kinematics'])
    # the same roles again: the same file, not another one
    os.environ.pop(PROFILES_VARIABLE)
    assert use_twin_discovery(['kinematics']) == '' and Path(os.environ[PROFILES_VARIABLE]) == path
    assert len(list(path.parent.iterdir())) == 2      # the recorder's and this one


def test_a_profiles_file_of_the_users_own_rules_and_is_said(clean_environment, monkeypatch):
    own = clean_environment / 'mine.xml'
    monkeypatch.setenv(PROFILES_VARIABLE, str(own))
    said = use_twin_discovery(['record'])
    assert str(own) in said and PROFILES_VARIABLE in said
    assert os.environ[PROFILES_VARIABLE] == str(own)


def test_a_profiles_file_bringup_gave_is_taken_silently(clean_environment, monkeypatch):
    from shaker_twin.startup.processes import FastDdsProfiles
    profiles = FastDdsProfiles(True)
    try:
        monkeypatch.setenv(PROFILES_VARIABLE, profiles.environment(['monitor'])[PROFILES_VARIABLE])
        assert use_twin_discovery(['monitor']) == ''
    finally:
        profiles.close()


def test_the_twins_own_profiles_file_in_the_environment_is_not_the_users(
        clean_environment, monkeypatch):
    from shaker_twin.startup import Twin
    # a script that ran record or replay in its own process, then starts a twin
    use_twin_discovery(['record'])
    assert users_profiles_file() is None
    assert not Twin().own_profiles
    # and a node started after it (by that script, or from it) gets its own role's
    assert use_twin_discovery(['kinematics']) == ''
    assert Path(os.environ[PROFILES_VARIABLE]).read_text() == fast_dds_profiles(['kinematics'])
    own = clean_environment / 'mine.xml'
    monkeypatch.setenv(PROFILES_VARIABLE, str(own))
    assert users_profiles_file() == str(own) and Twin().own_profiles


def test_qos_overrides_in_rosbag2s_format(tmp_path):
    path = tmp_path / 'overrides.yaml'
    path.write_text('/trays/upper/accel:\n  reliability: best_effort\n  history: keep_all\n'
                    '  depth: 7\n  durability: TRANSIENT_LOCAL\n'
                    '  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n'
                    '/tf_static:\n  lifespan: {sec: 1, nsec: 500}\n'
                    '  avoid_ros_namespace_conventions: true\n')
    overrides = load_qos_overrides(path)
    assert overrides == {'/trays/upper/accel': {
        'reliability': 'best_effort', 'history': 'keep_all', 'depth': 7,
        'durability': 'transient_local', 'deadline': 2147483647 * 10**9 + 4294967295},
        '/tf_static': {'lifespan': 1_000_000_500, 'avoid_ros_namespace_conventions': True}}
    profile = with_overrides(STATUS, overrides['/trays/upper/accel'])
    assert (profile.reliability, profile.history, profile.depth, profile.durability) == (
        ReliabilityPolicy.BEST_EFFORT, HistoryPolicy.KEEP_ALL, 7, DurabilityPolicy.TRANSIENT_LOCAL)
    assert profile.deadline == Duration(nanoseconds=2147483647 * 10**9 + 4294967295)
    # what is not overridden stays, and the profile given is not changed
    assert with_overrides(STATUS, {}).reliability == STATUS.reliability == \
        ReliabilityPolicy.RELIABLE
    assert load_qos_overrides(_written(tmp_path, '')) == {}


def _written(tmp_path, text):
    path = tmp_path / 'overrides.yaml'
    path.write_text(text)
    return path


@pytest.mark.parametrize('text, says', [
    ('/a:\n  reliabilty: reliable\n', "/a: unknown key 'reliabilty'"),
    ('/a:\n  reliability: sometimes\n', '/a: reliability: must be one of system_default, '
     'reliable, best_effort, best_available'),
    ('/a:\n  depth: -1\n', '/a: depth: must be a whole number'),
    ('/a:\n  depth: 2.5\n', '/a: depth: must be a whole number'),
    ('/a:\n  deadline: {sec: 1}\n', '/a: deadline: must give sec and nsec'),
    ('/a:\n  lifespan: {sec: 1, nsec: -3}\n', '/a: lifespan.nsec: must be a whole number'),
    ('/a:\n  avoid_ros_namespace_conventions: 1\n', 'must be true or false'),
    ('/a: reliable\n', '/a: must map QoS policy names to values'),
    ('- /a\n', 'must map topic names to QoS policies, got list'),
    ('/a: [\n', 'not readable YAML at line'),
    ('/a: !!python/object:os.system {}\n', 'not readable YAML'),
])
def test_a_qos_overrides_file_that_is_wrong_is_named_with_its_key(tmp_path, text, says):
    path = _written(tmp_path, text)
    with pytest.raises(BagError) as refused:
        load_qos_overrides(path)
    assert str(refused.value).startswith(f'{path}: ') and says in str(refused.value), refused.value
