# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The Foxglove server on a real graph, watched by a plain WebSocket client (no ROS on its
side): advertised channels with their ros2msg schemas, tray messages decoded from CDR, the fast
streams thinned, a port in use refused in one line."""

import json
import math
import re
import socket
import struct
import subprocess
import sys
import time

import pytest

from shaker_twin import topics
from shaker_twin.bags.writer import TYPESTORE
from shaker_twin.startup import Twin

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]
websockets_sync = pytest.importorskip('websockets.sync.client')
pytest.importorskip('foxglove')

#: The protocol foxglove-sdk 0.30 speaks (the app's successor of foxglove.websocket.v1).
SUBPROTOCOL = 'foxglove.sdk.v1'


def _port(processes, name, timeout=30.0):
    """Return the port the server logged that it listens on."""
    assert processes.wait_for_output(name, 'Foxglove: ', timeout), processes.output(name)
    return int(re.search(r'ws://[^:]+:(\d+)', processes.output(name)).group(1))


class Viewer:
    """A Foxglove WebSocket client: the channels advertised, and the messages subscribed to."""

    def __init__(self, connection):
        self.socket = connection
        self.channels = {}
        self.topics = {}

    def receive(self, timeout):
        """Return the next frame (text decoded as JSON, binary as bytes), None on timeout."""
        try:
            frame = self.socket.recv(timeout=timeout)
        except TimeoutError:
            return None
        if isinstance(frame, str):
            message = json.loads(frame)
            if message.get('op') == 'advertise':
                for channel in message['channels']:
                    self.channels[channel['id']] = channel
                    self.topics[channel['topic']] = channel
            return message
        return frame

    def wait_for_channels(self, wanted, timeout=20.0):
        deadline = time.monotonic() + timeout
        while not set(wanted) <= set(self.topics) and time.monotonic() < deadline:
            self.receive(0.5)
        return set(wanted) <= set(self.topics)

    def subscribe(self, topic_names):
        subscriptions = [{'id': index, 'channelId': self.topics[topic]['id']}
                         for index, topic in enumerate(topic_names)]
        self.socket.send(json.dumps({'op': 'subscribe', 'subscriptions': subscriptions}))
        return {index: topic for index, topic in enumerate(topic_names)}

    def messages(self, subscriptions, seconds, enough=None):
        """Return {topic: [(log time, payload)]} received for ``seconds``.

        With ``enough`` (a test of what came): until it holds, ``seconds`` bounding the wait;
        a server matches its readers to the twin's writers some time after it advertises
        their channels, and a loaded host takes longer.
        """
        received = {topic: [] for topic in subscriptions.values()}
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline and not (enough and enough(received)):
            frame = self.receive(max(0.0, deadline - time.monotonic()))
            if isinstance(frame, bytes) and frame[0] == 0x01:
                subscription, log_time = struct.unpack_from('<IQ', frame, 1)
                received[subscriptions[subscription]].append((log_time, frame[13:]))
        return received


@pytest.mark.parametrize('hosted', [False, True], ids=['own process', 'in kinematics'])
def test_a_viewer_sees_the_trays_decodes_them_and_the_fast_streams_are_thinned(
        processes, hosted):
    processes.node('crank_driver')
    viewer_arguments = ('-p', 'port:=0', '-p', 'max_rate_hz:=50.0')
    if hosted:
        # as bringup --foxglove runs it: the tray streams reach it within the process
        processes.command('foxglove_server', sys.executable, '-m', 'shaker_twin.nodes.composed',
                          'kinematics', 'foxglove_server', '--ros-args', *viewer_arguments)
    else:
        processes.node('kinematics')
        processes.node('foxglove_server', *viewer_arguments)
    port = _port(processes, 'foxglove_server')
    with websockets_sync.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                 open_timeout=10) as connection:
        viewer = Viewer(connection)
        server_info = viewer.receive(5.0)
        assert server_info['op'] == 'serverInfo', server_info
        accel, pose = '/' + topics.tray('upper', 'accel'), '/' + topics.tray('lower', 'pose')
        markers = '/' + topics.MARKERS
        assert viewer.wait_for_channels([accel, pose, markers]), sorted(viewer.topics)
        channel = viewer.topics[accel]
        assert (channel['encoding'], channel['schemaEncoding'], channel['schemaName']) == (
            'cdr', 'ros2msg', 'geometry_msgs/msg/AccelStamped')
        assert channel['schema'] == TYPESTORE.generate_msgdef(
            'geometry_msgs/msg/AccelStamped', ros_version=2)[0]
        assert '/rosout' not in viewer.topics
        received = viewer.messages(
            viewer.subscribe([accel, pose, markers]), 30.0,
            enough=lambda got: len(got[accel]) >= 40 and got[pose] and len(got[markers]) >= 60)
        decoded = [TYPESTORE.deserialize_cdr(payload, 'geometry_msgs/msg/AccelStamped')
                   for _, payload in received[accel]]
        assert decoded and all(m.header.frame_id == 'machine_frame' for m in decoded)
        assert all(math.isfinite(m.accel.linear.x) and math.isfinite(m.accel.linear.z)
                   for m in decoded)
        # the upper tray moves: its acceleration is not the same in every message
        assert len({round(m.accel.linear.x, 6) for m in decoded}) > 3
        poses = [TYPESTORE.deserialize_cdr(payload, 'geometry_msgs/msg/PoseStamped')
                 for _, payload in received[pose]]
        assert poses and all(math.isfinite(m.pose.position.x) for m in poses)
        # 1 kHz thinned to at most 50 a second, in time order: counted over the span of the
        # server's own log times (the viewer's reading is stretched on a busy machine)
        times = [log_time for log_time, _ in received[accel]]
        assert times == sorted(times)
        span = (times[-1] - times[0]) * 1e-9
        assert 30 <= len(decoded) and len(decoded) - 1 <= 50.0 * span * 1.05 + 1, (
            len(decoded), span)
        # the markers (30 Hz, below the rate) come whole
        assert len(received[markers]) >= 60, len(received[markers])


def test_a_port_in_use_is_one_line_and_exit_2(processes):
    with socket.socket() as taken:
        taken.bind(('127.0.0.1', 0))
        taken.listen()
        port = taken.getsockname()[1]
        node = processes.node('foxglove_server', '-p', f'port:={port}')
        assert node.wait(timeout=60.0) == 2, processes.output('foxglove_server')
    lines = [line for line in processes.output('foxglove_server').splitlines() if line.strip()]
    assert lines[-1].startswith(f'foxglove_server: error: the Foxglove server cannot listen on '
                                f'127.0.0.1 port {port}: ') and 'in use' in lines[-1], lines
    assert 'Traceback' not in processes.output('foxglove_server')


def test_the_startup_api_serves_the_twin_on_another_host_and_warns(tmp_path):
    lines = []
    with Twin(foxglove=0, foxglove_host='0.0.0.0', log=lines.append) as twin:
        twin.wait_connected()
        deadline = time.monotonic() + 30.0
        while not any('Foxglove: ' in line for line in lines) and time.monotonic() < deadline:
            twin.run(0.1)
        said = next(line for line in lines if 'Foxglove: ' in line)
        assert '[WARN]' in said and 'anyone who reaches that address can watch' in said, said
        # served from the kinematics process: no process of its own
        assert said.startswith('[kinematics] '), said
        assert not any(line.startswith('[foxglove_server]') for line in lines), lines
        port = int(re.search(r'ws://0\.0\.0\.0:(\d+)', said).group(1))
        # 0.0.0.0 is every address of the machine, loopback among them
        with websockets_sync.connect(f'ws://127.0.0.1:{port}', subprotocols=[SUBPROTOCOL],
                                     open_timeout=10) as connection:
            viewer = Viewer(connection)
            accel = '/' + topics.tray('intermediate', 'accel')
            assert viewer.wait_for_channels([accel, '/diagnostics']), sorted(viewer.topics)
            received = viewer.messages(
                viewer.subscribe([accel, '/diagnostics']), 30.0,
                enough=lambda got: got[accel] and any(
                    name.endswith('intermediate tray') for name in _status_names(got)))
    assert received[accel] and received['/diagnostics']
    assert any(name.endswith('intermediate tray') for name in _status_names(received)), \
        _status_names(received)


def _status_names(received):
    """Return the names of the statuses in the ``/diagnostics`` messages received."""
    return {status.name for _, payload in received['/diagnostics'] for status in
            TYPESTORE.deserialize_cdr(payload, 'diagnostic_msgs/msg/DiagnosticArray').status}


def test_without_the_sdk_the_node_says_what_to_install_in_one_line():
    # as on a machine without the foxglove extra: the import of the SDK fails
    script = ('import sys; sys.modules["foxglove"] = None\n'
              'from shaker_twin.nodes.foxglove_server import main\n'
              'sys.exit(main(["foxglove_server"]))')
    result = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                            timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert result.stderr.strip().splitlines() == [
        'foxglove_server: error: the Foxglove server needs the foxglove-sdk package: '
        'pip install foxglove-sdk'], result.stderr


def test_nodes_composed_in_one_process_say_which_cannot_start_in_one_line():
    composed = [sys.executable, '-m', 'shaker_twin.nodes.composed']
    cases = [(['kinematics', 'foxglove_server', '--ros-args', '-p', 'geometry.l_oa:=-1.0'],
              'kinematics: error: geometry.l_oa must be a positive length, got -1.0 m'),
             (['kinematics', 'planner'], "composed: error: unknown node 'planner'; the package "
              'has crank_driver, kinematics, monitor, rig, material, foxglove_server'),
             (['kinematics', 'kinematics'], 'composed: error: name each node to run once: '
              'python -m shaker_twin.nodes.composed NODE [NODE ...] [--ros-args ...]')]
    for arguments, says in cases:
        result = subprocess.run([*composed, *arguments], capture_output=True, text=True,
                                timeout=60)
        assert result.returncode == 2, result.stdout + result.stderr
        assert [line for line in result.stderr.splitlines() if line.strip()] == [says], (
            result.stderr)
