# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Damaged bags: validate and replay refuse them in one line, repair keeps what is readable.

Bags are cut at random offsets, have bytes flipped, lose or garble their metadata, hold no
messages, no crank topic, or a message type that is not installed. Whatever the damage, no
command raises: exit 0 or 1 for a bag that still reads (a flipped payload byte is a wrong
value, which validate's checks report), 2 with ``<command>: error: ...`` on one line otherwise.
"""

import shutil

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import pytest
from rosbags.highlevel import AnyReader
import yaml

from shaker_twin import topics
from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.repair import main as repair
from shaker_twin.cli.replay import main as replay
from shaker_twin.cli.validate import main as validate

#: replay as fast as it goes: no wait for discovery (nothing listens), bag time at 1000x
FAST_REPLAY = ('--rate', '1000', '--delay', '0')
#: The same 30 damaged bags every run: CI must not turn red on a new random draw; the seeded
#: bag fuzzer (benchmarks/bag_fuzz.py) is where new damage is looked for, thousands at a time
DAMAGE = settings(max_examples=30, deadline=None, derandomize=True,
                  suppress_health_check=[HealthCheck.function_scoped_fixture])


def _messages(path):
    with AnyReader([path]) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def _damaged(source, tmp_path, damage):
    """Copy ``source`` and apply ``damage(bytes) -> bytes`` to its storage file."""
    target = tmp_path / 'damaged'
    if target.exists():
        shutil.rmtree(target)
    shutil.copytree(source, target)
    storage = next(p for p in target.iterdir() if p.suffix in ('.mcap', '.db3'))
    storage.write_bytes(damage(storage.read_bytes()))
    return target


def _run(command, prog, argv, capsys):
    code = command([str(a) for a in argv])
    err = capsys.readouterr().err
    assert 'Traceback' not in err
    if code == 2:
        # one line says why; warnings said on the way may come before it
        said = [line for line in err.splitlines() if not line.startswith(f'{prog}: warning: ')]
        assert len(said) == 1 and said[0].startswith(f'{prog}: error: '), err
    return code, err


def _repaired_is_a_subset(original, repaired):
    # every message repair kept is one of the original's, byte for byte
    assert set(_messages(repaired)) <= set(original)


@pytest.mark.slow
@DAMAGE
@given(fraction=st.floats(0.0, 0.999))
def test_a_bag_cut_anywhere(source, tmp_path, capsys, fraction):
    damaged = _damaged(source, tmp_path, lambda data: data[:int(len(data) * fraction)])
    code, _ = _run(validate, 'validate', [damaged], capsys)
    # an sqlite3 file cut only in its free pages still holds every message (validate checks
    # them against the metadata's counts): then it is not damaged
    assert code == 2 or (code == 0 and _messages(damaged) == _messages(source))
    output = tmp_path / 'repaired'
    shutil.rmtree(output, ignore_errors=True)
    code, _ = _run(repair, 'repair', [damaged, '-o', output], capsys)
    assert code in (0, 2)
    if code == 0:
        _repaired_is_a_subset(_messages(source), output)


@pytest.mark.slow
@DAMAGE
@given(flips=st.lists(st.tuples(st.floats(0.0, 0.999), st.integers(1, 255)), min_size=1,
                      max_size=8))
def test_a_bag_with_bytes_flipped(source, tmp_path, capsys, flips):
    def flip(data):
        data = bytearray(data)
        for where, mask in flips:
            data[int(len(data) * where)] ^= mask
        return bytes(data)

    damaged = _damaged(source, tmp_path, flip)
    code, _ = _run(validate, 'validate', [damaged], capsys)
    assert code in (0, 1, 2)
    output = tmp_path / 'repaired'
    shutil.rmtree(output, ignore_errors=True)
    code, _ = _run(repair, 'repair', [damaged, '-o', output], capsys)
    assert code in (0, 2)


@pytest.mark.slow
@settings(DAMAGE, max_examples=8)
@given(fraction=st.floats(0.05, 0.95), mask=st.integers(1, 255))
def test_replay_of_a_damaged_bag(source, tmp_path, capsys, fraction, mask):
    def damage(data):
        data = bytearray(data[:int(len(data) * (0.5 + fraction / 2))])
        data[int(len(data) * fraction)] ^= mask
        return bytes(data)

    code, _ = _run(replay, 'replay', [_damaged(source, tmp_path, damage), *FAST_REPLAY], capsys)
    assert code in (0, 2)


def _edit_metadata(source, tmp_path, edit):
    target = tmp_path / 'edited'
    shutil.copytree(source, target)
    metadata = target / 'metadata.yaml'
    edit(metadata)
    return target


def _yaml_edit(change):
    def edit(path):
        document = yaml.safe_load(path.read_text())
        change(document['rosbag2_bagfile_information'])
        path.write_text(yaml.safe_dump(document))
    return edit


def _retype_crank(info):
    for topic in info['topics_with_message_count']:
        if topic['topic_metadata']['name'] == f'/{topics.CRANK}':
            topic['topic_metadata']['type'] = 'foo_msgs/msg/Bar'


def _miscount(info):
    info['topics_with_message_count'][0]['message_count'] += 7
    info['message_count'] += 7


@pytest.mark.parametrize('edit, says', [
    (lambda path: path.unlink(), 'no metadata.yaml'),
    (lambda path: path.write_text(path.read_text()[:200]), 'metadata.yaml: not readable YAML at '
     'line 10'),
    (lambda path: path.write_text('rosbag2_bagfile_information: [1, 2]\n'),
     'metadata.yaml: rosbag2_bagfile_information must be a mapping, got [1, 2]'),
    (_yaml_edit(lambda info: info.update(relative_file_paths=['elsewhere.mcap'])),
     'elsewhere.mcap'),
    (_yaml_edit(_retype_crank), 'foo_msgs/msg/Bar'),
    (_yaml_edit(_miscount), 'metadata.yaml says'),
])
def test_missing_or_inconsistent_metadata(source, tmp_path, capsys, edit, says):
    damaged = _edit_metadata(source, tmp_path, edit)
    for command, prog in ((validate, 'validate'), (replay, 'replay')):
        if prog == 'replay' and says == 'foo_msgs/msg/Bar':
            continue    # replay leaves out a topic of a type not installed (the test below)
        code, err = _run(command, prog, [damaged, *FAST_REPLAY] if prog == 'replay'
                         else [damaged], capsys)
        assert code == 2 and says in err, (prog, err)


def test_an_empty_bag(tmp_path, capsys):
    empty = tmp_path / 'empty'
    with BagWriter(empty) as writer:
        writer.add_topic(f'/{topics.CRANK}', 'sensor_msgs/msg/JointState')
    for command, prog in ((validate, 'validate'), (replay, 'replay')):
        code, err = _run(command, prog, [empty], capsys)
        assert code == 2 and 'the bag holds no messages' in err, (prog, err)


def test_a_topic_of_a_type_not_installed(source, tmp_path, capsys):
    def retype(info):
        for topic in info['topics_with_message_count']:
            if topic['topic_metadata']['name'] == f"/{topics.rig_imu('lower')}":
                topic['topic_metadata']['type'] = 'foo_msgs/msg/Bar'

    damaged = _edit_metadata(source, tmp_path, _yaml_edit(retype))
    lower_imu = f"/{topics.rig_imu('lower')}"
    # validate needs every accelerometer it finds
    code, err = _run(validate, 'validate', [damaged], capsys)
    assert code == 2 and lower_imu in err and 'foo_msgs/msg/Bar' in err, err
    # replay, as ros2 bag play does, plays the rest and says once what it left out
    code, err = _run(replay, 'replay', [damaged, *FAST_REPLAY], capsys)
    assert code == 0
    assert f'replay: warning: not replaying {lower_imu}: foo_msgs/msg/Bar is not installed ' \
        'here' in err, err
    # ... unless that topic is asked for by name
    code, err = _run(replay, 'replay', [damaged, *FAST_REPLAY, '--topics', lower_imu], capsys)
    assert code == 2 and 'foo_msgs/msg/Bar' in err and 'leave it out of --topics' in err, err
    code, _ = _run(replay, 'replay', [damaged, *FAST_REPLAY, '--topics',
                                      f'/{topics.CRANK}'], capsys)
    assert code == 0


@pytest.mark.parametrize('option, value', [('--delay', '-1'), ('--delay', 'nan'),
                                           ('--rate', '0'), ('--rate', 'inf')])
def test_replay_refuses_an_unusable_option(source, capsys, option, value):
    # a usage error, argparse's way: the usage, then one line naming the option; exit 2
    with pytest.raises(SystemExit) as exited:
        replay([str(source), option, value])
    last = capsys.readouterr().err.strip().splitlines()[-1]
    assert exited.value.code == 2 and last.startswith(f'replay: error: argument {option}: '), last


def _as_an_older_recorder_wrote_it(source, tmp_path):
    """Copy ``source`` with rosbag2 metadata version 4 whose QoS text differs from the storage's.

    rosbag2's own test bags (rosbag2_py/test/resources/*/talker) are like this: their
    metadata.yaml records the offers with zero deadlines and lease durations, their storage with
    the infinite ones; rosbags then matches no storage topic to a metadata topic and yields
    nothing, while the storage holds every message.
    """
    target = tmp_path / 'older'
    shutil.copytree(source, target)
    path = target / 'metadata.yaml'
    metadata = yaml.safe_load(path.read_text())
    info = metadata['rosbag2_bagfile_information']
    info['version'] = 4
    for topic in info['topics_with_message_count']:
        topic['topic_metadata']['offered_qos_profiles'] = (
            '- history: 3\n  depth: 0\n  reliability: 1\n  durability: 2\n  deadline:\n'
            '    sec: 0\n    nsec: 0\n  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n'
            '  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n'
            '  avoid_ros_namespace_conventions: false')
        for key in ('type_description_hash',):
            topic['topic_metadata'].pop(key, None)
    path.write_text(yaml.safe_dump(metadata))
    return target


def test_bags_that_rosbags_cannot_iterate_are_read_from_their_storage(
        source, tmp_path, capsys):
    from shaker_twin.bags.reader import Bag
    older = _as_an_older_recorder_wrote_it(source, tmp_path)
    with AnyReader([older]) as reader:   # the condition this reading is for
        assert sum(c.msgcount for c in reader.connections) > 0
        assert next(iter(reader.messages()), None) is None
    expected = sorted(_messages(source))
    with Bag(older) as bag:
        assert bag.storage_files
        got = sorted((c.topic, t, bytes(d)) for c, t, d in bag.raw_messages(bag.connections))
    assert got == expected
    report, original = tmp_path / 'older.json', tmp_path / 'original.json'
    assert validate([str(older), '--report', str(report)]) == \
        validate([str(source), '--report', str(original)])
    assert yaml.safe_load(report.read_text())['trays'] == \
        yaml.safe_load(original.read_text())['trays']
    assert _run(replay, 'replay', [older, *FAST_REPLAY], capsys)[0] == 0
