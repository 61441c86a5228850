# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Reading a rosbag2 bag (mcap or sqlite3) into per-topic arrays, in one pass.

Topics are found by their name relative to a namespace (``crank/joint_state`` matches
``/crank/joint_state`` and ``/rig1/crank/joint_state`` under namespace ``/rig1``). The twin's
fixed-layout types decode in bulk (:mod:`shaker_twin.bags.cdr`); a payload those layouts do not
read (big-endian CDR, say, from a recorder on another machine) is decoded by rosbags instead
(:func:`rosbags_fallback`), and one rosbags cannot read either is refused with its reason.

Some bags of other recorders rosbags opens but cannot iterate: rosbag2's own test bags
(metadata version 4, ``rosbag2_py/test/resources/*/talker``) list 20 messages, which the mcap
library and sqlite3 read, while rosbags 0.11.9 yields none. Where rosbags yields nothing from a
bag whose metadata lists messages, its storage files are read directly
(:func:`shaker_twin.bags.repair.storage_records`, as ``repair`` reads them); the counts are
checked against metadata.yaml either way.
"""

import functools
import math
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from shaker_twin.bags.cdr import CRANK_JOINT, decode_fixed, decode_joint_states, LAYOUTS
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.metadata import check_metadata
from shaker_twin.bags.repair import storage_records

JOINT_STATE = 'sensor_msgs/msg/JointState'
#: How far outside the span metadata.yaml gives a message may be stamped [ns] (rounding).
SPAN_SLACK_NS = 1_000_000
DECODABLE = (*LAYOUTS, JOINT_STATE)
#: The fields of each fixed-layout type in the order of its doubles (shaker_twin.bags.cdr).
_FIELD_PATHS = {
    'geometry_msgs/msg/PoseStamped': (('pose', 'position', 'xyz'),
                                      ('pose', 'orientation', 'xyzw')),
    'geometry_msgs/msg/TwistStamped': (('twist', 'linear', 'xyz'), ('twist', 'angular', 'xyz')),
    'geometry_msgs/msg/AccelStamped': (('accel', 'linear', 'xyz'), ('accel', 'angular', 'xyz')),
    'geometry_msgs/msg/WrenchStamped': (('wrench', 'force', 'xyz'), ('wrench', 'torque', 'xyz')),
}
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def rosbags_fallback(msgtype: str, payload: bytes,
                     joint: str = CRANK_JOINT) -> tuple[int, tuple[float, ...]]:
    """Decode one payload with rosbags (any CDR encapsulation) into the fast layouts' values.

    Returns (stamp [ns], the layout's doubles), or for a JointState (stamp, (position,
    velocity)) of the crank joint (NaN where missing). Raises :class:`BagError` with rosbags'
    reason when it cannot decode the payload either.
    """
    try:
        message: Any = _TYPESTORE.deserialize_cdr(payload, msgtype)
    except Exception as error:  # noqa: B902 - rosbags raises several types for bad bytes
        raise BagError(f'a {msgtype} payload cannot be decoded: {error}') from None
    stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
    if msgtype == JOINT_STATE:
        names = list(message.name)
        at = names.index(joint) if joint in names else None
        return stamp, tuple(float(values[at]) if at is not None and at < len(values)
                            else math.nan for values in (message.position, message.velocity))
    if msgtype == 'sensor_msgs/msg/Imu':
        o, v, a = message.orientation, message.angular_velocity, message.linear_acceleration
        return stamp, (o.x, o.y, o.z, o.w, *message.orientation_covariance, v.x, v.y, v.z,
                       *message.angular_velocity_covariance, a.x, a.y, a.z,
                       *message.linear_acceleration_covariance)
    values = []
    for body, part, axes in _FIELD_PATHS[msgtype]:
        vector = getattr(getattr(message, body), part)
        values += [float(getattr(vector, axis)) for axis in axes]
    return stamp, tuple(values)


#: What every mcap file begins and ends with.
MCAP_MAGIC = b'\x89MCAP0\r\n'


def _cut_off_mcap(path: Path) -> Path | None:
    """Return the mcap file of bag ``path`` that begins as one but lacks its end, or None."""
    files = sorted(path.glob('*.mcap')) if path.is_dir() else [path]
    for file in files:
        try:
            with open(file, 'rb') as stream:
                head = stream.read(len(MCAP_MAGIC))
                stream.seek(max(0, file.stat().st_size - len(MCAP_MAGIC)))
                tail = stream.read()
        except OSError:
            continue
        if head == MCAP_MAGIC and tail != MCAP_MAGIC:
            return file
    return None


class Bag:
    """An open bag: what topics it has, and their messages as arrays."""

    def __init__(self, path: str | Path, namespace: str = '/', crank_joint: str = CRANK_JOINT,
                 allow_empty: bool = False):
        """Open the bag at ``path`` (a rosbag2 folder, or one .mcap or .db3 file).

        A bag without messages is refused unless ``allow_empty`` (``bag_info`` shows it).
        """
        self.path = Path(path)
        self.namespace = '/' + namespace.strip('/') if namespace.strip('/') else ''
        #: the JointState entry read as the crank (the kinematics node's crank.joint)
        self.crank_joint = crank_joint
        if not self.path.exists():
            raise BagError(f'{self.path}: no such bag')
        if self.path.is_dir() and not (self.path / 'metadata.yaml').exists():
            if any(p.suffix in ('.mcap', '.db3') for p in self.path.iterdir()):
                raise BagError(f'{self.path}: no metadata.yaml: the recorder did not close the '
                               f'bag (killed?); "repair {self.path} -o NEW" recovers its '
                               'messages')
            raise BagError(f'{self.path}: not a rosbag2 bag (no metadata.yaml)')
        #: metadata.yaml's rosbag2_bagfile_information, checked (a bag given as one file: {})
        self.metadata: dict = {}
        if self.path.is_dir():
            # a wrong field named, before rosbags trips on it
            self.metadata = check_metadata(self.path)
        try:
            # a bag without type definitions (older sqlite3 bags) is read with Jazzy's types
            self._reader = AnyReader([self.path], default_typestore=_TYPESTORE)
            self._reader.open()
        except Exception as error:  # noqa: B902 - rosbags raises many types for a bad bag
            cut = _cut_off_mcap(self.path)
            if cut is not None:
                raise BagError(f'{cut}: cut off (no mcap end: the recorder did not close it, '
                               f'killed?); "repair {self.path} -o NEW" recovers its complete '
                               'messages') from None
            raise BagError(f'{self.path}: not a readable rosbag2 bag: {error}') from None
        self.topics = {connection.topic: connection.msgtype
                       for connection in self._reader.connections}
        counts: dict[str, int] = {}
        for connection in self._reader.connections:
            counts[connection.topic] = counts.get(connection.topic, 0) + connection.msgcount
        self.counts = counts
        if not sum(counts.values()) and not allow_empty:
            self._reader.close()
            raise BagError(f'{self.path}: the bag holds no messages')
        #: The storage files, read directly where rosbags yields nothing (see the module).
        self.storage_files: list[Path] = []
        if self._rosbags_yields_nothing():
            folder = self.path if self.path.is_dir() else self.path.parent
            self.storage_files = sorted(folder.glob('*.mcap')) + sorted(folder.glob('*.db3'))

    def _rosbags_yields_nothing(self) -> bool:
        try:
            return next(iter(self._reader.messages()), None) is None
        except Exception:  # noqa: B902 - a damaged bag is refused when it is read
            return False

    def close(self) -> None:
        """Close the bag's files."""
        self._reader.close()

    def __enter__(self) -> 'Bag':
        """Use as a context manager."""
        return self

    def __exit__(self, *exc) -> None:
        """Close on leaving the context."""
        self.close()

    @property
    def connections(self) -> list:
        """Return what rosbags knows of each topic: its name, type and recorded QoS offers."""
        return list(self._reader.connections)

    @property
    def start_time(self) -> int:
        """Return the first message's receive time [ns]."""
        return self._reader.start_time

    @property
    def end_time(self) -> int:
        """Return the last message's receive time [ns]."""
        return self._reader.end_time

    def raw_messages(self, connections):
        """Yield (connection, receive time [ns], serialized bytes) in time order.

        A corrupt or truncated bag raises :class:`BagError` when the reading reaches it, and
        so does, at the end, a topic with fewer or more messages than metadata.yaml says.
        """
        seen = {id(connection): 0 for connection in connections}
        # a damaged time (a flipped byte) far outside the bag would, replayed, wait for ever
        earliest, latest = self.start_time - SPAN_SLACK_NS, self.end_time + SPAN_SLACK_NS
        try:
            for connection, timestamp, data in self._messages(connections):
                if not earliest <= timestamp <= latest:
                    raise BagError(
                        f'{self.path}: the bag is corrupt: a message on {connection.topic} is '
                        f'stamped {(timestamp - self.start_time) * 1e-9:.6g} s from its start, '
                        f'outside the {(self.end_time - self.start_time) * 1e-9:.6g} s that '
                        'metadata.yaml gives')
                seen[id(connection)] = seen.get(id(connection), 0) + 1
                yield connection, timestamp, data
        except BagError:
            raise
        except Exception as error:  # noqa: B902 - a corrupt chunk surfaces as many types
            raise BagError(f'{self.path}: the bag is corrupt or truncated: {error}') from None
        for connection in connections:
            if seen[id(connection)] != connection.msgcount:
                raise BagError(f'{self.path}: metadata.yaml says {connection.msgcount} messages '
                               f'on {connection.topic}, the storage holds '
                               f'{seen[id(connection)]}: the bag is inconsistent')

    def _messages(self, connections):
        """Yield (connection, receive time, bytes): by rosbags, or from the storage files."""
        if not self.storage_files:
            yield from self._reader.messages(connections=connections)
            return
        by_topic = {connection.topic: connection for connection in connections}
        for path in self.storage_files:
            for topic, _msgtype, _offers, timestamp, data in storage_records(path):
                if topic in by_topic:
                    yield by_topic[topic], timestamp, data

    def topic(self, relative: str) -> str | None:
        """Return the bag's full name of topic ``relative`` under the namespace, or None."""
        full = f'{self.namespace}/{relative.lstrip("/")}'
        return full if full in self.topics else None

    def read_windows(self, relatives: list[str], window_ns: int):
        """Yield the named topics' arrays window by window of bag (receive) time, in one pass.

        Each window is a dict like :meth:`read`'s, holding the messages received in that
        span, so memory stays bounded by the window, not the bag.
        """
        wanted = self._wanted(relatives)
        payloads: dict[str, list[bytes]] = {full: [] for full in wanted}
        connections = [c for c in self._reader.connections if c.topic in wanted]
        window_end = None
        for connection, timestamp, data in self.raw_messages(connections):
            if window_end is None:
                window_end = timestamp + window_ns
            if timestamp >= window_end:
                yield self._decode(wanted, payloads)
                payloads = {full: [] for full in wanted}
                while timestamp >= window_end:
                    window_end += window_ns
            payloads[connection.topic].append(bytes(data))
        yield self._decode(wanted, payloads)

    def _wanted(self, relatives: list[str]) -> dict[str, str]:
        wanted = {}
        for relative in relatives:
            full = self.topic(relative)
            if full is None:
                continue
            if self.topics[full] not in DECODABLE:
                raise BagError(f'{self.path}: topic {full} is {self.topics[full]}, which this '
                               'tool does not read')
            wanted[full] = relative
        return wanted

    def _decode(self, wanted: dict[str, str], payloads: dict[str, list[bytes]]) -> dict:
        arrays = {}
        for full, relative in wanted.items():
            msgtype = self.topics[full]
            if msgtype == JOINT_STATE:
                arrays[relative] = decode_joint_states(
                    payloads[full], self.crank_joint,
                    functools.partial(rosbags_fallback, joint=self.crank_joint))
            else:
                arrays[relative] = decode_fixed(msgtype, payloads[full], rosbags_fallback)
        return arrays

    def read(self, relatives: list[str]) -> dict[str, dict[str, np.ndarray]]:
        """Read the named topics (relative names) in one pass; return arrays per topic.

        Topics the bag does not have are left out. Every topic must be of a decodable type.
        """
        wanted = self._wanted(relatives)
        payloads: dict[str, list[bytes]] = {full: [] for full in wanted}
        connections = [c for c in self._reader.connections if c.topic in wanted]
        for connection, _timestamp, data in self.raw_messages(connections):
            payloads[connection.topic].append(bytes(data))
        return self._decode(wanted, payloads)
