# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Writing rosbag2 bags as Jazzy does: metadata version 9, mcap by default, CDR, QoS offers."""

from pathlib import Path
from typing import Any

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import get_typestore, Stores

from shaker_twin import topics
from shaker_twin.bags.errors import BagError
from shaker_twin.model.mechanism.frames import StaticFrame

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


def reliable_offer(depth: int = 100, latched: bool = False) -> Qos:
    """Return the QoS the twin's publishers offer: reliable, volatile, keep last ``depth``.

    ``latched``: transient local instead, as ``/tf_static`` is offered, so a player hands the
    transforms to late subscribers.
    """
    never = QosTime(sec=0, nsec=0)
    durability = QosDurability.TRANSIENT_LOCAL if latched else QosDurability.VOLATILE
    return Qos(QosHistory.KEEP_LAST, depth, QosReliability.RELIABLE, durability,
               never, never, QosLiveliness.AUTOMATIC, never, False)


def tf_static_bytes(frames: list[StaticFrame], stamp_ns: int) -> bytes:
    """Return a serialized tf2_msgs/msg/TFMessage of ``frames``, stamped ``stamp_ns``."""
    types = TYPESTORE.types
    sec, nanosec = divmod(int(stamp_ns), 1_000_000_000)
    stamp = types['builtin_interfaces/msg/Time'](sec=sec, nanosec=nanosec)
    transforms = []
    for frame in frames:
        header = types['std_msgs/msg/Header'](stamp=stamp, frame_id=frame.parent)
        translation = types['geometry_msgs/msg/Vector3'](*frame.translation)
        rotation = types['geometry_msgs/msg/Quaternion'](*frame.rotation)
        transforms.append(types['geometry_msgs/msg/TransformStamped'](
            header=header, child_frame_id=frame.child,
            transform=types['geometry_msgs/msg/Transform'](translation=translation,
                                                           rotation=rotation)))
    message = types['tf2_msgs/msg/TFMessage'](transforms=transforms)
    return bytes(TYPESTORE.serialize_cdr(message, 'tf2_msgs/msg/TFMessage'))


class BagWriter:
    """A bag being written; ``close()`` (or leaving the ``with``) makes it complete."""

    def __init__(self, path: str | Path, storage: str = 'mcap', compress: bool = False):
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; choose a new folder')
        self._writer = Writer(self.path, version=9, storage_plugin=STORAGES[storage])
        if compress:
            self._writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._connections: dict[str, Any] = {}

    def add_topic(self, topic: str, msgtype: str, offers=None) -> None:
        """Declare ``topic`` of ``msgtype`` with the QoS profiles its publishers offered."""
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE,
            offered_qos_profiles=list(offers) if offers is not None else [reliable_offer()])

    def write(self, topic: str, timestamp_ns: int, payload: bytes) -> None:
        """Write one serialized message, received at ``timestamp_ns``."""
        self._writer.write(self._connections[topic], timestamp_ns, payload)

    def write_static_frames(self, frames: list[StaticFrame], stamp_ns: int) -> None:
        """Write ``frames`` once on ``/tf_static`` at ``stamp_ns``, latched as tf2 offers it."""
        if topics.TF_STATIC not in self._connections:
            self.add_topic(topics.TF_STATIC, 'tf2_msgs/msg/TFMessage',
                           [reliable_offer(1, latched=True)])
        self.write(topics.TF_STATIC, stamp_ns, tf_static_bytes(frames, stamp_ns))

    def close(self) -> None:
        """Finish the bag: metadata written, files closed."""
        self._writer.close()

    def __enter__(self) -> 'BagWriter':
        """Use as a context manager."""
        return self

    def __exit__(self, *exc) -> None:
        """Close on leaving the context, whatever happened."""
        self.close()
