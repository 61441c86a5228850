# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""record as rosbag2 records: per-message receive stamps, latched topics, unknown types."""

import signal
import subprocess
import sys
import time

import pytest
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosbags.highlevel import AnyReader
from std_msgs.msg import String

from shaker_twin.cli.record import READY_LINE

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]

GOALS_MSG = ('# An array of navigation goals\nstd_msgs/Header header\n'
             'geometry_msgs/PoseStamped[] goals\n')


def _record(processes, bag, *arguments):
    return processes.command('record', sys.executable, '-m', 'shaker_twin.cli.record', '-o',
                             str(bag), *arguments)


def _stamps(bag, topic):
    with AnyReader([bag]) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        return [stamp for _, stamp, _ in reader.messages(connections=connections)]


def test_a_burst_is_recorded_with_strictly_increasing_per_message_stamps(
        processes, probe, tmp_path):
    publisher = probe.node.create_publisher(String, '/burst', QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    bag = tmp_path / 'burst'
    _record(processes, bag, '/burst')
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
    assert processes.wait_for_output('record', READY_LINE, 20.0), processes.output('record')
    for burst in range(5):
        for index in range(200):   # 200 at once: the recorder takes them as one burst
            publisher.publish(String(data=f'{burst}.{index}'))
        probe.spin_for(0.2)
    assert probe.spin_until(lambda: publisher.wait_for_all_acked(), 10.0)
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    stamps = _stamps(bag, '/burst')
    assert len(stamps) == 1000
    assert all(later > earlier for earlier, later in zip(stamps, stamps[1:]))
    # each its own reception time: a burst is spread, not stamped with one clock reading
    assert len(set(stamps)) == 1000 and stamps[199] - stamps[0] > 0


def test_regex_records_what_it_matches_as_it_appears_and_exclude_leaves_out(
        processes, probe, tmp_path):
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    early = probe.node.create_publisher(String, '/rig/early', reliable)
    other = probe.node.create_publisher(String, '/elsewhere', reliable)
    bag = tmp_path / 'matched'
    _record(processes, bag, '--regex', '^/rig/', '--exclude', 'skip')
    assert probe.spin_until(lambda: early.get_subscription_count() > 0, 20.0), \
        processes.output('record')
    # topics that appear later are picked up too, unless excluded
    late = probe.node.create_publisher(String, '/rig/late', reliable)
    skipped = probe.node.create_publisher(String, '/rig/skip_me', reliable)
    assert probe.spin_until(lambda: late.get_subscription_count() > 0, 20.0), \
        processes.output('record')
    for index in range(10):
        for publisher in (early, other, late, skipped):
            publisher.publish(String(data=str(index)))
    assert probe.spin_until(lambda: early.wait_for_all_acked() and late.wait_for_all_acked(),
                            10.0)
    probe.spin_for(0.5)
    assert other.get_subscription_count() == 0 and skipped.get_subscription_count() == 0
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    with AnyReader([bag]) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts == {'/rig/early': 10, '/rig/late': 10}


def test_a_latched_message_published_before_the_recorder_started_is_recorded(
        processes, probe, tmp_path):
    latched = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
    publisher = probe.node.create_publisher(String, '/latched', latched)
    publisher.publish(String(data='static transform, say'))
    bag = tmp_path / 'latched'
    _record(processes, bag, '/latched')
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
    assert processes.wait_for_output('record', READY_LINE, 20.0), processes.output('record')
    probe.spin_for(0.5)
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    with AnyReader([bag]) as reader:
        messages = [reader.deserialize(data, connection.msgtype)
                    for connection, _, data in reader.messages()]
        durability = [profile.durability.name for connection in reader.connections
                      for profile in connection.ext.offered_qos_profiles]
    assert [message.data for message in messages] == ['static transform, say']
    assert durability == ['TRANSIENT_LOCAL']


@pytest.mark.parametrize('where', ['--msg-dir', 'ament index', 'nowhere'])
def test_a_type_rosbags_does_not_know_is_registered_from_its_definition(
        processes, probe, tmp_path, monkeypatch, where):
    # nav_msgs/msg/Goals is installed here but is not in rosbags' Jazzy store
    from nav_msgs.msg import Goals
    definitions = tmp_path / 'definitions'
    (definitions / 'share' / 'nav_msgs' / 'msg').mkdir(parents=True)
    (definitions / 'share' / 'nav_msgs' / 'msg' / 'Goals.msg').write_text(GOALS_MSG)
    arguments = []
    if where == '--msg-dir':
        arguments = ['--msg-dir', str(definitions / 'share')]
    elif where == 'ament index':
        index = definitions / 'share' / 'ament_index' / 'resource_index' / 'packages'
        index.mkdir(parents=True)
        (index / 'nav_msgs').write_text('')
        monkeypatch.setenv('AMENT_PREFIX_PATH', str(definitions))
    goals = probe.node.create_publisher(Goals, '/goals', 10)
    words = probe.node.create_publisher(String, '/words', 10)
    bag = tmp_path / 'goals'
    _record(processes, bag, '/goals', '/words', *arguments)
    assert probe.spin_until(lambda: words.get_subscription_count() > 0, 20.0), \
        processes.output('record')
    probe.spin_for(1.0)
    message = Goals()
    message.header.frame_id = 'map'
    for _ in range(3):
        goals.publish(message)
        words.publish(String(data='still recorded'))
        probe.spin_for(0.1)
    probe.spin_for(0.5)
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    output = processes.output('record')
    with AnyReader([bag]) as reader:
        topics = {connection.topic for connection in reader.connections}
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts['/words'] == 3
    if where == 'nowhere':
        assert topics == {'/words'}
        assert output.count('cannot record /goals: no .msg definition of nav_msgs/msg/Goals') \
            == 1, output
        assert 'not recorded: /goals' in output
    else:
        assert counts['/goals'] == 3, output
        from rosbags.typesys import get_types_from_msg, get_typestore, Stores
        typestore = get_typestore(Stores.ROS2_JAZZY)
        typestore.register(get_types_from_msg(GOALS_MSG, 'nav_msgs/msg/Goals'))
        with AnyReader([bag]) as reader:
            decoded = [typestore.deserialize_cdr(data, connection.msgtype)
                       for connection, _, data in reader.messages() if
                       connection.topic == '/goals']
        assert [goal.header.frame_id for goal in decoded] == ['map'] * 3


def test_two_twins_in_two_namespaces_run_side_by_side_and_record_their_own(
        processes, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    bags = {line: tmp_path / f'{line}_bag' for line in ('line1', 'line2')}
    expected = {f'{line}/{status}' for line in bags
                for status in ('monitor: upper tray', 'monitor: drive', 'kinematics: crank input')}
    started = time.monotonic()
    for line, bag in bags.items():
        processes.command(line, sys.executable, '-m', 'shaker_twin.cli.bringup',
                          '--duration', '60',
                          '--record', str(bag), '--ros-args', '-r', f'__ns:=/{line}')

    names: set[str] = set()
    decoded = [0]

    def seen() -> set[str]:
        # decoded as they come: the condition is checked every 20 ms
        from rclpy.serialization import deserialize_message
        for data in diagnostics.raw[decoded[0]:]:
            names.update(status.name for status in
                         deserialize_message(data, DiagnosticArray).status)
        decoded[0] = len(diagnostics.raw)
        return names

    # two twins on two cores are a heavy load: wait (bounded) until the probe has heard every
    # status it checks, and a few seconds of recording, then stop both as a user would
    probe.spin_until(lambda: expected <= seen() and time.monotonic() - started > 8.0
                     or any(processes.started[line].poll() is not None for line in bags), 90.0)
    for line in bags:   # both at once: a twin left running would slow the other's stop
        processes.started[line].send_signal(signal.SIGINT)
    codes = {}
    for line in bags:   # one Ctrl-C each, as a user would; killed only if it never ends
        try:
            codes[line] = processes.started[line].wait(timeout=30.0)
        except subprocess.TimeoutExpired:
            codes[line] = processes.stop(line, signal.SIGKILL)
    probe.spin_for(0.5)
    names = seen()
    for line, bag in bags.items():
        output = processes.output(line)
        # a complete bag, or (two twins on two cores is a heavy load) a loud one
        assert codes[line] == 0 or (codes[line] == 1 and 'the bag is incomplete' in output), output
        # each table follows its own monitor's statuses
        assert any(row.startswith('upper') and row.split()[1] != '-'
                   for row in output.splitlines()), output
        assert {f'{line}/monitor: upper tray', f'{line}/monitor: drive',
                f'{line}/kinematics: crank input'} <= names, names
        with AnyReader([bag]) as reader:
            topics = {connection.topic for connection in reader.connections}
        assert f'/{line}/crank/joint_state' in topics and f'/{line}/trays/upper/accel' in topics
        assert not any(topic.startswith('/line' + ('2' if line == 'line1' else '1'))
                       for topic in topics)
    assert 'monitor: upper tray' not in names     # no twin in the root namespace


def test_replay_takes_ros_arguments(processes, tmp_path):
    from shaker_twin.cli.rig_sim import main as rig_sim
    bag = tmp_path / 'short'
    assert rig_sim(['-o', str(bag), '--duration', '0.3', '--twin-only']) == 0
    player = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay', str(bag),
                               '--delay', '0', '--ros-args', '-r', '__ns:=/elsewhere',
                               '--log-level', 'warn')
    assert player.wait(timeout=60) == 0, processes.output('replay')
    assert 'played' in processes.output('replay')


def test_qos_overrides_set_what_record_subscribes_with(processes, probe, tmp_path):
    publisher = probe.node.create_publisher(String, '/overridden', QoSProfile(
        depth=10, reliability=ReliabilityPolicy.RELIABLE))
    overrides = tmp_path / 'overrides.yaml'
    overrides.write_text('/overridden:\n  reliability: best_effort\n  depth: 5\n')
    bag = tmp_path / 'overridden'
    _record(processes, bag, '/overridden', '--qos-profile-overrides-path', str(overrides))
    assert processes.wait_for_output('record', READY_LINE, 20.0), processes.output('record')
    # the recorder's subscriptions are its hidden reader node's (read by polling); the probe
    # learns of them by discovery, which a loaded host makes slow: waited for

    def taken():
        return [info.qos_profile for info in probe.node.get_subscriptions_info_by_topic(
            '/overridden') if info.node_name == '_recorder_reader']

    assert probe.spin_until(lambda: bool(taken()), 20.0), 'the recorder never subscribed'
    assert [q.reliability for q in taken()] == [ReliabilityPolicy.BEST_EFFORT]
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0), \
        processes.output('record')
    publisher.publish(String(data='one'))
    probe.spin_for(0.5)
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    assert len(_stamps(bag, '/overridden')) == 1


@pytest.mark.parametrize('storage, options', [
    ('mcap', ['--max-bag-size', '8192', '--chunk-compression', 'lz4']),
    ('sqlite3', ['--max-bag-duration', '0.5']),
])
def test_a_split_bag_holds_every_message_once_across_its_files(processes, probe, tmp_path,
                                                               storage, options):
    import yaml
    publisher = probe.node.create_publisher(String, '/split', QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    bag = tmp_path / 'split'
    _record(processes, bag, '/split', '--storage', storage, *options)
    # a volatile writer drops what it sends before the recorder's reader has matched it
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0), \
        processes.output('record')
    assert processes.wait_for_output('record', READY_LINE, 20.0), processes.output('record')
    sent = [f'message {index} ' + 'x' * 40 for index in range(3000)]
    for start in range(0, len(sent), 100):     # over about 2 s
        for text in sent[start:start + 100]:
            publisher.publish(String(data=text))
        probe.spin_for(0.06)
    assert probe.spin_until(lambda: publisher.wait_for_all_acked(), 10.0)
    assert processes.stop('record', signal.SIGINT, timeout=15.0) == 0, processes.output('record')
    information = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']
    files = information['relative_file_paths']
    suffix = '.mcap' if storage == 'mcap' else '.db3'
    assert files == [f'split_{index}{suffix}' for index in range(len(files))]
    assert len(files) >= 3 and sorted(p.name for p in bag.iterdir()) == sorted(
        files + ['metadata.yaml'])
    assert [entry['path'] for entry in information['files']] == files
    assert sum(entry['message_count'] for entry in information['files']) == 3000
    # every message once, in order, across the file boundaries
    with AnyReader([bag]) as reader:
        received = [reader.deserialize(data, connection.msgtype).data
                    for connection, _, data in reader.messages()]
    assert received == sent
    if storage == 'mcap':
        from mcap.reader import make_reader
        from mcap_ros2.decoder import DecoderFactory
        texts, compressions = [], set()
        for name in files:
            with open(bag / name, 'rb') as stream:
                mcap = make_reader(stream, decoder_factories=[DecoderFactory()])
                compressions |= {chunk.compression for chunk in
                                 mcap.get_summary().chunk_indexes}
                texts += [message.data for _, _, _, message in mcap.iter_decoded_messages()]
        assert texts == sent and compressions == {'lz4'}
    assert '(%d files)' % len(files) in processes.output('record')
