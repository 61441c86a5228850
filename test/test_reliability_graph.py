# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Bad input into running nodes, run-time parameter abuse, and a crank that pauses.

Fuzzing runs against one node process per test for all of hypothesis' examples, so every
example also checks that the node survived the ones before it.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from graph import stamp_ns
from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from shaker_twin import topics
from shaker_twin.bags.cdr import decode_fixed
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.nodes.messages import seconds_to_stamp

# the fixtures ros_context, processes and probe: conftest.py
pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]
FUZZ = settings(max_examples=40, deadline=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture,
                                       HealthCheck.too_slow])
PUBLISH_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
ODD_FLOATS = st.one_of(st.floats(width=64), st.sampled_from(
    [math.nan, math.inf, -math.inf, 1e300, -1e300, 1e13, 700.0, 1e-300, 0.0]))
#: Where a fuzzed sample's stamp falls, relative to the last good one [s].
STAMP_OFFSETS = {'repeat': 0.0, 'backwards': -0.3, 'next': 1e-4, 'far future': 1e6,
                 'far past': -1e5}
OUTPUTS = {**{topics.tray(tray, kind): (message, f'geometry_msgs/msg/{message.__name__}')
              for tray in TRAYS for kind, message in (('pose', PoseStamped),
                                                      ('twist', TwistStamped),
                                                      ('accel', AccelStamped))},
           topics.CRANK_WRENCH: (WrenchStamped, 'geometry_msgs/msg/WrenchStamped'),
           topics.FRAME_WRENCH: (WrenchStamped, 'geometry_msgs/msg/WrenchStamped')}


def _joint_state(seconds, names, positions, velocities):
    message = JointState()
    message.header.stamp = seconds_to_stamp(seconds)
    message.name, message.position, message.velocity = list(names), positions, velocities
    return message


def _status_values(diagnostics, name):
    statuses = [s for m in diagnostics.messages() for s in m.status if s.name == name]
    return {v.key: v.value for v in statuses[-1].values} if statuses else {}


def _prime(probe, publish, arrived, timeout=20.0):
    """Publish good samples until the node has answered one: then it hears everything.

    A publisher may see a subscriber before the subscriber has matched it, and what is sent in
    between is lost; this closes that gap before the counting starts.
    """
    count = 0
    while count < timeout / 0.05 and not arrived():
        publish(count)
        count += 1
        probe.spin_for(0.05)
    assert arrived(), 'the node never answered'
    return count


def _all_finite(recording, msgtype):
    decoded = decode_fixed(msgtype, recording.raw)
    return all(np.isfinite(array).all() for array in decoded.values())


@FUZZ
@given(data=st.data())
def test_fuzzed_crank_input_never_breaks_the_kinematics_node(processes, probe, data):
    if 'kinematics' not in processes.started:  # one node for all examples
        processes.node('kinematics')
        probe.publisher = probe.node.create_publisher(JointState, topics.CRANK,
                                                      PUBLISH_QOS)
        probe.outputs = {topic: probe.record(topic, kind) for topic, (kind, _) in
                         OUTPUTS.items()}
        probe.diagnostics = probe.record('/diagnostics', DiagnosticArray)
        probe.good_stamp = 1e5
        _prime(probe, lambda k: probe.publisher.publish(_joint_state(
            probe.good_stamp - 10.0 + k * 1e-3, ['crank'], [0.0], [62.8])),
            lambda: all(r.raw for r in probe.outputs.values()))
    fuzzed = data.draw(st.lists(st.tuples(
        st.lists(st.sampled_from(['crank', 'other', 'Crank', '']), max_size=3),
        st.lists(ODD_FLOATS, max_size=3), st.lists(ODD_FLOATS, max_size=3),
        st.sampled_from(sorted(STAMP_OFFSETS))), min_size=1, max_size=4))
    for names, positions, velocities, where in fuzzed:
        probe.publisher.publish(_joint_state(probe.good_stamp + STAMP_OFFSETS[where], names,
                                             positions, velocities))
    # then a good sample: newer than anything accepted, or older by far (a clock restart)
    probe.good_stamp += 1e-3
    good = _joint_state(probe.good_stamp, ['crank'], [probe.good_stamp * 62.8], [62.8])
    probe.publisher.publish(good)
    expected = stamp_ns(good)
    assert probe.spin_until(lambda: all(r.raw and stamp_ns(r.last()) == expected
                                        for r in probe.outputs.values()), 10.0), \
        (fuzzed, processes.output('kinematics')[-2000:])
    assert processes.started['kinematics'].poll() is None
    for topic, recording in probe.outputs.items():
        assert _all_finite(recording, OUTPUTS[topic][1]), topic


def test_the_fuzzed_kinematics_node_counted_every_sample(processes, probe):
    # hypothesis runs the test above as one call; its last state is checked here, afresh
    processes.node('kinematics')
    publisher = probe.node.create_publisher(JointState, topics.CRANK, PUBLISH_QOS)
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    accel = probe.record(topics.tray('upper', 'accel'), AccelStamped)
    _prime(probe, lambda k: publisher.publish(_joint_state(1.0 + k * 1e-3, ['crank'], [0.0],
                                                           [62.8])), lambda: accel.raw)

    def counts():
        values = _status_values(diagnostics, 'kinematics: crank input')
        return tuple(int(values.get(key, -1)) for key in ('received', 'published', 'dropped'))

    # the node reports once a second: wait for a report after the priming
    first = len(diagnostics.raw)
    assert probe.spin_until(lambda: len(diagnostics.raw) > first + 1, 5.0)
    received, published, dropped = counts()
    accel.raw.clear()
    bad = [(['crank'], [math.nan], [1.0]), (['crank'], [0.0], [math.inf]), (['x'], [0.0], [1.0]),
           (['crank'], [], [1.0]), (['crank'], [0.0], [1e300]), (['crank'], [1e300], [1.0])]
    stamp = 10.0
    # no velocity: a position-only encoder's reading, which starts a speed estimate (not a
    # drop); the velocity after it starts the velocity fit afresh
    publisher.publish(_joint_state(stamp - 1e-3, ['crank'], [0.0], []))
    for names, positions, velocities in bad:
        publisher.publish(_joint_state(stamp, names, positions, velocities))
    publisher.publish(_joint_state(stamp, ['crank'], [0.0], [62.8]))      # good
    publisher.publish(_joint_state(stamp, ['crank'], [0.1], [62.8]))      # repeated stamp
    publisher.publish(_joint_state(stamp + 1e-3, ['crank'], [0.1], [62.8]))  # good
    assert probe.spin_until(lambda: counts()[0] == received + 10, 5.0), \
        (counts(), received, processes.output('kinematics'))
    assert counts() == (received + 10, published + 2, dropped + 7)
    values = _status_values(diagnostics, 'kinematics: crank input')
    assert values['speed_estimate_starts'] == '1'
    assert values['dropped: non-finite angle or speed'] == '2'
    assert values['dropped: speed beyond crank_max_frequency_hz'] == '1'
    assert values['dropped: angle beyond 1e12 rad'] == '1'
    assert values['dropped: stamp not newer than the last'] == '1'
    assert len(accel.raw) == 2


# the monitor reports about once a second: each example waits for a report, so fewer of them
@settings(FUZZ, max_examples=20)
@given(data=st.data())
def test_fuzzed_accel_input_never_breaks_the_monitor(processes, probe, data):
    if 'monitor' not in processes.started:
        processes.node('monitor', '-p', 'stale_timeout_s:=30.0')
        probe.publisher = probe.node.create_publisher(AccelStamped, topics.tray('upper', 'accel'),
                                                      PUBLISH_QOS)
        probe.crank = probe.node.create_publisher(JointState, topics.CRANK, PUBLISH_QOS)
        probe.diagnostics = probe.record('/diagnostics', DiagnosticArray)
        probe.stamp = 1e5
        probe.refused = 0

        def prime(k):
            message = AccelStamped()
            message.header.stamp = seconds_to_stamp(probe.stamp - 10.0 + k * 1e-3)
            probe.publisher.publish(message)
            probe.crank.publish(_joint_state(probe.stamp - 10.0, ['crank'], [0.0], [62.8]))

        _prime(probe, prime, lambda: _status_values(probe.diagnostics, 'monitor: upper tray')
               .get('samples', '0') != '0')
        # a report after the priming: the samples the monitor has counted so far
        first = len(probe.diagnostics.raw)
        probe.spin_until(lambda: len(probe.diagnostics.raw) > first + 1, 5.0)
        probe.sent = int(_status_values(probe.diagnostics, 'monitor: upper tray')['samples'])
    samples = data.draw(st.lists(st.tuples(ODD_FLOATS, ODD_FLOATS, st.sampled_from(
        sorted(STAMP_OFFSETS))), min_size=1, max_size=6))
    crank = data.draw(st.tuples(ODD_FLOATS, ODD_FLOATS))
    probe.crank.publish(_joint_state(probe.stamp, ['crank'], [crank[0]], [crank[1]]))
    for x, z, where in samples:
        message = AccelStamped()
        message.header.stamp = seconds_to_stamp(probe.stamp + STAMP_OFFSETS[where])
        message.accel.linear.x, message.accel.linear.z = x, z
        probe.publisher.publish(message)
        probe.refused += not (math.isfinite(x) and math.isfinite(z))
    probe.sent += len(samples)
    probe.stamp += 1e-3

    def caught_up():
        values = _status_values(probe.diagnostics, 'monitor: upper tray')
        return values.get('dropped') == str(probe.refused) and \
            values.get('samples') == str(probe.sent - probe.refused)

    assert probe.spin_until(caught_up, 5.0), (samples, processes.output('monitor')[-2000:])
    assert processes.started['monitor'].poll() is None
    for message in probe.diagnostics.messages():
        for status in message.status:
            for item in status.values:
                if item.key in ('regime', 'run_up'):   # text
                    continue
                assert item.value == '' or math.isfinite(float(item.value)), (status.name, item)


def _set(probe, node, name, value):
    client = probe.node.create_client(SetParameters, f'/{node}/set_parameters')
    kind = ParameterType.PARAMETER_DOUBLE if isinstance(value, float) else \
        ParameterType.PARAMETER_STRING
    parameter = ParameterValue(type=kind)
    if isinstance(value, float):
        parameter.double_value = value
    else:
        parameter.string_value = value
    response = probe.call(client, SetParameters.Request(
        parameters=[Parameter(name=name, value=parameter)]))
    probe.node.destroy_client(client)
    assert response is not None, f'{node} set_parameters did not answer'
    return response.results[0]


def test_a_bad_run_time_parameter_is_refused_and_changes_nothing(processes, probe):
    processes.node('crank_driver', '-p', 'ramp_time_s:=0.2')
    processes.node('kinematics')
    processes.node('monitor')
    accel = probe.record(topics.tray('upper', 'accel'), AccelStamped)
    assert probe.spin_until(lambda: len(accel.raw) > 2000, 20.0)
    for node, name, value, says in (
            ('kinematics', 'geometry.l_oa', 0.5, 'read-only'),
            ('kinematics', 'geometry.branch', 'sideways', 'read-only'),
            ('monitor', 'limits.upper.horizontal_g.warn_max', -1.0, 'read-only'),
            ('crank_driver', 'frequency_hz', 99.0, 'out of range'),
            ('crank_driver', 'ramp_time_s', math.nan, 'ramp_time_s')):
        result = _set(probe, node, name, value)
        assert not result.successful and says in result.reason, (node, name, result.reason)
    # the twin runs on, unchanged: the upper tray still moves as the paper's geometry at 10 Hz
    count = len(accel.raw)
    assert probe.spin_until(lambda: len(accel.raw) > count + 500, 10.0)
    peak = max(abs(m.accel.linear.x) for m in accel.messages()[-500:])
    assert peak == pytest.approx(28.35, rel=0.01)
    assert all(process.poll() is None for process in processes.started.values())


def test_a_paused_crank_goes_stale_and_resumes_without_a_bogus_acceleration(processes, probe):
    processes.node('kinematics')
    processes.node('monitor')
    publisher = probe.node.create_publisher(JointState, topics.CRANK, PUBLISH_QOS)
    accel = probe.record(topics.tray('upper', 'accel'), AccelStamped)
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 1, 20.0)
    omega, rate = 2 * math.pi * 10.0, 1000

    def run(start, seconds, angle0):
        # at the rate of the real thing, so that staleness is judged in the node's time
        for index in range(int(seconds * rate)):
            stamp = start + index / rate
            publisher.publish(_joint_state(stamp, ['crank'], [angle0 + omega * (stamp - start)],
                                           [omega]))
            if index % 20 == 19:
                probe.spin_for(0.02)
        return angle0 + omega * seconds

    def upper_levels():
        return [ord(s.level) for m in diagnostics.messages() for s in m.status
                if s.name == 'monitor: upper tray']

    start = 1000.0
    angle = run(start, 1.5, 0.0)
    assert probe.spin_until(lambda: upper_levels()[-1:] == [0], 5.0), upper_levels()
    # pause: the crank stops publishing (the crank itself keeps turning) until the monitor
    # says stale; 1.5 s of the crank's turning later it resumes. Bounded generously: a loaded
    # host's monitor may still be taking the run's last samples when the publisher stops
    assert probe.spin_until(lambda: upper_levels()[-1:] == [3], 10.0), upper_levels()[-20:]
    resume = start + 1.5 + 1.5
    before = len(accel.raw)
    run(resume, 1.5, angle + omega * 1.5)
    assert probe.spin_until(lambda: upper_levels()[-1:] == [0], 5.0), upper_levels()
    resumed = [m for m in accel.messages()[before:]]
    assert len(resumed) == 1500
    # no acceleration is invented across the gap: every output is the steady-speed model's
    linkage = Linkage(Geometry.paper())
    for message in resumed[:50]:
        stamp = stamp_ns(message) * 1e-9
        expected = linkage.solve_sample(angle + omega * 1.5 + omega * (stamp - resume), omega)
        assert (message.accel.linear.x, message.accel.linear.z) == pytest.approx(
            expected[16:18], abs=1e-6)


@pytest.mark.parametrize('node, body, says', [
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_oa:\n',
     'geometry.l_oa has no value'),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_oa: abc\n',
     "geometry.l_oa must be a number in m, got 'abc'"),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_0a: 0.003\n',
     'unknown parameter geometry.l_0a; did you mean geometry.l_oa?'),
    ('kinematics', '/**:\n  ros__parameters:\n    geometry:\n      l_ab: 0.1\n',
     'the crank loop O-A-B-B1 cannot close'),
    ('kinematics', 'kinematics:\n  ros__parameters:\n    geometry: [1\n', 'not valid YAML'),
    ('monitor', 'monitor:\n  ros__parameters:\n    stale_timeout_s: -1.0\n',
     'stale_timeout_s = -1 is below the minimum of 0.001 s'),
    ('crank_driver', 'crank_driver:\n  ros__parameters:\n    frequency_hz: 80.0\n',
     'frequency_hz = 80 is above the maximum of 50 Hz'),
])
def test_a_bad_params_file_stops_the_node_at_start_up_naming_file_and_key(
        processes, tmp_path, node, body, says):
    path = tmp_path / 'rig.yaml'
    path.write_text(body)
    process = processes.node(node, '--params-file', str(path))
    assert process.wait(timeout=30.0) == 2, processes.output(node)
    output = processes.output(node)
    assert output.startswith(f'{node}: error: {path}: ') and says in output, output
    assert output.count('\n') == 1 and 'Traceback' not in output


def test_a_missing_params_file_stops_the_node(processes, tmp_path):
    process = processes.node('monitor', '--params-file', str(tmp_path / 'nowhere.yaml'))
    assert process.wait(timeout=30.0) == 2
    assert processes.output('monitor') == \
        f'monitor: error: {tmp_path / "nowhere.yaml"}: cannot read parameters file: No such ' \
        'file or directory\n'


def _missing_outputs(bag):
    """Return the crank stamps (int ns, as recorded) and, per output, those it lacks."""
    from shaker_twin.bags.reader import Bag
    with Bag(bag) as recording:
        data = recording.read([topics.CRANK, *topics.OUTPUTS])
    crank = data[topics.CRANK]
    return crank, {topic: np.setdiff1d(crank['stamps'], data[topic]['stamps']).size
                   for topic in topics.OUTPUTS}


@pytest.mark.alone
def test_bringup_records_a_complete_bag_with_both_cores_busy(processes, tmp_path):
    # two processes spinning keep both cores busy while the twin runs and records: the bag
    # must begin with the crank's first sample, keep the 1 ms grid to the end of the run and
    # hold all eleven outputs for every crank sample; or, where the machine cannot keep up,
    # bringup must exit 1 naming exactly what the bag lacks
    import sys
    processes.busy_cores(2)
    bag = tmp_path / 'loaded'
    process = processes.command('bringup', sys.executable, '-m', 'shaker_twin.cli.bringup',
                                '--duration', '10', '--record', str(bag))
    code = process.wait(timeout=120.0)
    output = processes.output('bringup')
    crank, missing = _missing_outputs(bag)
    stamps = crank['stamps']
    if code == 0:
        assert 'all nodes stopped cleanly' in output, output
        assert crank['position'][0] == 0.0 and crank['velocity'][0] == 0.0   # from rest
        assert set(np.diff(stamps).tolist()) == {1_000_000}, 'gaps in the crank grid'
        assert (stamps[-1] - stamps[0]) * 1e-9 >= 9.9
        assert missing == {topic: 0 for topic in missing}, missing
    else:
        import re
        assert code == 1 and 'the bag is incomplete' in output, output
        for topic, count in missing.items():
            reported = sum(int(n) for n in re.findall(
                rf'^\[record\] record: .*/{re.escape(topic)}: no message for (\d+) crank',
                output, flags=re.MULTILINE))
            assert reported == count, (topic, count, output)
