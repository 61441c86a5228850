# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Message conversions: the hand-packed CDR equals rclpy's and decodes strictly with rosbags."""

import math

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.typesys import get_typestore, Stores
from sensor_msgs.msg import JointState

from shaker_twin.bags.cdr import decode_fixed
from shaker_twin.model.mechanism.geometry import TRAY_HINGES
from shaker_twin.nodes.messages import (bytes_sender, crank_message, crank_state,
                                        crank_state_bytes, deck_quaternion, diagnostic_status,
                                        FrameEncoder, level_byte, NO_CRANK_JOINT, NO_POSITION,
                                        seconds_to_stamp)

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
FINITE = st.floats(-1e6, 1e6, allow_nan=False)
STAMPS = st.tuples(st.integers(0, 2 ** 31 - 1), st.integers(0, 999_999_999))


def _reference(kind, sec, nanosec, frame_id, values, orientation=(0.0, 0.0, 0.0, 1.0)):
    message = kind()
    message.header.stamp = Time(sec=sec, nanosec=nanosec)
    message.header.frame_id = frame_id
    if kind is PoseStamped:
        p, q = message.pose.position, message.pose.orientation
        p.x, p.z = values
        q.x, q.y, q.z, q.w = orientation
    else:
        vector = message.twist.linear if kind is TwistStamped else message.accel.linear
        vector.x, vector.z = values
    return message


@settings(max_examples=200, deadline=None)
@given(stamp=STAMPS, values=st.tuples(FINITE, FINITE),
       frame_id=st.text(st.characters(codec='ascii', exclude_characters='\x00'), max_size=40),
       deck=st.floats(-0.5, 0.5))
def test_tray_encoder_equals_rclpy_and_decodes_strictly(stamp, values, frame_id, deck):
    encoder = FrameEncoder(frame_id, deck)
    for kind, encode, msgtype in ((PoseStamped, encoder.pose, 'geometry_msgs/msg/PoseStamped'),
                                  (TwistStamped, encoder.twist,
                                   'geometry_msgs/msg/TwistStamped'),
                                  (AccelStamped, encoder.accel,
                                   'geometry_msgs/msg/AccelStamped')):
        data = encode(*stamp, *values)
        reference = _reference(kind, *stamp, frame_id, values, deck_quaternion(deck))
        assert deserialize_message(data, kind) == reference
        # rclpy leaves its padding bytes uninitialised; rosbags writes them as zeros, like us
        decoded = TYPESTORE.deserialize_cdr(data, msgtype)
        assert TYPESTORE.serialize_cdr(decoded, msgtype) == data
        assert len(serialize_message(reference)) in (len(data), len(data) + 4)
        assert decoded.header.frame_id == frame_id and decoded.header.stamp.sec == stamp[0]


@settings(max_examples=100, deadline=None)
@given(stamp=STAMPS, values=st.tuples(FINITE, FINITE, FINITE),
       frame_id=st.text(st.characters(codec='ascii', exclude_characters='\x00'), max_size=40))
def test_wrench_encoder_equals_rclpy_and_decodes(stamp, values, frame_id):
    force_x, force_z, moment = values
    data = FrameEncoder(frame_id).wrench(*stamp, force_x, force_z, moment)
    reference = WrenchStamped()
    reference.header.stamp = Time(sec=stamp[0], nanosec=stamp[1])
    reference.header.frame_id = frame_id
    reference.wrench.force.x, reference.wrench.force.z = force_x, force_z
    # a planar moment from x towards z is a rotation about -y
    reference.wrench.torque.y = -moment
    assert deserialize_message(data, WrenchStamped) == reference
    msgtype = 'geometry_msgs/msg/WrenchStamped'
    assert TYPESTORE.serialize_cdr(TYPESTORE.deserialize_cdr(data, msgtype), msgtype) == data
    decoded = decode_fixed(msgtype, [data])
    assert decoded['force'][0].tolist() == [force_x, 0.0, force_z]
    assert decoded['torque'][0].tolist() == [0.0, -moment, 0.0]


@settings(max_examples=100, deadline=None)
@given(stamp=STAMPS, angle=FINITE, speed=FINITE)
def test_crank_bytes_are_the_crank_message(stamp, angle, speed):
    data = crank_state_bytes(*stamp, angle, speed)
    expected = crank_message(Time(sec=stamp[0], nanosec=stamp[1]), angle, speed)
    assert deserialize_message(data, JointState) == expected
    decoded = TYPESTORE.deserialize_cdr(data, 'sensor_msgs/msg/JointState')
    assert TYPESTORE.serialize_cdr(decoded, 'sensor_msgs/msg/JointState') == data
    assert decoded.name == ['crank'] and decoded.position.tolist() == [angle]


def _joint_state(names, positions, velocities):
    message = JointState()
    message.name, message.position, message.velocity = names, positions, velocities
    return message


@pytest.mark.parametrize('message, expected', [
    (_joint_state(['crank'], [1.0], [2.0]), (1.0, 2.0)),
    (_joint_state(['wheel', 'crank'], [0.0, 1.5], [0.0, 3.0]), (1.5, 3.0)),
    (_joint_state([], [], []), NO_CRANK_JOINT),
    (_joint_state(['wheel'], [1.0], [1.0]), NO_CRANK_JOINT),
    (_joint_state(['crank'], [], [1.0]), NO_POSITION),
    (_joint_state(['crank'], [1.0], []), (1.0, None)),     # a position-only encoder
    (_joint_state(['crank'], [math.nan], [1.0]), 'non-finite angle or speed'),
])
def test_crank_state_finds_the_crank_or_says_why_not(message, expected):
    assert crank_state(message) == expected


def test_deck_quaternion_turns_x_towards_z():
    x, y, z, w = deck_quaternion(0.3)
    # rotate the unit x by the quaternion: expect (cos 0.3, 0, sin 0.3)
    vector = np.array([1.0, 0.0, 0.0])
    q = np.array([x, y, z])
    rotated = vector + 2 * w * np.cross(q, vector) + 2 * np.cross(q, np.cross(q, vector))
    np.testing.assert_allclose(rotated, [math.cos(0.3), 0.0, math.sin(0.3)], atol=1e-15)


@pytest.mark.parametrize('seconds', [0.0, 1.5, 1797053447.999999999, 12.0000000004])
def test_seconds_to_stamp(seconds):
    stamp = seconds_to_stamp(seconds)
    assert 0 <= stamp.nanosec < 1_000_000_000
    assert stamp.sec + stamp.nanosec * 1e-9 == pytest.approx(seconds, abs=1e-6)


def test_diagnostic_levels_are_rclpys_bytes_and_values_strings():
    assert [level_byte(level) for level in range(4)] == [
        DiagnosticStatus.OK, DiagnosticStatus.WARN, DiagnosticStatus.ERROR,
        DiagnosticStatus.STALE]
    status = diagnostic_status('monitor: upper tray', 'shaker_twin/upper_tray', 1, 'why',
                               {'peak': 2.891234, 'samples': 10, 'missing': None})
    values = [(v.key, v.value) for v in status.values]
    assert values == [('peak', '2.8912'), ('samples', '10'), ('missing', '')]
    assert status.hardware_id


def test_message_class_finds_installed_types_and_names_missing_ones():
    from shaker_twin.nodes.messages import message_class
    assert message_class('sensor_msgs/msg/JointState') is JointState
    with pytest.raises(LookupError, match='message type nope_msgs/msg/Thing is not installed'):
        message_class('nope_msgs/msg/Thing')


def _hinges(linkage, angle):
    motion = linkage.solve(angle, 0.0)
    return {name: tuple(motion.hinge(name).position[0]) for name in 'ABCKQ'}


def _markers():
    from shaker_twin.parameters.machine import linkage_from_params_file
    from shaker_twin.nodes.messages import LinkageMarkers
    linkage = linkage_from_params_file(None)
    g = linkage.geometry
    pivots = {'O': (0.0, 0.0), 'F': (g.x_f, g.y_f), 'L': (g.x_l, g.y_l)}
    decks = {'lower': 0.1, 'intermediate': 0.0, 'upper': -0.1}
    return linkage, pivots, decks, LinkageMarkers(pivots, 'machine_frame', decks, TRAY_HINGES)


def test_moved_markers_equal_markers_built_afresh():
    from shaker_twin.nodes.messages import linkage_markers
    linkage, pivots, decks, markers = _markers()
    markers.message(_hinges(linkage, 0.0), Time(sec=1))
    moved = markers.message(_hinges(linkage, 2.0), Time(sec=2, nanosec=5))
    fresh = linkage_markers(_hinges(linkage, 2.0), pivots, Time(sec=2, nanosec=5),
                            'machine_frame', decks, TRAY_HINGES)
    # field by field: serialized bytes differ in the alignment padding, which rclpy leaves
    # uninitialised
    assert moved == fresh


def test_encoded_markers_are_the_moved_markers_serialized():
    from shaker_twin.nodes.messages import linkage_markers
    from visualization_msgs.msg import MarkerArray
    linkage, pivots, decks, markers = _markers()
    for angle, (sec, nanosec) in ((0.0, (1, 0)), (2.0, (2, 5)), (4.5, (1_800_000_000, 999))):
        hinges = _hinges(linkage, angle)
        encoded = markers.encoded(hinges, sec, nanosec)
        fresh = linkage_markers(hinges, pivots, Time(sec=sec, nanosec=nanosec),
                                'machine_frame', decks, TRAY_HINGES)
        # against the fresh array through the wire (its float32 colours rounded)
        expected = serialize_message(fresh)
        assert deserialize_message(encoded, MarkerArray) == deserialize_message(
            expected, MarkerArray)
        assert len(encoded) == len(expected)


def test_markers_without_a_template_are_serialized_whole_and_the_template_tried_once(
        monkeypatch):
    from visualization_msgs.msg import MarkerArray
    linkage, pivots, decks, markers = _markers()
    tries = []

    def no_template(names):
        tries.append(names)
        raise ValueError('rclpy serialized the markers big-endian: no template')
    monkeypatch.setattr(markers, '_build_template', no_template)
    for angle, (sec, nanosec) in ((0.0, (1, 0)), (2.0, (2, 5))):
        hinges = _hinges(linkage, angle)
        encoded = markers.encoded(hinges, sec, nanosec)
        expected = markers.message(hinges, Time(sec=sec, nanosec=nanosec))
        assert deserialize_message(encoded, MarkerArray) == deserialize_message(
            serialize_message(expected), MarkerArray)
    assert len(tries) == 1


@given(STAMPS, FINITE, FINITE)
@settings(max_examples=50, deadline=None)
def test_joint_state_sample_reads_the_crank_layout_and_any_joint_state(stamp, angle, speed):
    from shaker_twin.bags.cdr import joint_state_sample
    sec, nanosec = stamp
    expected = (sec * 1_000_000_000 + nanosec, True, angle, speed)
    assert joint_state_sample(crank_state_bytes(sec, nanosec, angle, speed), 'crank') == expected
    message = JointState(name=['wheel', 'crank'], position=[0.0, angle], velocity=[1.0])
    message.header.stamp = Time(sec=sec, nanosec=nanosec)
    message.header.frame_id = 'encoder'
    assert joint_state_sample(serialize_message(message), 'crank') == (
        expected[0], True, angle, None)
    assert joint_state_sample(serialize_message(message), 'other')[1] is False


def _big_endian(msgtype, message):
    return bytes(TYPESTORE.serialize_cdr(message, msgtype, little_endian=False))


def test_big_endian_payloads_are_refused_by_the_layouts_and_read_by_the_fallback():
    from shaker_twin.bags.cdr import decode_fixed, decode_joint_states, fixed_sample
    from shaker_twin.bags.errors import BagError
    accel_type = 'geometry_msgs/msg/AccelStamped'
    classes = TYPESTORE.types
    header = classes['std_msgs/msg/Header'](
        stamp=classes['builtin_interfaces/msg/Time'](sec=7, nanosec=9), frame_id='machine_frame')
    vector = classes['geometry_msgs/msg/Vector3']
    accel = classes[accel_type](header=header, accel=classes['geometry_msgs/msg/Accel'](
        linear=vector(x=1.5, y=0.0, z=-2.5), angular=vector(x=0.0, y=0.0, z=0.0)))
    payload = _big_endian(accel_type, accel)
    assert payload[:2] == b'\x00\x00'
    with pytest.raises(BagError, match='big-endian CDR'):
        fixed_sample(accel_type, payload)
    with pytest.raises(BagError, match='big-endian CDR'):
        decode_fixed(accel_type, [payload])

    def fallback(msgtype, data):
        message = TYPESTORE.deserialize_cdr(data, msgtype)
        linear = message.accel.linear
        return (message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec,
                (linear.x, linear.y, linear.z, 0.0, 0.0, 0.0))
    little = FrameEncoder('machine_frame').accel(7, 9, 1.5, -2.5)
    decoded = decode_fixed(accel_type, [little, payload, little], fallback)
    assert decoded['stamps'].tolist() == [7_000_000_009] * 3
    assert decoded['linear'][:, [0, 2]].tolist() == [[1.5, -2.5]] * 3
    joint = classes['sensor_msgs/msg/JointState'](
        header=header, name=['crank'], position=np.array([1.0]), velocity=np.array([2.0]),
        effort=np.array([], dtype=np.float64))
    big_joint = _big_endian('sensor_msgs/msg/JointState', joint)
    with pytest.raises(BagError, match='big-endian CDR'):
        decode_joint_states([big_joint], 'crank')


def test_bytes_are_sent_by_the_handle_and_by_publish_where_it_has_no_raw_call():
    sent = []

    class Handle:
        def publish_raw(self, data):
            sent.append(('handle', data))

    class Publisher:
        handle = Handle()

        def publish(self, data):
            sent.append(('publish', data))

    bytes_sender(Publisher())(b'one')
    Publisher.handle = object()   # an rclpy whose handle lacks publish_raw
    bytes_sender(Publisher())(b'two')
    assert sent == [('handle', b'one'), ('publish', b'two')]
