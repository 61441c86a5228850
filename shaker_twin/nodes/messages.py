# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Every conversion between the model's numbers and ROS messages, in one place.

The tray outputs go out as serialized CDR built here with :mod:`struct`: their layouts are
fixed (a header, then doubles), the bytes equal what rclpy's serializer makes for the same
message (tested), and packing them is several times cheaper than filling message objects at
the rates a crank stream runs at. ``publisher.publish(bytes)`` sends them as they are.
"""

import math
import struct

from builtin_interfaces.msg import Duration, Time
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Point
from sensor_msgs.msg import JointState
from visualization_msgs.msg import Marker, MarkerArray

from shaker_twin.model.crank_stream import NON_FINITE

CRANK_JOINT = 'crank'
#: Why a crank message could not give a sample (besides the stream's own reasons).
NO_CRANK_JOINT = 'no "crank" joint'
NO_POSITION = 'no position for the crank'
NO_VELOCITY = 'no velocity for the crank'
_CDR_LE = b'\x00\x01\x00\x00'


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


def crank_state(message: JointState) -> tuple[float, float] | str:
    """Return (angle, speed) of the ``crank`` joint, or why the message has none."""
    try:
        index = list(message.name).index(CRANK_JOINT)
    except ValueError:
        return NO_CRANK_JOINT
    if index >= len(message.position):
        return NO_POSITION
    if index >= len(message.velocity):
        return NO_VELOCITY
    angle, speed = message.position[index], message.velocity[index]
    if not (math.isfinite(angle) and math.isfinite(speed)):
        return NON_FINITE
    return angle, speed


def crank_message(stamp: Time, angle: float, speed: float) -> JointState:
    """Return the contract's crank state message."""
    message = JointState()
    message.header.stamp = stamp
    message.name = [CRANK_JOINT]
    message.position = [angle]
    message.velocity = [speed]
    return message


# JointState with an empty frame_id, name ["crank"], one position, one velocity, no effort:
# stamp, frame_id (length 1: the NUL, padded), the name sequence (padded to 8 for the
# doubles), position, velocity, effort (count 0).
_CRANK_STATE = struct.Struct('<4siI I1s3x I I6s2x I4xd I4xd I')


def crank_state_bytes(sec: int, nanosec: int, angle: float, speed: float) -> bytes:
    """Return the serialized crank state message (what :func:`crank_message` serializes to)."""
    return _CRANK_STATE.pack(_CDR_LE, sec, nanosec, 1, b'\x00', 1, 6, b'crank\x00', 1, angle,
                             1, speed, 0)


def deck_quaternion(deck_angle: float) -> tuple[float, float, float, float]:
    """Return (x, y, z, w) of a deck rising by ``deck_angle`` along +x in machine_frame.

    Rotating +x towards +z is a rotation about -y (right hand, z up).
    """
    return 0.0, -math.sin(deck_angle / 2.0), 0.0, math.cos(deck_angle / 2.0)


class TrayMessageEncoder:
    """Serialized PoseStamped, TwistStamped and AccelStamped of one tray, for one frame.

    The planar model's (x, z) go to the message's x and z; y and the angular parts are 0
    (the trays translate), and the pose's orientation is the deck's constant attitude.
    """

    def __init__(self, frame_id: str, deck_angle: float = 0.0):
        frame = frame_id.encode('utf-8') + b'\x00'
        string = struct.pack('<I', len(frame)) + frame
        # the doubles are 8-aligned from the start of the payload (after the 4-byte
        # encapsulation header): stamp (8 bytes) + string, padded
        padding = b'\x00' * ((-(8 + len(string))) % 8)
        self._prefix = string + padding
        self._pose = struct.Struct(f'<4siI{len(self._prefix)}s7d')
        self._vector = struct.Struct(f'<4siI{len(self._prefix)}s6d')
        self._orientation = deck_quaternion(deck_angle)

    def pose(self, sec: int, nanosec: int, x: float, z: float) -> bytes:
        """Return a serialized PoseStamped of the hinge at (x, 0, z)."""
        qx, qy, qz, qw = self._orientation
        return self._pose.pack(_CDR_LE, sec, nanosec, self._prefix, x, 0.0, z, qx, qy, qz, qw)

    def twist(self, sec: int, nanosec: int, vx: float, vz: float) -> bytes:
        """Return a serialized TwistStamped with linear velocity (vx, 0, vz)."""
        return self._vector.pack(_CDR_LE, sec, nanosec, self._prefix, vx, 0.0, vz, 0.0, 0.0,
                                 0.0)

    def accel(self, sec: int, nanosec: int, ax: float, az: float) -> bytes:
        """Return a serialized AccelStamped with linear acceleration (ax, 0, az)."""
        return self._vector.pack(_CDR_LE, sec, nanosec, self._prefix, ax, 0.0, az, 0.0, 0.0,
                                 0.0)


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
    # crank OA, rod AB, rocker C-F-K, upper guide LQ; B1-B is virtual and drawn by the rocker
    for start, end in (('O', 'A'), ('A', 'B'), ('C', 'F'), ('F', 'K'), ('L', 'Q')):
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
    if isinstance(value, float):
        return f'{value:.4f}' if math.isfinite(value) else str(value)
    return '' if value is None else str(value)


def diagnostic_array(stamp: Time, statuses: list[DiagnosticStatus]) -> DiagnosticArray:
    """Return a DiagnosticArray of ``statuses`` stamped ``stamp``."""
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = statuses
    return array
