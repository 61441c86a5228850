# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A real encoder drives the kinematics node: position only, wrapped, quantised, jittered."""

import math

from geometry_msgs.msg import AccelStamped
from graph import stamp_ns
import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from shaker_twin import topics
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.rig.simulation import encoder_positions
from shaker_twin.nodes.messages import seconds_to_stamp

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]

OMEGA = 2 * math.pi * 10.0
RATE = 1000.0
#: README, "Running beside a rig": 4096 counts at 1 kHz with 20 us stamp jitter, upper tray
TOLERANCE_MPS2 = 0.2
QOS = QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE)


def _joint_states(times, stamps, readings):
    """JointStates as joint_state_broadcaster publishes them: several joints, no velocity."""
    for stamp, reading in zip(stamps, readings):
        message = JointState()
        message.header.stamp = seconds_to_stamp(stamp)
        message.name = ['conveyor_door', 'encoder']
        message.position = [0.25, float(reading)]
        yield message


def _publish(probe, publisher, messages, accel, expected):
    """Publish in bursts until ``expected`` outputs (the node takes its input best effort,
    and matching is per side: the first burst can reach it before it matched the probe)."""
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0
                            and accel.subscription.get_publisher_count() > 0, 20.0)
    probe.spin_for(0.5)
    messages = list(messages)
    for start in range(0, len(messages), 100):
        for message in messages[start:start + 100]:
            publisher.publish(message)
        probe.spin_for(0.03)
    assert probe.spin_until(lambda: len(accel.raw) >= expected, 15.0), len(accel.raw)


def test_a_position_only_quantised_jittered_encoder_drives_the_trays(processes, probe):
    processes.node('kinematics', '-r', '__ns:=/rig', '-p', 'crank.joint:=encoder',
                   '-p', 'marker_rate_hz:=0.0', name='kinematics_rig')
    publisher = probe.node.create_publisher(JointState, f'/rig/{topics.CRANK}', QOS)
    accel = probe.record(f'/rig/{topics.tray("upper", "accel")}', AccelStamped)
    rng = np.random.default_rng(7)
    times = 100.0 + np.arange(2000) / RATE
    stamps = times + rng.normal(0.0, 20e-6, len(times))
    stamps = np.maximum.accumulate(stamps) + np.arange(len(times)) * 1e-9
    _publish(probe, publisher, _joint_states(times, stamps, encoder_positions(
        OMEGA * times, 4096)), accel, 1800)
    # each output at its stamp's sample, against the exact model at the sample's true angle
    true_time = dict(zip(np.round(stamps * 1e9).astype(np.int64).tolist(), times.tolist()))
    linkage = Linkage(Geometry.paper())
    errors = []
    for message in accel.messages():
        at = true_time.get(stamp_ns(message))
        if at is None:
            at = true_time[min(true_time, key=lambda s: abs(s - stamp_ns(message)))]
        if at < times[0] + 0.1:
            continue      # the estimate's first window
        exact = linkage.solve(OMEGA * at, OMEGA).tray('upper').acceleration[0]
        got = (message.accel.linear.x, message.accel.linear.z)
        errors.append(math.hypot(got[0] - exact[0], got[1] - exact[1]))
        assert math.isfinite(got[0]) and math.isfinite(got[1])
    assert len(errors) > 1700
    assert max(errors) < TOLERANCE_MPS2, max(errors)


def test_an_offset_and_reversed_encoder_gives_the_same_trays(processes, probe):
    processes.node('kinematics', '-r', '__ns:=/aligned', '-p', 'marker_rate_hz:=0.0',
                   name='kinematics_aligned')
    processes.node('kinematics', '-r', '__ns:=/turned', '-p', 'crank.direction:=-1',
                   '-p', 'crank.angle_offset:=0.3', '-p', 'marker_rate_hz:=0.0',
                   name='kinematics_turned')
    times = 50.0 + np.arange(600) / RATE
    phi = OMEGA * times + 0.2 * np.sin(3.0 * times)      # a crank speeding and slowing
    results = {}
    for name, direction, offset in (('aligned', 1, 0.0), ('turned', -1, 0.3)):
        publisher = probe.node.create_publisher(JointState, f'/{name}/{topics.CRANK}', QOS)
        accel = probe.record(f'/{name}/{topics.tray("upper", "accel")}', AccelStamped)
        messages = []
        for stamp, reading in zip(times, encoder_positions(phi, 0, direction, offset)):
            message = JointState()
            message.header.stamp = seconds_to_stamp(stamp)
            message.name, message.position = ['crank'], [float(reading)]
            messages.append(message)
        _publish(probe, publisher, messages, accel, 560)
        results[name] = {stamp_ns(m): (m.accel.linear.x, m.accel.linear.z)
                         for m in accel.messages()}
    common = sorted(set(results['aligned']) & set(results['turned']))
    assert len(common) > 500
    difference = max(math.hypot(results['aligned'][s][0] - results['turned'][s][0],
                                results['aligned'][s][1] - results['turned'][s][1])
                     for s in common)
    # the same phi to rounding (the offset and the sign are exact in the reading's units)
    assert difference < 1e-6, difference
