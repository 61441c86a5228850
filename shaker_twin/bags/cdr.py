# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The twin's fixed CDR layouts: fast encoding, and bulk decoding into numpy arrays.

Encoding serves the nodes and the rig simulator, decoding the offline tools; no rclpy.

Encoding packs with :mod:`struct`; the bytes equal rosbags' serialization and decode with rclpy
(tested), and packing them is several times cheaper than filling message objects.

Decoding:
PoseStamped, TwistStamped, AccelStamped and Imu are a header followed by doubles; their only
variable part is the ``frame_id``. Payloads are grouped by frame_id length and read as strided
numpy views, one pass per group instead of one Python object per message. Bytes after the last
field (the 4 that rclpy's ``serialize_message`` can append) are ignored, so padded payloads from
other recorders decode too. JointState (variable-length names) is parsed per message with
:mod:`struct`, which is still cheap for the one crank joint.

Every decoder returns ``stamps`` (int64 nanoseconds) and named float64 arrays; a payload too
short for its type raises :class:`~shaker_twin.bags.errors.BagError`.

The fixed layouts are little-endian plain CDR (encapsulation ``00 01``, what every ROS 2
middleware on a little-endian machine writes). A payload with another encapsulation header
(big-endian CDR ``00 00``, parameter lists, XCDR2) is not read by these layouts: the decoders
hand it to the ``fallback`` their caller gives (the bag reader passes rosbags' own decoder, the
kinematics node rclpy's), or refuse it with a :class:`BagError` that names the header, so a
result is right or refused, never silently wrong.
"""

import math
import struct
from typing import Callable, Sequence

import numpy as np

from shaker_twin.bags.errors import BagError
from shaker_twin.model.mechanism.frames import deck_quaternion

_U32 = struct.Struct('<I')
_CDR_LE = b'\x00\x01\x00\x00'
#: The representation identifier of little-endian plain CDR (the first two payload bytes).
PLAIN_CDR_LE = b'\x00\x01'
CRANK_JOINT = 'crank'

#: A decoder for what the fast layouts do not read: (msgtype, payload) -> (stamp [ns], values),
#: values as the layout's doubles (fixed types) or (position, velocity) (JointState).
Fallback = Callable[[str, bytes], tuple[int, Sequence[float]]]


def is_plain_cdr_le(payload: bytes) -> bool:
    """Tell whether ``payload`` starts with the little-endian plain CDR encapsulation header."""
    return payload[:2] == PLAIN_CDR_LE


def encapsulation_error(msgtype: str, payload: bytes) -> BagError:
    """Return the error for a payload whose encapsulation the fast layouts do not read."""
    names = {b'\x00\x00': 'big-endian CDR', b'\x00\x02': 'big-endian parameter-list CDR',
             b'\x00\x03': 'little-endian parameter-list CDR', b'\x00\x06': 'big-endian XCDR2',
             b'\x00\x07': 'little-endian XCDR2'}
    header = payload[:2]
    what = names.get(header, f'an unknown encapsulation (header {header.hex() or "missing"})')
    return BagError(f'a {msgtype} payload is {what}, which needs a full decoder')


class FrameEncoder:
    """Serialized stamped messages in one frame: a tray's pose, twist and accel, and wrenches.

    The planar model's (x, z) go to the message's x and z; y and the angular parts are 0
    (the trays translate), and the pose's orientation is the deck's constant attitude. A planar
    moment (positive from x towards z) is the vector's y component with its sign reversed,
    since that rotation is about -y.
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

    def accel(self, sec: int, nanosec: int, ax: float, az: float, ay: float = 0.0) -> bytes:
        """Return a serialized AccelStamped with linear acceleration (ax, ay, az)."""
        return self._vector.pack(_CDR_LE, sec, nanosec, self._prefix, ax, ay, az, 0.0, 0.0,
                                 0.0)

    def wrench(self, sec: int, nanosec: int, fx: float, fz: float, moment: float) -> bytes:
        """Return a serialized WrenchStamped: force (fx, 0, fz), planar ``moment`` as -y."""
        return self._vector.pack(_CDR_LE, sec, nanosec, self._prefix, fx, 0.0, fz, 0.0,
                                 -moment, 0.0)


# JointState with an empty frame_id, name ["crank"], one position, one velocity, no effort:
# stamp, frame_id (length 1: the NUL, padded), the name sequence (padded to 8 for the
# doubles), position, velocity, effort (count 0).
_CRANK_STATE = struct.Struct('<4siI I1s3x I I6s2x I4xd I4xd I')
#: What lies between the stamp and the position in that layout: frame_id "", name ["crank"].
_CRANK_NAMES = struct.pack('<I1s3x I I6s2x', 1, b'\x00', 1, 6, b'crank\x00')
#: The stamp, position and velocity of that layout, read in one call.
_CRANK_FIELDS = struct.Struct('<4xiI24x8xd8xd4x')
JOINT_STATE = 'sensor_msgs/msg/JointState'


def crank_state_bytes(sec: int, nanosec: int, angle: float, speed: float) -> bytes:
    """Return the serialized crank state: JointState name ["crank"], position, velocity."""
    return _CRANK_STATE.pack(_CDR_LE, sec, nanosec, 1, b'\x00', 1, 6, b'crank\x00', 1, angle,
                             1, speed, 0)


def joint_state_bytes(sec: int, nanosec: int, joint: str, position: float,
                      velocity: float | None = None) -> bytes:
    """Return a serialized JointState of one ``joint``: its position, and velocity if given.

    What an encoder driver publishes; with ``joint`` ``crank`` and a velocity it is byte for
    byte :func:`crank_state_bytes`.
    """
    body = bytearray(struct.pack('<iI', sec, nanosec))

    def align(size: int) -> None:
        body.extend(b'\x00' * ((-len(body)) % size))

    def string(text: str) -> None:
        encoded = text.encode('utf-8') + b'\x00'
        align(4)
        body.extend(struct.pack('<I', len(encoded)) + encoded)

    def doubles(values: list[float]) -> None:
        align(4)
        body.extend(struct.pack('<I', len(values)))
        if values:
            align(8)
            body.extend(struct.pack(f'<{len(values)}d', *values))

    string('')
    align(4)
    body.extend(struct.pack('<I', 1))
    string(joint)
    doubles([position])
    doubles([] if velocity is None else [velocity])
    doubles([])
    return _CDR_LE + bytes(body)


def imu_bytes(sec: int, nanosec: int, frame_id: str, orientation, linear_acceleration,
              orientation_known: bool = True) -> bytes:
    """Return a serialized sensor_msgs/Imu with orientation and linear acceleration.

    Angular velocity is marked unknown (covariance[0] = -1), as is the orientation when
    ``orientation_known`` is False (REP 145).
    """
    frame = frame_id.encode('utf-8') + b'\x00'
    head = struct.pack('<4siII', _CDR_LE, sec, nanosec, len(frame)) + frame
    head += b'\x00' * ((-(len(head) - 4)) % 8)
    unknown = [-1.0] + [0.0] * 8
    orientation_covariance = [0.0] * 9 if orientation_known else unknown
    values = [*orientation, *orientation_covariance, 0.0, 0.0, 0.0, *unknown,
              *linear_acceleration, *([0.0] * 9)]
    return head + struct.pack('<37d', *values)


_STAMP = struct.Struct('<iI')

#: The doubles after the header of each fixed-layout type, by field.
LAYOUTS: dict[str, dict[str, slice]] = {
    'geometry_msgs/msg/PoseStamped': {'position': slice(0, 3), 'orientation': slice(3, 7)},
    'geometry_msgs/msg/TwistStamped': {'linear': slice(0, 3), 'angular': slice(3, 6)},
    'geometry_msgs/msg/AccelStamped': {'linear': slice(0, 3), 'angular': slice(3, 6)},
    'geometry_msgs/msg/WrenchStamped': {'force': slice(0, 3), 'torque': slice(3, 6)},
    'sensor_msgs/msg/Imu': {'orientation': slice(0, 4), 'orientation_covariance': slice(4, 13),
                            'angular_velocity': slice(13, 16),
                            'linear_acceleration': slice(25, 28)},
}
_DOUBLES = {'geometry_msgs/msg/PoseStamped': 7, 'geometry_msgs/msg/TwistStamped': 6,
            'geometry_msgs/msg/AccelStamped': 6, 'geometry_msgs/msg/WrenchStamped': 6,
            'sensor_msgs/msg/Imu': 37}


def _doubles_offset(frame_length: int) -> int:
    """Return where the doubles start: encapsulation, stamp, string, padded to 8 (payload)."""
    end = 4 + 8 + 4 + frame_length
    return end + (-(end - 4)) % 8


_LAYOUT_STRUCTS: dict[tuple[str, int], struct.Struct] = {}


def fixed_sample(msgtype: str, payload: bytes) -> tuple[int, tuple[float, ...]]:
    """Return (stamp [ns], the layout's doubles) of one payload of a fixed-layout type.

    The per-message twin of :func:`decode_fixed`, for a node's callback. Raises
    :class:`BagError` when the payload is not little-endian plain CDR or is too short.
    """
    if not is_plain_cdr_le(payload):
        raise encapsulation_error(msgtype, payload)
    if len(payload) < 16:
        raise BagError(f'a {msgtype} payload of {len(payload)} bytes is too short')
    frame_length = _U32.unpack_from(payload, 12)[0]
    layout = _LAYOUT_STRUCTS.get((msgtype, frame_length))
    if layout is None:
        offset = _doubles_offset(frame_length)
        layout = struct.Struct(f'<4xiI{offset - 12}x{_DOUBLES[msgtype]}d')
        if len(_LAYOUT_STRUCTS) < 256:   # a few frame_ids in practice; never grow unbounded
            _LAYOUT_STRUCTS[(msgtype, frame_length)] = layout
    if len(payload) < layout.size:
        raise BagError(f'a {msgtype} payload is shorter than its layout ({layout.size} bytes)')
    sec, nanosec, *doubles = layout.unpack_from(payload)
    return sec * 1_000_000_000 + nanosec, tuple(doubles)


def decode_fixed(msgtype: str, payloads: list[bytes],
                 fallback: Fallback | None = None) -> dict[str, np.ndarray]:
    """Decode payloads of one fixed-layout type: ``stamps`` [ns] and its fields (N, k).

    A payload that is not little-endian plain CDR goes to ``fallback``; without one it raises
    :class:`BagError` naming its encapsulation.
    """
    count = len(payloads)
    width = _DOUBLES[msgtype]
    stamps = np.empty(count, dtype=np.int64)
    doubles = np.empty((count, width))
    groups: dict[int, list[int]] = {}
    for index, payload in enumerate(payloads):
        if not is_plain_cdr_le(payload):
            if fallback is None:
                raise encapsulation_error(msgtype, payload)
            stamps[index], doubles[index] = fallback(msgtype, payload)
            continue
        if len(payload) < 16:
            raise BagError(f'a {msgtype} payload of {len(payload)} bytes is too short')
        groups.setdefault(_U32.unpack_from(payload, 12)[0], []).append(index)
    for frame_length, indices in groups.items():
        offset = _doubles_offset(frame_length)
        needed = offset + 8 * width
        rows = [payloads[i] for i in indices]
        if min(len(row) for row in rows) < needed:
            raise BagError(f'a {msgtype} payload is shorter than its layout ({needed} bytes)')
        # trim every payload to the layout (drops trailing padding), then one strided view
        block = np.frombuffer(b''.join(row[:needed] for row in rows), dtype=np.uint8)
        block = block.reshape(len(rows), needed)
        sec = block[:, 4:8].copy().view('<i4')[:, 0].astype(np.int64)
        nanosec = block[:, 8:12].copy().view('<u4')[:, 0].astype(np.int64)
        where = np.asarray(indices)
        stamps[where] = sec * 1_000_000_000 + nanosec
        doubles[where] = block[:, offset:needed].copy().view('<f8')
    fields = {name: doubles[:, part] for name, part in LAYOUTS[msgtype].items()}
    return {'stamps': stamps, **fields}


def _string(payload: bytes, offset: int) -> tuple[str, int]:
    length = _U32.unpack_from(payload, offset)[0]
    start = offset + 4
    text = payload[start:start + length - 1].decode('utf-8', errors='replace')
    end = start + length
    return text, end + (-(end - 4)) % 4


def _doubles(payload: bytes, offset: int) -> tuple[tuple[float, ...], int]:
    count = _U32.unpack_from(payload, offset)[0]
    if 8 * count > len(payload):
        raise struct.error('a sequence longer than the payload')
    offset += 4
    offset += (-(offset - 4)) % 8 if count else 0
    values = struct.unpack_from(f'<{count}d', payload, offset)
    return values, offset + 8 * count


def joint_state_sample(payload: bytes,
                       joint: str) -> tuple[int, bool, float | None, float | None]:
    """Return (stamp [ns], joint found, position, velocity) of ``joint`` in a JointState.

    Position and velocity are None where the message has none for the joint. Raises
    :class:`BagError` when the payload is not little-endian plain CDR or is truncated. The
    crank driver's own layout (one joint, ``crank``) is read with one :mod:`struct` call;
    anything else is parsed field by field.
    """
    if len(payload) == _CRANK_STATE.size and joint == CRANK_JOINT and \
            payload[:4] == _CDR_LE and payload[12:36] == _CRANK_NAMES:
        sec, nanosec, position, velocity = _CRANK_FIELDS.unpack(payload)
        return sec * 1_000_000_000 + nanosec, True, position, velocity
    if not is_plain_cdr_le(payload):
        raise encapsulation_error(JOINT_STATE, payload)
    try:
        sec, nanosec = _STAMP.unpack_from(payload, 4)
        _, offset = _string(payload, 12)
        names_count = _U32.unpack_from(payload, offset)[0]
        if 4 * names_count > len(payload):
            raise struct.error('a sequence longer than the payload')
        offset += 4
        names = []
        for _ in range(names_count):
            name, offset = _string(payload, offset)
            names.append(name)
        positions, offset = _doubles(payload, offset)
        velocities, offset = _doubles(payload, offset)
    except struct.error:
        raise BagError(f'a {JOINT_STATE} payload of {len(payload)} bytes is truncated') from None
    stamp = sec * 1_000_000_000 + nanosec
    if joint not in names:
        return stamp, False, None, None
    at = names.index(joint)
    return (stamp, True, positions[at] if at < len(positions) else None,
            velocities[at] if at < len(velocities) else None)


def decode_joint_states(payloads: list[bytes], joint: str,
                        fallback: Fallback | None = None) -> dict[str, np.ndarray]:
    """Decode JointState payloads: ``stamps`` [ns], ``position``, ``velocity`` of ``joint``.

    Messages without that joint or its position get NaN there (the caller drops them, as the
    kinematics node does); ``has_velocity`` says which have a velocity for it (a position-only
    encoder's have none, and NaN). A payload that is not little-endian plain CDR goes to
    ``fallback``, which returns (stamp, (position, velocity)), NaN for what is missing; without
    one it raises.
    """
    count = len(payloads)
    stamps = np.empty(count, dtype=np.int64)
    position = np.full(count, np.nan)
    velocity = np.full(count, np.nan)
    has_velocity = np.zeros(count, dtype=bool)
    for index, payload in enumerate(payloads):
        if fallback is not None and not is_plain_cdr_le(payload):
            stamps[index], (position[index], velocity[index]) = fallback(JOINT_STATE, payload)
            has_velocity[index] = not math.isnan(velocity[index])
            continue
        stamps[index], _, at, speed = joint_state_sample(payload, joint)
        if at is not None:
            position[index] = at
        if speed is not None:
            velocity[index] = speed
            has_velocity[index] = True
    return {'stamps': stamps, 'position': position, 'velocity': velocity,
            'has_velocity': has_velocity}
