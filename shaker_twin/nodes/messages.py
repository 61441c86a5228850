# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Every conversion between the model's numbers and ROS messages, in one place.

The tray outputs and the crank state go out as serialized CDR from
:mod:`shaker_twin.bags.cdr` (fixed layouts packed with :mod:`struct`, several times cheaper than
filling message objects at the rates a crank stream runs at); :func:`bytes_sender` sends them
as they are. The other messages are built here.
"""

import importlib
import math
import struct
from typing import Callable

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point, TransformStamped
import numpy as np
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState
from visualization_msgs.msg import Marker, MarkerArray

from shaker_twin.bags.cdr import (CRANK_JOINT, crank_state_bytes, deck_quaternion, decode_fixed,
                                  FrameEncoder, is_plain_cdr_le, joint_state_sample)
from shaker_twin.bags.errors import BagError
from shaker_twin.model.mechanism.crank_stream import NON_FINITE

__all__ = ['bytes_sender', 'crank_message', 'crank_sample', 'crank_state', 'crank_state_bytes',
           'deck_quaternion', 'diagnostic_array', 'diagnostic_status', 'FrameEncoder', 'imu_rows',
           'level_byte', 'linkage_markers', 'LinkageMarkers', 'message_class', 'seconds_to_stamp',
           'stamp_to_seconds']
#: Why a crank message could not give a sample (besides the stream's own reasons).
NO_CRANK_JOINT = 'no crank.joint entry'
NO_POSITION = 'no position for the crank'
UNREADABLE = 'not a readable JointState'


def message_class(msgtype: str):
    """Return the Python class of ``msgtype`` (``sensor_msgs/msg/Imu``).

    Raises LookupError naming the type when it is not installed here.
    """
    try:
        package, kind, name = msgtype.split('/')
        return getattr(importlib.import_module(f'{package}.{kind}'), name)
    except (ValueError, ImportError, AttributeError):
        raise LookupError(f'message type {msgtype} is not installed here') from None


def tf_message(frames, stamp: Time):
    """Return a tf2_msgs/TFMessage of static ``frames`` (model.frames.StaticFrame).

    Raises LookupError when tf2_msgs is not installed here (no ROS install): the caller then
    publishes no /tf_static, and the bags the package writes still carry the frames.
    """
    message = message_class('tf2_msgs/msg/TFMessage')()
    for frame in frames:
        transform = TransformStamped()
        transform.header.stamp = stamp
        transform.header.frame_id = frame.parent
        transform.child_frame_id = frame.child
        translation, rotation = transform.transform.translation, transform.transform.rotation
        translation.x, translation.y, translation.z = frame.translation
        rotation.x, rotation.y, rotation.z, rotation.w = frame.rotation
        message.transforms.append(transform)
    return message


def stamp_to_seconds(stamp) -> float:
    """Return a builtin_interfaces/Time as seconds (float)."""
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_to_stamp(seconds: float) -> Time:
    """Return seconds as a builtin_interfaces/Time."""
    whole = math.floor(seconds)
    nanoseconds = int(round((seconds - whole) * 1e9))
    if nanoseconds >= 1_000_000_000:
        whole, nanoseconds = whole + 1, nanoseconds - 1_000_000_000
    return Time(sec=int(whole), nanosec=nanoseconds)


def crank_state(message: JointState,
                joint: str = CRANK_JOINT) -> tuple[float, float | None] | str:
    """Return (position, velocity) of ``joint``, or why the message has none.

    velocity is None where the message has none for the joint (a position-only encoder).
    """
    try:
        index = list(message.name).index(joint)
    except ValueError:
        return NO_CRANK_JOINT
    if index >= len(message.position):
        return NO_POSITION
    angle = message.position[index]
    speed = message.velocity[index] if index < len(message.velocity) else None
    if not (math.isfinite(angle) and (speed is None or math.isfinite(speed))):
        return NON_FINITE
    return angle, speed


def bytes_sender(publisher) -> Callable[[bytes], None]:
    """Return a function that publishes serialized bytes on ``publisher``, as they are.

    It is the publisher handle's ``publish_raw``, the call ``Publisher.publish(bytes)`` makes
    after its own checks; without that Python wrapper a 1 kHz stream of eleven outputs costs
    about a tenth less of the node's time (BENCHMARKS.md, "kinematics-node"). The handle's
    lock, which the wrapper takes, guards against a destroy from another thread; a node's
    streams are published and destroyed on its executor's one thread. Where the handle has no
    ``publish_raw`` (another rclpy), it is ``publisher.publish``.
    """
    return getattr(publisher.handle, 'publish_raw', publisher.publish)


def crank_sample(payload: bytes,
                 joint: str = CRANK_JOINT) -> tuple[int, int, float, float | None] | str:
    """Return (sec, nanosec, position, velocity or None) of ``joint`` in a JointState, or why not.

    The fixed-layout decoder reads it; a payload it does not read (another encapsulation, or
    damaged) goes to rclpy's own decoder, which has the last word. Other joints of the message
    are ignored; a joint without a velocity is a position-only encoder's.
    """
    try:
        stamp_ns, found, angle, speed = joint_state_sample(payload, joint)
    except BagError:
        try:
            message = deserialize_message(payload, JointState)
        except Exception:  # noqa: B902 - rclpy raises several types for bad bytes
            return UNREADABLE
        state = crank_state(message, joint)
        if isinstance(state, str):
            return state
        return (message.header.stamp.sec, message.header.stamp.nanosec, *state)
    if not found:
        return NO_CRANK_JOINT
    if angle is None:
        return NO_POSITION
    if not (math.isfinite(angle) and (speed is None or math.isfinite(speed))):
        return NON_FINITE
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return sec, nanosec, angle, speed


def crank_message(stamp: Time, angle: float, speed: float) -> JointState:
    """Return the contract's crank state message."""
    message = JointState()
    message.header.stamp = stamp
    message.name = [CRANK_JOINT]
    message.position = [angle]
    message.velocity = [speed]
    return message


#: The links drawn: crank OA, rod AB, rocker C-F-K, upper guide LQ (B1-B is virtual and drawn
#: by the rocker).
MARKER_LINKS = (('O', 'A'), ('A', 'B'), ('C', 'F'), ('F', 'K'), ('L', 'Q'))


class LinkageMarkers:
    """``linkage/markers``, built once and then moved.

    :meth:`message` sets only the stamps and the moving points of the array built first: a
    third of the cost of building it afresh (measured: 300 us a build). :meth:`encoded` goes
    further, for the node's timer: the array is serialized once, with a marker value in each
    moving field, and each update packs the stamps and the points into those bytes where the
    values were found, with no message and no serialization (0.21 ms a serialization, at the
    marker rate: most of the markers' cost to the kinematics node).
    """

    #: The stamp written into the template: found again, 8 bytes, in every marker's header.
    _TEMPLATE_STAMP = (0x5A17E2D3, 987_654_321)

    def __init__(self, pivots: dict[str, tuple[float, float]], frame_id: str,
                 deck_angles: dict[str, float], tray_hinges: dict[str, str]):
        self._pivots, self._frame_id = pivots, frame_id
        self._deck_angles, self._tray_hinges = deck_angles, tray_hinges
        self._array: MarkerArray | None = None
        self._joint_names: list[str] = []
        self._template: bytearray | None = None
        #: set once the template cannot be made: every update then serializes the array whole
        self._no_template = False
        self._stamp_offsets: tuple[int, ...] = ()
        self._point_offsets: dict[str, tuple[tuple[int, ...], tuple[int, ...]]] = {}

    def message(self, hinges: dict[str, tuple[float, float]], stamp: Time) -> MarkerArray:
        """Return the markers of the mechanism with ``hinges`` (A, B, C, K, Q) at ``stamp``."""
        if self._array is None:
            self._array = linkage_markers(hinges, self._pivots, stamp, self._frame_id,
                                          self._deck_angles, self._tray_hinges)
            self._joint_names = [*hinges, *self._pivots]
            return self._array
        links, joints, *decks = self._array.markers
        for marker in self._array.markers:
            marker.header.stamp = stamp

        def move(point, name):
            if name in hinges:
                point.x, point.z = float(hinges[name][0]), float(hinges[name][1])
        for index, (start, end) in enumerate(MARKER_LINKS):
            move(links.points[2 * index], start)
            move(links.points[2 * index + 1], end)
        for point, name in zip(joints.points, self._joint_names):
            move(point, name)
        for deck, hinge in zip(decks, self._tray_hinges.values()):
            move(deck.pose.position, hinge)
        return self._array

    def encoded(self, hinges: dict[str, tuple[float, float]], sec: int, nanosec: int) -> bytes:
        """Return :meth:`message`'s array serialized (CDR), for ``publish_raw``."""
        if self._template is None and not self._no_template:
            try:
                self._template = self._build_template(list(hinges))
            except ValueError:
                self._no_template = True    # tried once: it would fail the same way again
        if self._template is None:
            # no template to patch (another rclpy's layout): the array, serialized whole
            return serialize_message(self.message(
                hinges, Time(sec=int(sec), nanosec=int(nanosec))))
        buffer = self._template
        for offset in self._stamp_offsets:
            _STAMP.pack_into(buffer, offset, sec, nanosec)
        for name, (x_offsets, z_offsets) in self._point_offsets.items():
            x, z = hinges[name]
            for offset in x_offsets:
                _DOUBLE.pack_into(buffer, offset, x)
            for offset in z_offsets:
                _DOUBLE.pack_into(buffer, offset, z)
        return bytes(buffer)

    def _build_template(self, names: list[str]) -> bytearray:
        # each moving coordinate a value no real one takes (and no other field holds), found
        # again in the bytes; the order of the fields is rclpy's, whatever it is
        marks = {name: (-1.0e6 - 2 * index - 0.123456789, -1.0e6 - 2 * index - 1.123456789)
                 for index, name in enumerate(names)}
        sec, nanosec = self._TEMPLATE_STAMP
        array = linkage_markers(marks, self._pivots, Time(sec=sec, nanosec=nanosec),
                                self._frame_id, self._deck_angles, self._tray_hinges)
        template = bytearray(serialize_message(array))
        if template[:2] != b'\x00\x01':
            raise ValueError('rclpy serialized the markers big-endian: no template')

        def found(pattern: bytes) -> tuple[int, ...]:
            offsets, start = [], template.find(pattern)
            while start >= 0:
                offsets.append(start)
                start = template.find(pattern, start + 1)
            return tuple(offsets)
        self._stamp_offsets = found(_STAMP.pack(sec, nanosec))
        self._point_offsets = {name: (found(_DOUBLE.pack(x)), found(_DOUBLE.pack(z)))
                               for name, (x, z) in marks.items()}
        if (len(self._stamp_offsets) != len(array.markers)
                or not all(x and z for x, z in self._point_offsets.values())):
            raise ValueError("the markers' stamps or points were not found in their bytes")
        return template


_STAMP = struct.Struct('<iI')
_DOUBLE = struct.Struct('<d')


def linkage_markers(hinges: dict[str, tuple[float, float]],
                    pivots: dict[str, tuple[float, float]], stamp: Time, frame_id: str,
                    deck_angles: dict[str, float], tray_hinges: dict[str, str]) -> MarkerArray:
    """Return the mechanism as markers: links (lines), hinges and pivots (spheres), trays.

    ``hinges`` maps A, B, C, K, Q to (x, z) [m]; ``pivots`` maps O, F, L, B1 to (x, z).
    """
    def point(xz):
        return Point(x=float(xz[0]), y=0.0, z=float(xz[1]))

    def marker(marker_id, kind, namespace):
        item = Marker()
        item.header.stamp = stamp
        item.header.frame_id = frame_id
        item.ns = namespace
        item.id = marker_id
        item.type = kind
        item.action = Marker.ADD
        item.pose.orientation.w = 1.0
        item.lifetime = Duration(sec=1)
        return item

    links = marker(0, Marker.LINE_LIST, 'links')
    links.scale.x = 0.003
    links.color.r, links.color.g, links.color.b, links.color.a = 0.2, 0.4, 0.9, 1.0
    for start, end in MARKER_LINKS:
        ends = [pivots.get(name, hinges.get(name)) for name in (start, end)]
        links.points += [point(ends[0]), point(ends[1])]
    joints = marker(1, Marker.SPHERE_LIST, 'hinges')
    joints.scale.x = joints.scale.y = joints.scale.z = 0.008
    joints.color.r, joints.color.g, joints.color.b, joints.color.a = 0.9, 0.5, 0.1, 1.0
    joints.points = [point(xz) for xz in (*hinges.values(), *pivots.values())]
    items = [links, joints]
    for index, (tray, hinge) in enumerate(tray_hinges.items()):
        deck = marker(2 + index, Marker.CUBE, 'trays')
        deck.pose.position = point(hinges[hinge])
        qx, qy, qz, qw = deck_quaternion(deck_angles.get(tray, 0.0))
        deck.pose.orientation.x, deck.pose.orientation.y = qx, qy
        deck.pose.orientation.z, deck.pose.orientation.w = qz, qw
        deck.scale.x, deck.scale.y, deck.scale.z = 0.3, 0.1, 0.004
        deck.color.r, deck.color.g, deck.color.b, deck.color.a = 0.5, 0.5, 0.5, 0.6
        items.append(deck)
    return MarkerArray(markers=items)


_LEVEL_BYTES = {0: DiagnosticStatus.OK, 1: DiagnosticStatus.WARN, 2: DiagnosticStatus.ERROR,
                3: DiagnosticStatus.STALE}


def level_byte(level: int) -> bytes:
    """Return the rclpy DiagnosticStatus level (a bytes constant) for a model level (int)."""
    return _LEVEL_BYTES[level]


def level_number(level: bytes | int) -> int:
    """Return a received DiagnosticStatus level as the model's int (rclpy gives a byte)."""
    return ord(level) if isinstance(level, bytes) else int(level)


def diagnostic_status(name: str, hardware_id: str, level: int, message: str,
                      values: dict[str, object]) -> DiagnosticStatus:
    """Return one DiagnosticStatus with its values as string KeyValues."""
    status = DiagnosticStatus()
    status.level = level_byte(level)
    status.name = name
    status.hardware_id = hardware_id
    status.message = message
    status.values = [KeyValue(key=key, value=_format(value)) for key, value in values.items()]
    return status


def _format(value: object) -> str:
    # an unknown or non-finite value is an empty string: a status never carries NaN or inf
    if isinstance(value, float):
        return f'{value:.4f}' if math.isfinite(value) else ''
    return '' if value is None else str(value)


def diagnostic_array(stamp: Time, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """Return a DiagnosticArray of ``statuses`` stamped ``stamp``."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = statuses
    return array


#: The shortest Imu payload the batch decoder takes (an empty frame_id); shorter: one by one.
IMU_MINIMUM_BYTES = 4 + 8 + 8 + 37 * 8
IMU = 'sensor_msgs/msg/Imu'


def imu_rows(frame_id: str, payloads: list[bytes]):
    """Return a batch of Imu payloads as arrays, in their order, and how many were unreadable.

    (stamps [ns], named ``frame_id``, orientation (N, 4), orientation unknown, specific force
    (N, 3), unreadable count). The fixed-layout decoder reads the batch at once; a payload
    it does not read (another encapsulation, a short one) goes through rclpy's decoder.
    """
    frame = frame_id.encode('utf-8') + b'\x00'
    head = struct.pack('<I', len(frame)) + frame
    fast = [index for index, payload in enumerate(payloads)
            if is_plain_cdr_le(payload) and len(payload) >= IMU_MINIMUM_BYTES]
    try:
        arrays = decode_fixed(IMU, [payloads[index] for index in fast]) if fast else None
    except BagError:
        fast, arrays = [], None      # one of them is shorter than its layout: one by one
    count = len(payloads)
    stamps = np.zeros(count, np.int64)
    orientation, force = np.zeros((count, 4)), np.zeros((count, 3))
    unknown, named, readable = (np.zeros(count, bool) for _ in range(3))
    if arrays is not None:
        stamps[fast] = arrays['stamps']
        orientation[fast] = arrays['orientation']
        unknown[fast] = arrays['orientation_covariance'][:, 0] == -1.0
        force[fast] = arrays['linear_acceleration']
        named[fast] = [payloads[index][12:16 + len(frame)] == head for index in fast]
        readable[fast] = True
    for index in sorted(set(range(count)) - set(fast)):
        try:
            message = deserialize_message(payloads[index], Imu)
        except Exception:  # noqa: B902 - rclpy raises several types for bad bytes
            continue
        o, a = message.orientation, message.linear_acceleration
        stamps[index] = message.header.stamp.sec * 1_000_000_000 + \
            message.header.stamp.nanosec
        orientation[index], force[index] = (o.x, o.y, o.z, o.w), (a.x, a.y, a.z)
        unknown[index] = message.orientation_covariance[0] == -1.0
        named[index], readable[index] = message.header.frame_id == frame_id, True
    return (stamps[readable], named[readable], orientation[readable], unknown[readable],
            force[readable], count - int(np.count_nonzero(readable)))
