# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The RViz config and the Foxglove layout name only topics, frames and statuses that exist."""

import json
from pathlib import Path
import re

import pytest
import yaml

from shaker_twin import topics
from shaker_twin.bags.reader import Bag
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import LEVEL_NAMES
from shaker_twin.parameters.machine import static_frames_from_params_file

CONFIG = Path(__file__).resolve().parents[1] / 'config'
#: Every topic the twin publishes (absolute, as the viewers name them) and /tf_static.
TWIN_TOPICS = {name if name.startswith('/') else f'/{name}' for name in topics.TWIN} | {
    topics.TF_STATIC}
#: The frames the twin places: machine_frame, each tray's, each sensor's.
FRAMES = {'machine_frame'} | {frame.child for frame in static_frames_from_params_file(
    None, {tray: (0.0, 0.0, 0.0, 1.0) for tray in TRAYS})}
#: The monitor's tray statuses (the default node name, as in the layout).
TRAY_STATUSES = {topics.tray_status('monitor', tray) for tray in TRAYS}


def _walk(value, key=None):
    """Yield every (key, value) of a nested YAML/JSON document."""
    if isinstance(value, dict):
        for name, inner in value.items():
            yield name, inner
            yield from _walk(inner, name)
    elif isinstance(value, list):
        for inner in value:
            yield from _walk(inner, key)


def test_the_rviz_config_names_existing_topics_frames_and_plugins():
    config = yaml.safe_load((CONFIG / 'shaker_twin.rviz').read_text())
    known = {line.strip() for line in
             (Path(__file__).parent / 'rviz_classes_jazzy.txt').read_text().splitlines()
             if line.strip() and not line.startswith('#')}
    classes = {value for key, value in _walk(config) if key == 'Class' and value}
    assert classes and classes <= known, classes - known
    named = [value['Value'] for key, value in _walk(config)
             if key == 'Topic' and isinstance(value, dict)]
    assert named == [f'/{topics.MARKERS}']
    assert set(named) <= TWIN_TOPICS
    manager = config['Visualization Manager']
    assert manager['Global Options']['Fixed Frame'] == 'machine_frame'
    assert {d['Class'] for d in manager['Displays']} >= {'rviz_default_plugins/TF',
                                                         'rviz_default_plugins/MarkerArray'}
    frames = {value for key, value in _walk(config) if key in ('Fixed Frame', 'Target Frame',
                                                               'Reference Frame')}
    assert frames <= FRAMES | {'<Fixed Frame>'}


def _path_topic(path: str) -> str:
    """Return the topic of a Foxglove message path (``/trays/upper/accel.accel.linear.x``)."""
    return path.split('.', 1)[0]


def test_the_foxglove_layout_names_existing_topics_frames_and_statuses():
    layout = json.loads((CONFIG / 'shaker_twin.foxglove.json').read_text())
    panels = layout['configById']
    # every panel the layout places is configured, and every configured one is placed
    placed = set(re.findall(r'"([A-Za-z0-9]+![a-z_]+)"', json.dumps(layout['layout'])))
    assert placed == set(panels)
    named, statuses, fields = set(), set(), set()
    for panel_id, config in panels.items():
        kind = panel_id.split('!')[0]
        if kind == '3D':
            assert config['followTf'] == 'machine_frame'
            named |= set(config['topics'])
            assert {layer['frameId'] for layer in config['layers'].values()} <= FRAMES
        elif kind == 'Plot':
            for path in config['paths']:
                named.add(_path_topic(path['value']))
                statuses |= set(re.findall(r'\{name=="([^"]+)"\}', path['value']))
                fields.add(path['value'].rsplit('.', 1)[-1])
        elif kind == 'DiagnosticSummary':
            named.add(config['topicToRender'])
        else:
            pytest.fail(f'a panel this test does not check: {panel_id}')
    assert named <= TWIN_TOPICS, named - TWIN_TOPICS
    # the tray accelerations, both axes, of every tray, against the monitor's levels
    assert {f'/{topics.tray(tray, "accel")}' for tray in TRAYS} <= named
    assert fields == {'x', 'z', 'level'}
    assert statuses == TRAY_STATUSES
    assert '0 OK, 1 WARN, 2 ERROR, 3 STALE' in panels['Plot!levels']['title']
    assert [LEVEL_NAMES[level] for level in range(4)] == ['OK', 'WARN', 'ERROR', 'STALE']


def test_a_rig_bag_places_every_frame_the_viewers_and_its_messages_name(tmp_path):
    bag_path = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag_path), '--duration', '0.2', '--with-twin']) == 0
    with Bag(bag_path) as bag:
        assert topics.TF_STATIC in {c.topic for c in bag.connections}
    from rosbags.highlevel import AnyReader
    with AnyReader([bag_path]) as reader:
        connections = [c for c in reader.connections if c.topic == topics.TF_STATIC]
        (message,) = [reader.deserialize(data, c.msgtype)
                      for c, _, data in reader.messages(connections=connections)]
        # the sensors' frames and the twin outputs' frame (one message of each topic)
        stamped = {c.topic: c for c in reader.connections if c.topic != topics.TF_STATIC}
        message_frames = set()
        for connection, _, data in reader.messages(connections=list(stamped.values())):
            if stamped.pop(connection.topic, None) is not None:
                message_frames.add(reader.deserialize(data, connection.msgtype).header.frame_id)
    placed = {t.child_frame_id for t in message.transforms} | {
        t.header.frame_id for t in message.transforms}
    assert placed == FRAMES
    assert message_frames - {''} <= placed     # the crank's JointState names no frame
    assert {'machine_frame', 'upper_imu'} <= message_frames
