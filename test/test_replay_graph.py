# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""replay's window and controls on a real graph: a paused start resumed by its service, a
window of the bag, steps, the rate and a seek through the node's parameters, --exclude; the
whole bag to a subscriber already running with the default options; QoS overrides."""

from pathlib import Path
import shutil
import sys
import time

from graph import stamp_ns
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import DurabilityPolicy, ReliabilityPolicy
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import String
from std_srvs.srv import Trigger

from shaker_twin import topics
from shaker_twin.cli.rig_sim import main as rig_sim

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]


@pytest.fixture(scope='module')
def rig_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('replay') / 'rig'
    assert rig_sim(['-o', str(path), '--duration', '2']) == 0
    return path


def _window(bag, begin_s, end_s=None):
    """Return the header stamps of the bag's crank samples received in [begin_s, end_s]."""
    from rosbags.highlevel import AnyReader
    with AnyReader([bag]) as reader:
        start = reader.start_time
        wanted = [c for c in reader.connections if c.topic == '/' + topics.CRANK]
        stamps = []
        for connection, timestamp, data in reader.messages(connections=wanted):
            if timestamp >= start + begin_s * 1e9 and (
                    end_s is None or timestamp <= start + round(end_s * 1e9)):
                header = reader.deserialize(data, connection.msgtype).header.stamp
                stamps.append(header.sec * 1_000_000_000 + header.nanosec)
        return stamps


def _trigger(probe, service):
    client = probe.node.create_client(Trigger, f'/replay/{service}')
    response = probe.call(client, Trigger.Request())
    probe.node.destroy_client(client)
    assert response is not None, service
    return response


def _set(probe, name, value):
    client = probe.node.create_client(SetParameters, '/replay/set_parameters')
    response = probe.call(client, SetParameters.Request(parameters=[Parameter(
        name=name, value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE,
                                        double_value=float(value)))]))
    probe.node.destroy_client(client)
    assert response is not None, name
    return response.results[0]


def _crank_stamps(crank):
    return [stamp_ns(message) for message in crank.messages()]


def _start_paused(processes, probe, rig_bag, *options):
    crank = probe.record(topics.CRANK, JointState)
    process = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                                str(rig_bag), '--start-paused', '--delay', '0', *options)
    # paused: nothing goes out until the probe has matched and asks for it
    assert probe.spin_until(lambda: crank.subscription.get_publisher_count() > 0
                            or process.poll() is not None, 30.0), processes.output('replay')
    paused = _trigger(probe, 'is_paused')
    assert paused.success and paused.message == 'paused', paused
    return process, crank


def test_a_paused_window_steps_then_resumes_and_plays_exactly_the_window(processes, probe,
                                                                         rig_bag):
    process, crank = _start_paused(processes, probe, rig_bag, '--start-offset', '0.5',
                                   '--playback-duration', '0.25', '--topics', '/' + topics.CRANK)
    probe.spin_for(0.5)
    assert crank.raw == []
    # three steps: the window's first three samples, one at a time
    for _ in range(3):
        assert _trigger(probe, 'play_next').success
    assert probe.spin_until(lambda: len(crank.raw) == 3, 10.0), len(crank.raw)
    window = _window(rig_bag, 0.5, 0.75)
    assert _crank_stamps(crank) == window[:3]
    assert _trigger(probe, 'resume').success
    assert not _trigger(probe, 'play_next').success       # playing: no step
    assert process.wait(timeout=30.0) == 0, processes.output('replay')
    probe.spin_for(0.5)
    # the window, whole, once: 0.5 s to 0.75 s of the bag
    assert _crank_stamps(crank) == window and len(window) >= 250


def test_the_rate_and_a_seek_through_the_parameters(processes, probe, rig_bag):
    process, crank = _start_paused(processes, probe, rig_bag, '--topics', '/' + topics.CRANK)
    assert not _set(probe, 'seek_s', 5.0).successful      # outside the 2 s bag
    assert not _set(probe, 'rate', 0.0).successful
    assert _set(probe, 'seek_s', 1.5).successful
    assert _set(probe, 'rate', 4.0).successful
    assert _trigger(probe, 'toggle_paused').message == 'playing'
    assert process.wait(timeout=30.0) == 0, processes.output('replay')
    probe.spin_for(0.5)
    # from where the seek went to the end, every sample once, in order
    assert _crank_stamps(crank) == _window(rig_bag, 1.5) and len(crank.raw) >= 450


def test_exclude_leaves_out_what_its_expression_matches(processes, probe, rig_bag):
    upper = probe.record(topics.rig_imu('upper'), Imu)
    process, crank = _start_paused(processes, probe, rig_bag, '--exclude', 'imu$',
                                   '--playback-duration', '0.1')
    assert _trigger(probe, 'resume').success
    assert process.wait(timeout=30.0) == 0, processes.output('replay')
    probe.spin_for(0.5)
    assert _crank_stamps(crank) == _window(rig_bag, 0.0, 0.1) and upper.raw == []


def test_on_a_terminal_the_keys_control_it(processes, rig_bag, tmp_path):
    # stdin a terminal (a pty): space resumes a paused start, up raises the rate
    import os
    import subprocess
    import time
    controller, terminal = os.openpty()
    log = tmp_path / 'replay.log'
    with open(log, 'w') as output:
        process = subprocess.Popen(
            [sys.executable, '-m', 'shaker_twin.cli.replay', str(rig_bag), '--start-paused',
             '--delay', '0', '--playback-duration', '0.3'],
            stdin=terminal, stdout=output, stderr=subprocess.STDOUT, start_new_session=True)
    processes.started['replay on a terminal'] = process
    os.close(terminal)
    try:
        deadline = time.monotonic() + 30.0
        while 'space pauses and resumes' not in log.read_text():
            assert time.monotonic() < deadline and process.poll() is None, log.read_text()
            time.sleep(0.05)
        os.write(controller, b'\x1b[A')
        os.write(controller, b' ')
        assert process.wait(timeout=30.0) == 0, log.read_text()
    finally:
        os.close(controller)
    text = log.read_text()
    assert 'replay: rate 1.1' in text and 'replay: resumed' in text, text
    assert 'played' in text.splitlines()[-1], text


def test_with_the_default_options_a_subscriber_already_running_gets_every_message(
        processes, probe, rig_bag):
    crank = probe.record(topics.CRANK, JointState)
    probe.spin_for(0.2)
    process = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                                str(rig_bag), '--playback-duration', '0.2')
    assert probe.spin_until(lambda: process.poll() is not None, 30.0), processes.output('replay')
    assert process.returncode == 0, processes.output('replay')
    probe.spin_for(0.5)
    # from the bag's first message: the replay waited for the probe to match
    window = _window(rig_bag, 0.0, 0.2)
    assert _crank_stamps(crank) == window and len(window) >= 200


def test_qos_overrides_set_what_replay_publishes_with(processes, probe, rig_bag, tmp_path):
    overrides = tmp_path / 'overrides.yaml'
    overrides.write_text(f'/{topics.rig_imu("upper")}:\n  durability: transient_local\n'
                         '  reliability: best_effort\n  depth: 3\n')
    process, _crank = _start_paused(processes, probe, rig_bag, '--qos-profile-overrides-path',
                                    str(overrides))

    def replays_offers(topic):
        return [info.qos_profile for info in probe.node.get_publishers_info_by_topic('/' + topic)
                if info.node_name == 'replay']
    # the crank's publisher matched; the others may be a discovery round later
    assert probe.spin_until(lambda: replays_offers(topics.rig_imu('upper')), 10.0)
    offered = replays_offers(topics.CRANK)
    imu = replays_offers(topics.rig_imu('upper'))
    assert [(q.durability, q.reliability) for q in imu] == [
        (DurabilityPolicy.TRANSIENT_LOCAL, ReliabilityPolicy.BEST_EFFORT)]
    # a topic the file does not name keeps what the bag's offers give
    assert [(q.durability, q.reliability) for q in offered] == [
        (DurabilityPolicy.VOLATILE, ReliabilityPolicy.RELIABLE)]
    processes.stop('replay')


def test_a_wrong_qos_overrides_file_is_one_line_naming_the_key(processes, rig_bag, tmp_path):
    overrides = tmp_path / 'overrides.yaml'
    overrides.write_text('/crank/joint_state:\n  relability: reliable\n')
    started = time.monotonic()
    process = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                                str(rig_bag), '--qos-profile-overrides-path', str(overrides))
    assert process.wait(timeout=60.0) == 2 and time.monotonic() - started < 60.0
    lines = processes.output('replay').strip().splitlines()
    assert lines == [f"replay: error: {overrides}: /crank/joint_state: unknown key 'relability'; "
                     'the keys are history, reliability, durability, liveliness, depth, '
                     'deadline, lifespan, liveliness_lease_duration, '
                     'avoid_ros_namespace_conventions'], lines


@pytest.mark.parametrize('storage', ['mcap', 'sqlite3'])
def test_rosbag2s_talker_bag_reaches_a_waiting_subscriber_whole(processes, probe, tmp_path,
                                                                storage):
    bag = tmp_path / 'talker'
    shutil.copytree(Path(__file__).parent / 'data' / 'rosbag2_talker' / storage / 'talker', bag)
    chatter = probe.record('/topic', String)
    probe.spin_for(0.2)
    process = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                                str(bag), '--rate', '4')
    assert probe.spin_until(lambda: process.poll() is not None, 30.0), processes.output('replay')
    assert process.returncode == 0, processes.output('replay')
    probe.spin_for(0.3)
    assert [m.data for m in chatter.messages()] == [f'Hello, world! {n}' for n in range(10)]
