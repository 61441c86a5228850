# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Writing rosbag2 bags as Jazzy does: metadata version 9, mcap by default, CDR, QoS offers.

Through rosbags' writer. Beside what it offers (zstd per message, zstd chunks), an mcap bag's
chunks can be lz4-compressed, and a bag can be split into files (:class:`BagWriter`'s
``max_file_bytes`` and ``max_file_ns``) as ``ros2 bag record --max-bag-size`` and
``--max-bag-duration`` split them: ``NAME_0.mcap``, ``NAME_1.mcap``, ... in the bag's folder,
one ``metadata.yaml`` that lists them all. Each file is written whole by a rosbags writer of
its own, in a folder of its own inside the bag (``NAME/NAME_1/``), and moved up beside the
others when it is closed; the bag's ``metadata.yaml`` is written again after each file, so a
recorder killed mid-run still leaves a valid bag of every file it finished.
"""

import os
from pathlib import Path
import shutil
from typing import Any

import lz4.frame
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.typesys import get_typestore, Stores
import yaml

from shaker_twin import topics
from shaker_twin.bags.errors import BagError
from shaker_twin.model.mechanism.frames import StaticFrame

STORAGES = {'mcap': StoragePlugin.MCAP, 'sqlite3': StoragePlugin.SQLITE3}
#: The chunk compressions of an mcap file (mcap's names).
CHUNK_COMPRESSIONS = ('zstd', 'lz4')
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
#: What one message adds to an mcap file beside its payload: the record's opcode and length,
#: channel, sequence and two times [bytes]; counted to split by size before compression.
MESSAGE_OVERHEAD_BYTES = 1 + 8 + 2 + 4 + 8 + 8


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
    """A bag being written; ``close()`` (or leaving the ``with``) makes it complete.

    ``compress``: zstd per message. ``chunk_compression``: ``'zstd'`` or ``'lz4'`` for an mcap
    bag's chunks (``metadata.yaml`` then says no compression, as rosbag2's does: the storage
    holds it). ``max_file_bytes`` / ``max_file_ns``: start a new file before a message that
    would take the current one past that many bytes of messages (payloads and their records,
    before compression), or that was received that long after the file's first; a file
    always takes at least one message.
    """

    def __init__(self, path: str | Path, storage: str = 'mcap', compress: bool = False,
                 chunk_compression: str | None = None, max_file_bytes: int | None = None,
                 max_file_ns: int | None = None):
        self.path = Path(path)
        if storage not in STORAGES:
            raise BagError(f'storage must be one of {", ".join(STORAGES)}, got {storage!r}')
        if chunk_compression is not None and (chunk_compression not in CHUNK_COMPRESSIONS
                                              or storage != 'mcap'):
            raise BagError(f'chunk compression is {" or ".join(CHUNK_COMPRESSIONS)}, for mcap '
                           f'bags; got {chunk_compression!r} for {storage}')
        if self.path.exists():
            raise BagError(f'{self.path}: exists already; choose a new folder')
        self._storage, self._compress = storage, compress
        self._chunk_compression = chunk_compression
        self._max_bytes, self._max_ns = max_file_bytes, max_file_ns
        self.split = max_file_bytes is not None or max_file_ns is not None
        #: The topics declared, with their types and offers (each new file declares them).
        self._topics: dict[str, tuple[str, list]] = {}
        self._connections: dict[str, Any] = {}
        #: The metadata of each file closed so far (a split bag's).
        self._files: list[dict] = []
        self._file_bytes = 0
        self._file_start_ns: int | None = None
        if self.split:
            self.path.mkdir(parents=True)
        self._writer = self._open(self.path / f'{self.path.name}_0' if self.split else self.path)

    def _open(self, folder: Path) -> Writer:
        writer = Writer(folder, version=9, storage_plugin=STORAGES[self._storage])
        if self._compress:
            writer.set_compression(CompressionMode.MESSAGE, CompressionFormat.ZSTD)
        elif self._chunk_compression == 'zstd':
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        writer.open()
        if self._chunk_compression == 'lz4':
            # rosbags' mcap writer compresses each chunk with the function it holds, and names
            # the compression in the chunk's record; lz4 frames, as mcap specifies
            storage: Any = writer.storage
            storage.compression, storage.compressor = 'lz4', lz4.frame.compress
        self._connections = {}
        for topic, (msgtype, offers) in self._topics.items():
            self._connections[topic] = writer.add_connection(
                topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=offers)
        self._file_bytes, self._file_start_ns = 0, None
        return writer

    def add_topic(self, topic: str, msgtype: str, offers=None) -> None:
        """Declare ``topic`` of ``msgtype`` with the QoS profiles its publishers offered."""
        offers = list(offers) if offers is not None else [reliable_offer()]
        self._connections[topic] = self._writer.add_connection(
            topic, msgtype, typestore=TYPESTORE, offered_qos_profiles=offers)
        self._topics[topic] = (msgtype, offers)

    def write(self, topic: str, timestamp_ns: int, payload: bytes) -> None:
        """Write one serialized message, received at ``timestamp_ns``."""
        size = len(payload) + MESSAGE_OVERHEAD_BYTES
        if self.split and self._file_start_ns is not None and (
                (self._max_bytes is not None and self._file_bytes + size > self._max_bytes)
                or (self._max_ns is not None
                    and timestamp_ns - self._file_start_ns >= self._max_ns)):
            self._close_file()
            self._writer = self._open(self.path / f'{self.path.name}_{len(self._files)}')
        self._writer.write(self._connections[topic], timestamp_ns, payload)
        self._file_bytes += size
        if self._file_start_ns is None:
            self._file_start_ns = timestamp_ns

    def write_static_frames(self, frames: list[StaticFrame], stamp_ns: int) -> None:
        """Write ``frames`` once on ``/tf_static`` at ``stamp_ns``, latched as tf2 offers it."""
        if topics.TF_STATIC not in self._connections:
            self.add_topic(topics.TF_STATIC, 'tf2_msgs/msg/TFMessage',
                           [reliable_offer(1, latched=True)])
        self.write(topics.TF_STATIC, stamp_ns, tf_static_bytes(frames, stamp_ns))

    @property
    def files(self) -> list[str]:
        """Return the names of the split bag's files closed so far."""
        return [entry['path'] for entry in self._files]

    def _close_file(self) -> None:
        """Close the file being written, move it beside the others, write the bag's metadata."""
        folder = self._writer.path
        self._writer.close()
        information = yaml.safe_load((folder / 'metadata.yaml').read_text(encoding='utf-8'))[
            'rosbag2_bagfile_information']
        name = information['relative_file_paths'][0]
        os.replace(folder / name, self.path / name)
        shutil.rmtree(folder)
        self._files.append(dict(information['files'][0], path=name,
                                information=information))
        self._write_metadata()

    def _write_metadata(self) -> None:
        """Write the split bag's ``metadata.yaml``: every file closed so far, their sums."""
        parts = [entry['information'] for entry in self._files]
        starts = [part['starting_time']['nanoseconds_since_epoch'] for part in parts]
        ends = [start + part['duration']['nanoseconds'] for start, part in zip(starts, parts)]
        counts: dict[str, dict] = {}
        for part in parts:
            for entry in part['topics_with_message_count']:
                name = entry['topic_metadata']['name']
                if name not in counts:
                    counts[name] = {'topic_metadata': entry['topic_metadata'], 'message_count': 0}
                counts[name]['message_count'] += entry['message_count']
        information = dict(parts[-1], relative_file_paths=self.files,
                           starting_time={'nanoseconds_since_epoch': min(starts)},
                           duration={'nanoseconds': max(ends) - min(starts)},
                           message_count=sum(part['message_count'] for part in parts),
                           topics_with_message_count=list(counts.values()),
                           files=[{key: value for key, value in entry.items()
                                   if key != 'information'} for entry in self._files])
        partial = self.path / 'metadata.yaml.partial'
        partial.write_text(yaml.safe_dump({'rosbag2_bagfile_information': information},
                                          sort_keys=False), encoding='utf-8')
        partial.replace(self.path / 'metadata.yaml')

    def close(self) -> None:
        """Finish the bag: metadata written, files closed."""
        if not self.split:
            self._writer.close()
        elif self._file_start_ns is None and self._files:
            # nothing written since the last split: no empty file at the end
            self._writer.abort()
            shutil.rmtree(self._writer.path, ignore_errors=True)
        else:
            self._close_file()

    def __enter__(self) -> 'BagWriter':
        """Use as a context manager."""
        return self

    def __exit__(self, *exc) -> None:
        """Close on leaving the context, whatever happened."""
        self.close()
