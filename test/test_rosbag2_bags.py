# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""rosbag2's own bags (test/data): summarised and played as their recorder wrote them."""

import json
from pathlib import Path
import shutil
import sqlite3

import pytest

from shaker_twin.cli.bag_info import main as bag_info

TALKER_BAGS = Path(__file__).parent / 'data' / 'rosbag2_talker'


@pytest.fixture(params=['mcap', 'sqlite3'])
def talker_bag(request, tmp_path):
    """Return a copy of rosbag2's talker bag of one storage (sqlite3 writes beside its file)."""
    target = tmp_path / request.param / 'talker'
    shutil.copytree(TALKER_BAGS / request.param / 'talker', target)
    return target


def _counted_by_the_storage(bag: Path) -> dict[str, int]:
    """Count each topic's messages with the storage's own library, not with rosbags."""
    counts: dict[str, int] = {}
    for file in bag.glob('*.mcap'):
        from mcap.reader import make_reader
        with open(file, 'rb') as stream:
            for _schema, channel, _message in make_reader(stream).iter_messages():
                counts[channel.topic] = counts.get(channel.topic, 0) + 1
    for file in bag.glob('*.db3'):
        with sqlite3.connect(file) as database:
            for name, count in database.execute(
                    'SELECT topics.name, COUNT(messages.id) FROM topics LEFT JOIN messages '
                    'ON messages.topic_id = topics.id GROUP BY topics.name'):
                if count:
                    counts[name] = count
    return counts


def test_bag_info_counts_rosbag2s_talker_bags_as_their_storage_does(talker_bag, capsys):
    assert bag_info([str(talker_bag), '--json']) == 0
    summary = json.loads(capsys.readouterr().out)
    counted = _counted_by_the_storage(talker_bag)
    assert counted == {'/topic': 10, '/rosout': 10}
    assert {t['name']: t['count'] for t in summary['topics'] if t['count']} == counted
    assert {t['name']: t['type'] for t in summary['topics']} == {
        '/topic': 'std_msgs/msg/String', '/rosout': 'rcl_interfaces/msg/Log',
        '/parameter_events': 'rcl_interfaces/msg/ParameterEvent'}
    assert summary['message_count'] == 20 and summary['duration_ns'] == 4531096768
    assert summary['storage_identifier'] == talker_bag.parent.name
