# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The Fast DDS profiles that allocate stream histories up front match what the nodes create."""

import xml.etree.ElementTree as ElementTree

import pytest

from shaker_twin import topics
from shaker_twin.cli.record import TWIN_TOPICS
from shaker_twin.nodes.qos import (ANNOUNCEMENT_PERIOD_S, fast_dds_profiles, INITIAL_ANNOUNCEMENTS,
                                   RECORDER_DEPTH, STREAM_DEPTH, STREAM_ENDPOINTS)

FASTDDS = '{http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles}'


def _profiles(roles, preallocate=True):
    """Return {(kind, topic): allocated samples} of the profiles file for ``roles``."""
    root = ElementTree.fromstring(fast_dds_profiles(roles, preallocate))
    assert root.tag == f'{FASTDDS}dds'
    found = {}
    for profile in root.find(f'{FASTDDS}profiles'):
        kind = profile.tag.removeprefix(FASTDDS)
        if kind == 'participant':
            continue
        allocated = profile.find(f'{FASTDDS}topic/{FASTDDS}resourceLimitsQos/'
                                 f'{FASTDDS}allocated_samples')
        assert (kind, profile.get('profile_name')) not in found
        found[kind, profile.get('profile_name')] = int(allocated.text)
    return found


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
    nodes = [node, *([node._rig_reader] if role == 'monitor' else [])]
    try:
        created = {('data_writer', p.topic_name): p.qos_profile.depth for each in nodes
                   for p in each.publishers if p.qos_profile.depth >= STREAM_DEPTH}
        created.update({('data_reader', s.topic_name): s.qos_profile.depth for each in nodes
                        for s in each.subscriptions if s.qos_profile.depth >= STREAM_DEPTH})
    finally:
        node.destroy_node()
    assert created and _profiles([role]) == created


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
    assert bool(_profiles(['kinematics'], preallocate)) == preallocate
