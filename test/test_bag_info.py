# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``bag_info``: what a bag holds, counted as rosbags counts it; damaged and cut-off bags."""

import json
import shutil

from rosbags.highlevel import AnyReader
import yaml

from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.bag_info import main as bag_info


def _info(arguments, capsys):
    code = bag_info([str(argument) for argument in arguments])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _rosbags_counts(path):
    with AnyReader([path]) as reader:
        counted = {}
        for connection, _, _ in reader.messages():
            counted[connection.topic] = counted.get(connection.topic, 0) + 1
        return ({c.topic: (c.msgtype, c.msgcount) for c in reader.connections}, counted,
                reader.start_time, reader.end_time)


def test_the_summary_counts_every_topic_as_rosbags_reads_it(source, capsys):
    code, out, _ = _info([source, '--json'], capsys)
    assert code == 0
    summary = json.loads(out)
    listed, counted, start, end = _rosbags_counts(source)
    assert {t['name']: (t['type'], t['count']) for t in summary['topics']} == listed
    assert {t['name']: t['count'] for t in summary['topics']} == counted
    assert summary['message_count'] == sum(counted.values())
    metadata = yaml.safe_load((source / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    assert summary['storage_identifier'] == metadata['storage_identifier']
    assert summary['duration_ns'] == metadata['duration']['nanoseconds']
    assert (summary['start_ns'], summary['end_ns'] + 1) == (start, end)
    files = [source / name for name in metadata['relative_file_paths']]
    assert summary['files'] == [{'path': f.name, 'size_bytes': f.stat().st_size} for f in files]
    assert summary['size_bytes'] == sum(f.stat().st_size for f in files)
    assert {t['serialization_format'] for t in summary['topics']} == {'cdr'}


def test_the_text_is_laid_out_as_ros2_bag_info_prints_it(source, capsys):
    code, out, _ = _info([source], capsys)
    lines = out.splitlines()
    assert code == 0
    assert [line.split(':', 1)[0] for line in lines[:8]] == [
        'Files', 'Bag size', 'Storage id', 'ROS Distro', 'Duration', 'Start', 'End', 'Messages']
    # one line a topic, the first after the label, the rest under it (column 20)
    topic_lines = lines[8:]
    listed, _, _, _ = _rosbags_counts(source)
    assert topic_lines[0].startswith('Topic information: Topic: ')
    assert all(line.startswith(' ' * 19 + 'Topic: ') for line in topic_lines[1:])
    assert len(topic_lines) == len(listed)
    for topic, (msgtype, count) in listed.items():
        assert f'Topic: {topic} | Type: {msgtype} | Count: {count} | Serialization Format: ' \
            'cdr' in out


def test_one_storage_file_is_a_bag_too(source, capsys):
    storage = next(p for p in source.iterdir() if p.suffix in ('.mcap', '.db3'))
    code, out, _ = _info([storage, '--json'], capsys)
    assert code == 0
    assert json.loads(out)['message_count'] == sum(_rosbags_counts(source)[1].values())


def test_a_bag_of_an_older_recorder_is_summarised(source, tmp_path, capsys):
    # rosbag2's own test bags: metadata version 4 with QoS as YAML text (test_bag_faults)
    from test_bag_faults import _as_an_older_recorder_wrote_it
    older = _as_an_older_recorder_wrote_it(source, tmp_path)
    code, out, _ = _info([older, '--json'], capsys)
    assert code == 0
    assert json.loads(out)['message_count'] == sum(_rosbags_counts(source)[1].values())


def test_an_empty_bag_says_no_message(tmp_path, capsys):
    path = tmp_path / 'empty'
    with BagWriter(path) as writer:
        writer.add_topic('/crank/joint_state', 'sensor_msgs/msg/JointState')
    code, out, _ = _info([path], capsys)
    assert code == 0
    assert 'Messages:          0' in out and 'Count: 0' in out and 'Duration:          0.0' in out


def test_a_cut_off_bag_says_so_and_names_repair(source, tmp_path, capsys):
    killed = tmp_path / 'killed'
    shutil.copytree(source, killed)
    (killed / 'metadata.yaml').unlink()
    code, _, err = _info([killed], capsys)
    assert code == 2 and err.count('\n') == 1 and f'repair {killed} -o NEW' in err, err
    if not list(source.glob('*.mcap')):
        return
    # an mcap file without its end (the recorder killed before it closed the file)
    cut = tmp_path / 'cut'
    shutil.copytree(source, cut)
    storage = next(cut.glob('*.mcap'))
    storage.write_bytes(storage.read_bytes()[:storage.stat().st_size // 2])
    code, _, err = _info([cut], capsys)
    assert code == 2 and err.count('\n') == 1, err
    assert f'{storage}: cut off' in err and f'repair {cut} -o NEW' in err, err


def test_a_damaged_metadata_field_is_named(source, tmp_path, capsys):
    damaged = tmp_path / 'damaged'
    shutil.copytree(source, damaged)
    path = damaged / 'metadata.yaml'
    path.write_text(path.read_text().replace('  message_count: ', '  message_count: lots #', 1))
    code, _, err = _info([damaged], capsys)
    assert code == 2 and err.count('\n') == 1, err
    assert 'message_count must be a whole number' in err, err
    assert _info([tmp_path / 'nothing'], capsys)[2].strip() == \
        f'bag_info: error: {tmp_path / "nothing"}: no such bag'
