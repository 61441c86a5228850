# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The nodes on a real ROS graph (this session's own domain, localhost only)."""

import json
import math
from pathlib import Path
import re
import signal
import sys
import time

from decoding import assert_every_message_decodes
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from graph import stamp_ns
import numpy as np
import psutil
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from sensor_msgs.msg import JointState

from shaker_twin import topics
from shaker_twin.model.drive.loads import drive_cycle, DriveModel, MassModel
from shaker_twin.model.material.conveying import ideal_speed
from shaker_twin.model.mechanism.crank_stream import CrankStream, FIT_START_SAMPLES
from shaker_twin.model.mechanism.figures import cycle_figures
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import OK, STALE
from shaker_twin.nodes.messages import crank_message, seconds_to_stamp, stamp_to_seconds
from shaker_twin.nodes.qos import fast_dds_profiles

# the fixtures ros_context, processes and probe: conftest.py
pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]


def _set_frequency(probe, value, ramp_time=None):
    client = probe.node.create_client(SetParameters, '/crank_driver/set_parameters')
    parameters = [Parameter(name='frequency_hz', value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))]
    if ramp_time is not None:
        parameters.append(Parameter(name='ramp_time_s', value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=float(ramp_time))))
    response = probe.call(client, SetParameters.Request(parameters=parameters))
    probe.node.destroy_client(client)
    assert response is not None, 'crank_driver set_parameters did not answer'
    return response.results[0]


def _speed_hz(message):
    return message.velocity[0] / (2 * math.pi)


def test_tray_outputs_equal_the_model_at_every_crank_stamp(processes, probe):
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.3')
    processes.node('kinematics')
    crank = probe.record(topics.CRANK, JointState)
    outputs = {(tray, kind): probe.record(topics.tray(tray, kind), message_type)
               for tray in TRAYS for kind, message_type in (
                   ('pose', PoseStamped), ('twist', TwistStamped), ('accel', AccelStamped))}
    for kind, topic in (('crank_wrench', topics.CRANK_WRENCH),
                        ('frame_wrench', topics.FRAME_WRENCH)):
        outputs[('drive', kind)] = probe.record(topic, WrenchStamped)
    assert probe.spin_until(lambda: all(r.raw for r in outputs.values()) and crank.raw, 20.0), \
        processes.output('kinematics')
    probe.spin_for(0.5)
    assert _set_frequency(probe, 12.0, 0.4).successful   # a ramp inside the recording
    probe.spin_for(1.5)
    crank_messages = crank.messages()
    crank_stamps = [stamp_ns(m) for m in crank_messages]
    assert crank_stamps == sorted(crank_stamps) and len(set(crank_stamps)) == len(crank_stamps)
    for (tray, kind), recording in outputs.items():
        stamps = [stamp_ns(m) for m in recording.messages()]
        # every crank sample in the span both streams cover has its output: none lost
        low, high = max(stamps[0], crank_stamps[0]), min(stamps[-1], crank_stamps[-1])
        inside = [s for s in crank_stamps if low <= s <= high]
        assert [s for s in stamps if low <= s <= high] == inside, f'{tray} {kind}'
        assert len(inside) > 1500
    # the values are the pure model's, fed with the same samples and the same estimator
    linkage, stream = Linkage(Geometry.paper()), CrankStream(0.02, 0.1, nanoseconds=True)
    drive = DriveModel(linkage, MassModel())
    origin = crank_stamps[0]
    # compare once the node's estimator window (20 ms) holds the same samples as ours: the
    # node's first sample is at or before the first output seen on any topic
    node_start = min(stamp_ns(recording.messages()[0]) for recording in outputs.values())
    compare_from = max(origin, node_start) + 50_000_000
    expected = {}
    for message, stamp in zip(crank_messages, crank_stamps):
        sample = stream.accept(stamp, message.position[0], message.velocity[0])
        if stamp > compare_from:
            expected[stamp] = (*linkage.solve_sample(sample.angle, sample.speed,
                                                     sample.acceleration),
                               *drive.loads_sample(sample.angle, sample.speed,
                                                   sample.acceleration))
    compared = 0
    for index, tray in enumerate(TRAYS):
        for message in outputs[(tray, 'accel')].messages():
            values = expected.get(stamp_ns(message))
            if values is None:
                continue
            linear = message.accel.linear
            np.testing.assert_allclose([linear.x, linear.y, linear.z],
                                       [values[6 * index + 4], 0.0, values[6 * index + 5]],
                                       rtol=1e-12, atol=1e-12)
            compared += 1
        # the newest poses whose crank sample the probe holds too: a pose can reach the probe
        # before the crank sample it came from, when the recording stops between the two
        poses = [m for m in outputs[(tray, 'pose')].messages() if stamp_ns(m) in expected]
        assert len(poses) > 1500
        for message in poses[-5:]:
            values = expected[stamp_ns(message)]
            assert (message.pose.position.x, message.pose.position.z) == pytest.approx(
                values[6 * index:6 * index + 2], abs=1e-15)
            assert message.header.frame_id == 'machine_frame'
    assert compared > 3 * 1500
    # the drive's loads: torque driving the crank and the frame's shaking force and moment,
    # planar moments (x towards z) being -y
    compared = 0
    # paired by stamp: under load the probe's own reader of one of them may miss a message
    frame_wrenches = {stamp_ns(m): m for m in outputs[('drive', 'frame_wrench')].messages()}
    for crank_wrench in outputs[('drive', 'crank_wrench')].messages():
        frame_wrench = frame_wrenches.get(stamp_ns(crank_wrench))
        values = expected.get(stamp_ns(crank_wrench))
        if values is None or frame_wrench is None:
            continue
        torque, _, force_x, force_z, moment = values[18:]
        np.testing.assert_allclose(
            [crank_wrench.wrench.torque.y, frame_wrench.wrench.force.x,
             frame_wrench.wrench.force.z, frame_wrench.wrench.torque.y],
            [-torque, force_x, force_z, -moment], rtol=1e-12, atol=1e-12)
        assert crank_wrench.wrench.force.x == 0.0 and frame_wrench.wrench.force.y == 0.0
        compared += 1
    assert compared > 1500


def test_a_frequency_change_ramps_and_bad_values_are_refused(processes, probe):
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.4')
    crank = probe.record(topics.CRANK, JointState)
    assert probe.spin_until(lambda: crank.raw and abs(_speed_hz(crank.last()) - 10) < 1e-9,
                            20.0), processes.output('crank_driver')
    probe.spin_for(0.3)   # steady at 10 Hz, well after the ramp from rest
    # rclpy's range check (from the descriptor) or the schema's own check: either names it
    for value, says in ((-1.0, 'out of range Min: 0.0, Max: 50.0'), (math.nan, 'value: nan'),
                        (60.0, 'out of range Min: 0.0, Max: 50.0')):
        result = _set_frequency(probe, value)
        assert not result.successful and 'frequency_hz' in result.reason, result.reason
        assert says in result.reason, result.reason
    start = len(crank.raw)
    assert _set_frequency(probe, 13.0).successful
    assert probe.spin_until(lambda: abs(_speed_hz(crank.last()) - 13) < 1e-9, 5.0)
    probe.spin_for(0.2)
    messages = crank.messages()[start - 100:]
    stamps = np.array([stamp_ns(m) for m in messages])
    assert set(np.diff(stamps)) == {1_000_000}           # an exact 1 kHz grid, none missing
    hz = np.array([_speed_hz(m) for m in messages])
    assert hz[0] == pytest.approx(10.0) and hz[-1] == pytest.approx(13.0)
    assert np.all(np.diff(hz) >= -1e-12)                  # smooth, never overshooting back
    # a half-cosine spends 87.2 % of its time between 1 % and 99 % of the change
    rising = stamps[(hz > 10.03) & (hz < 12.97)]
    assert (rising[-1] - rising[0]) * 1e-9 == pytest.approx(0.872 * 0.4, abs=0.003)
    # the angle is the integral of the speed: trapezoids between samples
    angles = np.array([m.position[0] for m in messages])
    speeds = 2 * math.pi * hz
    steps = np.diff(angles) - 0.5 * (speeds[1:] + speeds[:-1]) * np.diff(stamps) * 1e-9
    assert np.max(np.abs(steps)) < 1e-6


def _levels_of(diagnostics, tray):
    return [ord(s.level) for m in diagnostics.messages() for s in m.status
            if s.name == f'monitor: {tray} tray']


def test_diagnostics_follow_the_speed_and_go_stale(processes, probe):
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.3')
    processes.node('kinematics')
    processes.node('monitor', '-p', 'limits.drive.crank_torque.warn_max:=0.3')
    diagnostics = probe.record('/diagnostics', DiagnosticArray)

    def upper_is(level, hold=0.0):
        ok = probe.spin_until(lambda: _levels_of(diagnostics, 'upper')[-1:] == [level], 10.0)
        probe.spin_for(hold)
        return ok and _levels_of(diagnostics, 'upper')[-1] == level

    assert upper_is(0, hold=1.2), processes.output('monitor')
    start = len(_levels_of(diagnostics, 'upper'))
    for frequency, level in ((13.0, 1), (15.0, 2), (10.0, 0)):
        assert _set_frequency(probe, frequency).successful
        assert upper_is(level, hold=1.2), (frequency, _levels_of(diagnostics, 'upper')[start:])
    levels = _levels_of(diagnostics, 'upper')[start - 1:]    # from the last OK at 10 Hz
    changes = [level for i, level in enumerate(levels) if i == 0 or level != levels[i - 1]]
    assert changes in ([0, 1, 2, 1, 0], [0, 1, 2, 0]), changes    # no flapping
    for tray in ('lower', 'intermediate'):
        assert set(_levels_of(diagnostics, tray)[start:]) == {0}
    message = [s for m in diagnostics.messages() for s in m.status
               if s.name == 'monitor: upper tray'][-1]
    values = {v.key: v.value for v in message.values}
    assert float(values['peak_horizontal_g']) == pytest.approx(2.891, abs=0.01)
    assert message.hardware_id == 'shaker_twin/upper_tray'
    # what the motion means for the material, at the model's figures for 10 Hz
    figures = cycle_figures(Linkage(Geometry.paper()), 10.0)['upper']
    assert values['regime'] == 'throwing'
    assert float(values['throw_number']) == pytest.approx(figures.throw_number, abs=0.01)
    assert float(values['vibration_angle_deg']) == pytest.approx(figures.path_slope, abs=0.5)
    assert float(values['ideal_conveying_speed_mps']) == pytest.approx(
        float(ideal_speed(figures.throw_number, math.radians(figures.path_slope), 0.0, 10.0)[0]),
        rel=0.05)
    # the drive: its peaks, and the torque limit the test set
    drive_statuses = [s for m in diagnostics.messages() for s in m.status
                      if s.name == 'monitor: drive']
    assert drive_statuses and drive_statuses[-1].hardware_id == 'shaker_twin/drive'
    drive_values = {v.key: v.value for v in drive_statuses[-1].values}
    cycle = drive_cycle(DriveModel(Linkage(Geometry.paper()), MassModel()), 10.0)
    assert float(drive_values['peak_crank_torque_nm']) == pytest.approx(cycle.peak_torque,
                                                                        rel=0.02)
    assert float(drive_values['peak_drive_power_w']) == pytest.approx(cycle.peak_power, rel=0.02)
    assert ord(drive_statuses[-1].level) == 1
    assert 'peak crank torque' in drive_statuses[-1].message
    processes.stop('crank_driver')
    assert probe.spin_until(lambda: all(_levels_of(diagnostics, tray)[-1:] == [3]
                                        for tray in TRAYS), 5.0)


def _crank_sample(seconds, angle, speed, names=('crank',)):
    message = crank_message(seconds_to_stamp(seconds), angle, speed)
    message.name = list(names)
    if not names:
        message.position, message.velocity = [], []
    return message


def test_bad_crank_samples_are_dropped_and_the_next_good_one_is_processed(processes, probe):
    processes.node('kinematics')
    accel = probe.record(topics.tray('upper', 'accel'), AccelStamped)
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    publisher = probe.node.create_publisher(JointState, topics.CRANK, 10)
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0 and
                            accel.subscription.get_publisher_count() > 0, 20.0)
    probe.spin_for(0.5)
    samples = [_crank_sample(100.000, 0.1, 62.8),
               _crank_sample(100.001, math.nan, 62.8),
               _crank_sample(100.002, 0.2, math.inf),
               _crank_sample(100.003, 0.3, 62.8, names=('wheel',)),
               _crank_sample(100.004, 0.3, 62.8, names=()),
               _crank_sample(99.999, 0.3, 62.8),                       # older than the last
               _crank_sample(100.005, 0.4, 62.8)]
    for sample in samples:
        publisher.publish(sample)
        probe.spin_for(0.02)
    assert probe.spin_until(lambda: len(accel.raw) >= 2, 5.0)
    probe.spin_for(0.3)
    assert [stamp_ns(m) for m in accel.messages()] == [100_000_000_000, 100_005_000_000]
    assert all(math.isfinite(v) for m in accel.messages()
               for v in (m.accel.linear.x, m.accel.linear.y, m.accel.linear.z))

    def report():
        found = [s for m in diagnostics.messages() for s in m.status
                 if s.name == 'kinematics: crank input']
        return {v.key: v.value for v in found[-1].values} if found else {}
    assert probe.spin_until(lambda: report().get('dropped') == '5', 3.0), report()
    values = report()
    assert values['dropped: non-finite angle or speed'] == '2'
    assert values['dropped: no crank.joint entry'] == '2'
    assert values['dropped: stamp not newer than the last'] == '1'
    assert processes.started['kinematics'].poll() is None


@pytest.mark.parametrize('override, named', [('geometry.l_ab:=0.1', 'geometry.l_ab'),
                                             ('geometry.branch:=middle', 'geometry.branch'),
                                             ('geometry.l_oa:=abc', 'geometry.l_oa')])
def test_unusable_geometry_exits_nonzero_naming_the_parameter(processes, override, named):
    process = processes.node('kinematics', '-p', override)
    assert process.wait(timeout=30) == 2
    output = processes.output('kinematics')
    assert named in output and 'Traceback' not in output, output


def _bringup(processes, *args):
    return processes.command('bringup', sys.executable, '-m', 'shaker_twin.cli.bringup', *args)


def _node_children(process):
    children = []
    for child in psutil.Process(process.pid).children(recursive=True):
        try:
            if any('shaker_twin.nodes.' in part for part in child.cmdline()):
                children.append(child)
        except psutil.Error:  # gone, or a zombie not yet reaped
            pass
    return children


def _running(children):
    alive = []
    for child in children:
        try:
            if child.is_running() and child.status() != psutil.STATUS_ZOMBIE:
                alive.append(child)
        except psutil.NoSuchProcess:
            pass
    return alive


def _wait_for_table(processes):
    """Wait until bringup's table shows the upper tray OK, i.e. the whole twin runs."""
    deadline = 30.0
    end = time.monotonic() + deadline
    while time.monotonic() < end:
        if re.search(r'^upper .* OK$', processes.output('bringup'), flags=re.MULTILINE):
            return
        time.sleep(0.1)
    raise AssertionError('the table never showed the upper tray OK:\n'
                         + processes.output('bringup'))


def test_bringup_stops_every_node_on_sigterm(processes):
    process = _bringup(processes)
    _wait_for_table(processes)
    children = _node_children(process)
    assert len(children) == 3, processes.output('bringup')
    code = processes.stop('bringup', signal.SIGTERM, timeout=15.0)
    output = processes.output('bringup')
    assert code == 0, output
    assert not _running(children), output
    assert 'SIGTERM received, stopping' in output and 'all nodes stopped cleanly' in output, \
        output


@pytest.mark.parametrize('how', ['default', '--no-preallocate', 'own profiles file'])
def test_bringup_preallocates_each_nodes_stream_histories(processes, monkeypatch, tmp_path, how):
    # by default each node gets a Fast DDS profiles file of its own streams and the discovery
    # settings, removed at the end; --no-preallocate leaves only the discovery settings, and a
    # profiles file of the user's own is left to rule
    own = tmp_path / 'mine.xml'
    if how == 'own profiles file':
        own.write_text(fast_dds_profiles([]))
        monkeypatch.setenv('FASTRTPS_DEFAULT_PROFILES_FILE', str(own))
    process = _bringup(processes, '--duration', '30', *([how] if how.startswith('--') else []))
    _wait_for_table(processes)
    given = {}
    for child in _node_children(process):
        role = next(part for part in child.cmdline() if part.startswith('shaker_twin.nodes.'))
        given[role.rsplit('.', 1)[1]] = child.environ().get('FASTRTPS_DEFAULT_PROFILES_FILE')
    assert sorted(given) == ['crank_driver', 'kinematics', 'monitor']
    if how == 'own profiles file':
        assert set(given.values()) == {str(own)}
    else:
        for role, path in given.items():
            assert Path(path).read_text() == fast_dds_profiles([role], how == 'default')
    assert processes.stop('bringup', signal.SIGTERM, timeout=15.0) == 0
    output = processes.output('bringup')
    assert 'XMLPARSER' not in output, output    # Fast DDS took every file
    assert ('the stream histories are left to it' in output) == (how == 'own profiles file')
    if how != 'own profiles file':
        assert not any(Path(path).exists() for path in given.values())


def test_bringup_reports_a_killed_node_and_stops_the_rest(processes):
    process = _bringup(processes)
    _wait_for_table(processes)
    children = _node_children(process)
    victim = next(c for c in children if 'shaker_twin.nodes.kinematics' in c.cmdline())
    victim.kill()
    assert process.wait(timeout=15.0) == 1, processes.output('bringup')
    output = processes.output('bringup')
    assert 'kinematics was killed by SIGKILL' in output, output
    assert not _running(children), output


def test_bringup_respawns_a_killed_node_and_the_twin_carries_on(processes, probe):
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    process = _bringup(processes, '--respawn', '--duration', '30')
    _wait_for_table(processes)
    victim = next(c for c in _node_children(process)
                  if 'shaker_twin.nodes.kinematics' in c.cmdline())
    killed_at = time.time()
    victim.kill()
    # without kinematics the monitor's trays go STALE; once it is back, OK again. Judged by
    # the statuses' stamps, not their order of arrival: the probe may still hold statuses from
    # before the kill (the start-up's own STALE among them) when it is first spun.
    assert probe.spin_until(lambda: _first_stamp(diagnostics, 'upper', STALE, killed_at), 15.0), \
        processes.output('bringup')
    stale_at = _first_stamp(diagnostics, 'upper', STALE, killed_at)
    assert probe.spin_until(lambda: _first_stamp(diagnostics, 'upper', OK, stale_at), 20.0), \
        processes.output('bringup')
    assert not victim.is_running() or victim.status() == psutil.STATUS_ZOMBIE
    assert len(_running(_node_children(process))) == 3
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=20.0) == 0, processes.output('bringup')
    output = processes.output('bringup')
    assert 'kinematics was killed by SIGKILL; restarting it (restart 1)' in output, output
    assert 'respawn: kinematics restarted 1 time (was killed by SIGKILL)' in output, output


def test_bringup_stopped_while_a_respawned_node_starts_stops_cleanly(processes):
    # SIGTERM while the new kinematics is still importing (before it takes signals itself):
    # a stop as asked, not a death by SIGINT with a KeyboardInterrupt traceback
    process = _bringup(processes, '--respawn', '--duration', '30')
    _wait_for_table(processes)
    victim = next(c for c in _node_children(process)
                  if 'shaker_twin.nodes.kinematics' in c.cmdline())
    victim.kill()
    deadline = time.monotonic() + 10.0
    while 'restarting it (restart 1)' not in processes.output('bringup'):
        assert time.monotonic() < deadline, processes.output('bringup')
        time.sleep(0.01)
    process.send_signal(signal.SIGTERM)
    assert process.wait(timeout=20.0) == 0, processes.output('bringup')
    output = processes.output('bringup')
    assert 'all nodes stopped cleanly' in output and 'Traceback' not in output, output


def test_respawn_gives_up_on_a_node_that_keeps_dying(processes):
    # a monitor killed three times, each time within 5 s of its start: a crash loop
    process = _bringup(processes, '--respawn', '--duration', '30')
    _wait_for_table(processes)
    # four kills: the first may come more than 5 s after the start, and then does not count
    for attempt in range(4):
        deadline = time.monotonic() + 10.0
        while time.monotonic() < deadline and process.poll() is None:
            monitors = [c for c in _running(_node_children(process))
                        if 'shaker_twin.nodes.monitor' in c.cmdline()]
            if monitors:
                monitors[0].kill()
                psutil.wait_procs(monitors[:1], timeout=5.0)  # gone before the next one
                break
            time.sleep(0.05)
    assert process.wait(timeout=30.0) == 1, processes.output('bringup')
    output = processes.output('bringup')
    assert 'monitor was killed by SIGKILL 3 times within 5 s of starting; not restarting it' \
        in output, output


def _first_stamp(diagnostics, tray, level, after):
    """Return the first stamp [s] after ``after`` of a status of ``tray`` at ``level``."""
    stamps = [stamp_to_seconds(m.header.stamp) for m in diagnostics.messages() for s in m.status
              if s.name == f'monitor: {tray} tray' and ord(s.level) == level]
    return min((stamp for stamp in stamps if stamp > after), default=None)


def test_single_process_bringup_runs_the_twin(processes):
    process = _bringup(processes, '--single-process', '--duration', '5')
    assert process.wait(timeout=40.0) == 0, processes.output('bringup')
    report = processes.output('bringup').split('bringup: ran', 1)[1]
    upper = next(line for line in report.splitlines() if line.startswith('upper'))
    assert upper.split()[-1] == 'OK'
    assert float(upper.split()[1]) == pytest.approx(2.891, abs=0.02), report


def test_record_the_twin_then_validate_the_bag(processes, tmp_path):
    from shaker_twin.cli.validate import main as validate
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.3')
    processes.node('kinematics')
    bag = tmp_path / 'twin_bag'
    recorder = processes.command('record', sys.executable, '-m', 'shaker_twin.cli.record',
                                 '-o', str(bag))
    # the twin's 14 topics (kinematics also reports its input on /diagnostics)
    assert processes.wait_for_output('record', 'on 14 topics', 30.0), processes.output('record')
    # two seconds of the twin's 12 streams at 1 kHz in the bag, however long that takes here
    assert processes.wait_for_recorded('record', 24000, 60.0), processes.output('record')
    # SIGTERM, as a service manager stops it: the bag must still be complete
    assert processes.stop('record', signal.SIGTERM, timeout=15.0) == 0, \
        processes.output('record')
    output = processes.output('record')
    assert 'SIGTERM received; wrote' in output and 'never seen' not in output, output
    assert (bag / 'metadata.yaml').is_file()
    # every recorded message decodes with rosbags' strict decoder and with rclpy, and the
    # bag places the trays (/tf_static, from the kinematics node's own geometry)
    assert assert_every_message_decodes(bag)['/tf_static'] == 1
    report = tmp_path / 'report.json'
    assert validate([str(bag), '--report', str(report)]) == 0
    result = json.loads(report.read_text())
    assert result['crank_samples'] > 1500
    for entry in result['trays'].values():
        assert entry['model']['max_acceleration_error_mps2'] == 0.0
        assert entry['model']['acceleration_unmatched'] == 0
    # the live node's drive wrenches are the offline recomputation's, exactly
    drive = result['drive']['model']
    assert drive['max_crank_torque_error_nm'] == 0.0 and drive['max_frame_force_error_n'] == 0.0
    assert drive['crank_torque_unmatched'] == 0 and drive['crank_torque_matched'] > 1500
    assert recorder.returncode == 0


@pytest.mark.parametrize('source', ['crank_driver', 'rig'])
def test_bringup_records_the_twin_it_starts(processes, tmp_path, source):
    from shaker_twin.bags.reader import Bag
    from shaker_twin.cli.validate import main as validate
    bag = tmp_path / 'bringup_bag'
    # at 250 Hz: this is a test of the held start and of what the bag holds, not of
    # throughput; at 1 kHz the whole twin with the rig and a recorder of 17 topics takes most of
    # two cores (RELIABILITY.md, benchmarks/soak.py), and a CI host in a slow spell fell behind
    rates = tmp_path / 'rates.yaml'
    rates.write_text(''.join(
        f'/**/{node}:\n  ros__parameters:\n    {name}: 250.0\n' for node, name in (
            ('crank_driver', 'publish_rate_hz'), ('rig', 'publish_rate_hz'),
            ('monitor', 'rig.expected_rate_hz'))))
    process = _bringup(processes, '--record', str(bag), '--duration', '6',
                       '--params-file', str(rates), *(['--rig-sim'] if source == 'rig' else []))
    assert process.wait(timeout=40.0) == 0, processes.output('bringup')
    output = processes.output('bringup')
    # the source held until the recorder heard every topic: nothing unmatched at the start
    assert 'all nodes stopped cleanly' in output and 'crank started' in output, output
    assert 'unmatched' not in output, output
    if source == 'crank_driver':
        report = tmp_path / 'report.json'
        assert validate([str(bag), '--report', str(report)]) == 0, report.read_text()
        return
    with Bag(bag) as recorded:
        data = recorded.read([topics.CRANK, *(topics.rig_imu(tray) for tray in TRAYS),
                              topics.tray('upper', 'accel')])
    crank = np.sort(data[topics.CRANK]['stamps'])
    assert np.all(np.diff(crank) == 4_000_000)     # the rates file reached the rig: 250 Hz
    # the rig's first sample, encoder and accelerometers alike, is in the bag; the twin's
    # outputs start at the third (the first two start its speed fit: a position-only encoder)
    firsts = {topic: int(data[topic]['stamps'].min() - crank[0]) for topic in data}
    assert all(firsts[topics.rig_imu(tray)] == 0 for tray in TRAYS), firsts
    assert data[topics.tray('upper', 'accel')]['stamps'].min() == crank[FIT_START_SAMPLES], firsts


def test_replay_with_clock_reproduces_the_monitors_verdicts(processes, probe, tmp_path):
    from shaker_twin.bags.reader import Bag
    from shaker_twin.cli.rig_sim import main as rig_sim
    from shaker_twin.model.monitoring.limits import (bands_from_parameters, cycle_window,
                                                     LIMIT_PARAMETERS, TrayRule)
    from shaker_twin.model.schema import values_from
    bag = tmp_path / 'at_13_hz'
    assert rig_sim(['-o', str(bag), '--duration', '3', '--frequency', '13', '--with-twin',
                    '--jitter-us', '0']) == 0
    # what the rules say of the recording itself, offline
    bands = bands_from_parameters(values_from(LIMIT_PARAMETERS, {}))
    expected = {}
    with Bag(bag) as recording:
        data = recording.read([topics.tray(tray, 'accel') for tray in TRAYS])
    for tray in TRAYS:
        rule = TrayRule(tray, bands[tray])
        accel = data[topics.tray(tray, 'accel')]
        stamps, linear = accel['stamps'], accel['linear']
        for stamp, (ax, _, az) in zip(stamps * 1e-9, linear):
            rule.add(stamp, ax, az)
        expected[tray] = rule.verdict(stamps[-1] * 1e-9, cycle_window(2 * math.pi * 13, 1.0),
                                      0.5).level
    assert expected == {'lower': 0, 'intermediate': 0, 'upper': 1}
    processes.node('monitor', '-p', 'use_sim_time:=true')
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    probe.spin_for(1.0)
    player = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                               str(bag), '--clock', '--delay', '2')
    assert probe.spin_until(lambda: player.poll() is not None, 30.0), processes.output('replay')
    assert player.returncode == 0 and 'played' in processes.output('replay')
    for tray in TRAYS:
        levels = _levels_of(diagnostics, tray)
        # while the bag plays (sim time stops with it, so no STALE afterwards)
        assert levels and levels[-1] == expected[tray], (tray, levels)
    stamps = [m.header.stamp.sec for m in diagnostics.messages()]
    assert stamps and all(abs(s - 1_765_000_000) < 10 for s in stamps)   # bag time, not wall


def test_replay_refuses_an_unusable_bag(processes, tmp_path):
    player = processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay',
                               str(tmp_path / 'nothing'))
    assert player.wait(timeout=30) == 2
    output = processes.output('replay')
    assert 'replay: error:' in output and 'Traceback' not in output


def test_a_killed_recorders_bag_is_repaired(processes, probe, tmp_path):
    from shaker_twin.bags.reader import Bag
    from shaker_twin.cli.repair import main as repair
    from shaker_twin.cli.validate import main as validate
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.3')
    processes.node('kinematics')
    published = probe.record(topics.CRANK, JointState)   # what went out, to count
    # the probe hears the driver before the recorder starts, so it saw all the recorder could
    # (discovery takes from under 2 s to about 4 s here)
    assert probe.spin_until(lambda: published.raw, 20.0), processes.output('crank_driver')
    bag = tmp_path / 'killed'
    processes.command('record', sys.executable, '-m', 'shaker_twin.cli.record', '-o', str(bag))
    assert probe.spin_until(lambda: 'on 14 topics' in processes.output('record'), 30.0), \
        processes.output('record')
    probe.spin_for(3.0)
    assert processes.stop('record', signal.SIGKILL) == -signal.SIGKILL
    assert not (bag / 'metadata.yaml').exists()
    probe.spin_for(0.5)
    fixed = tmp_path / 'fixed'
    assert repair([str(bag), '-o', str(fixed)]) == 0
    with Bag(fixed) as repaired:
        arrays = repaired.read([topics.CRANK, topics.tray('upper', 'accel'), topics.FRAME_WRENCH])
    stamps = np.sort(arrays[topics.CRANK]['stamps'])
    assert len(stamps) > 1000
    assert set(np.diff(stamps).tolist()) == {1_000_000}   # complete: no gaps
    # against what was published: every kept sample is one, byte for byte in value, and the
    # kept ones are all the samples between the first and the last kept
    sent = {stamp_ns(m): m.position[0] for m in published.messages()}
    kept = [s for s in stamps.tolist() if s >= min(sent)]
    assert len(kept) > 1000 and set(kept) <= set(sent), (len(kept), len(sent))
    assert len([s for s in sent if kept[0] <= s <= kept[-1]]) == len(kept)
    kept_angles = dict(zip(arrays[topics.CRANK]['stamps'].tolist(),
                           arrays[topics.CRANK]['position'].tolist()))
    assert all(kept_angles[s] == sent[s] for s in kept)
    # the tray and drive outputs of every kept crank sample, from when the recorder had found
    # their topics to the end of what it kept
    for topic in (topics.tray('upper', 'accel'), topics.FRAME_WRENCH):
        outputs = arrays[topic]['stamps']
        inside = [s for s in stamps.tolist() if outputs.min() <= s <= outputs.max()]
        assert len(inside) > 1000 and set(inside) <= set(outputs.tolist()), topic
    lost_tail = len([s for s in sent if s > stamps[-1]])
    print(f'killed recorder: {len(stamps)} crank samples kept, {lost_tail} published after the '
          'last complete chunk (lost with it)')
    assert validate([str(fixed)]) == 0


def test_crank_driver_follows_sim_time(processes, probe):
    from rosgraph_msgs.msg import Clock
    processes.node('crank_driver', '-p', 'use_sim_time:=true', '-p', 'ramp_time_s:=0.0')
    crank = probe.record(topics.CRANK, JointState)
    clock = probe.node.create_publisher(Clock, '/clock', 10)
    assert probe.spin_until(lambda: clock.get_subscription_count() > 0, 20.0)
    probe.spin_for(0.5)
    assert not crank.raw                      # no /clock yet: nothing to stamp samples with
    start = 1_000_000_000_000                 # a sim time far from the wall clock's
    for step in range(1, 41):
        sec, nanosec = divmod(start + step * 5_000_000, 1_000_000_000)
        message = Clock()
        message.clock.sec, message.clock.nanosec = sec, nanosec
        clock.publish(message)
        probe.spin_for(0.02)
    assert probe.spin_until(lambda: len(crank.raw) > 50, 5.0)
    stamps = np.array([stamp_ns(m) for m in crank.messages()])
    assert stamps.min() >= start and stamps.max() <= start + 40 * 5_000_000
    assert set(np.diff(stamps)) == {1_000_000}


def test_kinematics_takes_a_best_effort_crank_publisher(processes, probe):
    from rclpy.qos import qos_profile_sensor_data
    processes.node('kinematics')
    accel = probe.record(topics.tray('upper', 'accel'), AccelStamped)
    publisher = probe.node.create_publisher(JointState, topics.CRANK,
                                            qos_profile_sensor_data)
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0 and
                            accel.subscription.get_publisher_count() > 0, 20.0)
    probe.spin_for(0.5)
    for index in range(20):
        publisher.publish(_crank_sample(200.0 + index * 1e-3, 0.1 * index, 62.8))
        probe.spin_for(0.01)
    assert probe.spin_until(lambda: len(accel.raw) >= 20, 5.0), len(accel.raw)


def test_replay_publishes_padded_payloads_that_subscribers_decode(processes, probe, tmp_path):
    from rosbags.highlevel import AnyReader
    from shaker_twin.bags.writer import BagWriter
    from shaker_twin.cli.rig_sim import main as rig_sim
    source, padded = tmp_path / 'source', tmp_path / 'padded'
    assert rig_sim(['-o', str(source), '--duration', '0.5', '--twin-only']) == 0
    with AnyReader([source]) as reader, BagWriter(padded) as writer:
        for connection in reader.connections:
            writer.add_topic(connection.topic, connection.msgtype)
        for connection, timestamp, data in reader.messages():
            writer.write(connection.topic, timestamp, bytes(data) + b'\x00' * 4)
    received = []
    probe.node.create_subscription(AccelStamped, topics.tray('upper', 'accel'), received.append,
                                   1000)
    # looped, so that what this test sees does not hang on how soon discovery matches it
    processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay', str(padded),
                      '--loop')
    assert probe.spin_until(lambda: len(received) >= 500, 30.0), \
        (len(received), processes.output('replay'))
    assert processes.stop('replay', signal.SIGINT, timeout=15.0) == 0, processes.output('replay')
    assert all(math.isfinite(m.accel.linear.x) for m in received)
    assert received[0].header.frame_id == 'machine_frame'
