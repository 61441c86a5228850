# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a bag holds, as ``ros2 bag info`` says it: files, size, storage, span and topics.

Read through :class:`~shaker_twin.bags.reader.Bag`, so a damaged ``metadata.yaml`` is named
field by field and a bag whose recorder was killed (no ``metadata.yaml``) is said to be cut off,
with ``repair`` named. The counts are those the bag's index gives (metadata.yaml, or an mcap
file's summary), as ``ros2 bag info`` prints them; reading every message is ``validate``'s and
``replay``'s work, which check them against the storage.
"""

from dataclasses import asdict, dataclass
from datetime import datetime, timezone
from pathlib import Path

from shaker_twin.bags.reader import Bag

#: The storage each file suffix means, for a bag given as one file.
_STORAGE_BY_SUFFIX = {'.mcap': 'mcap', '.db3': 'sqlite3'}


@dataclass(frozen=True)
class TopicInfo:
    """One topic of a bag."""

    name: str
    type: str
    count: int
    serialization_format: str


@dataclass(frozen=True)
class BagInfo:
    """A bag's summary; times in integer nanoseconds since the epoch (receive times)."""

    path: str
    files: list[dict]
    size_bytes: int
    storage_identifier: str
    ros_distro: str
    compression_format: str
    compression_mode: str
    start_ns: int
    end_ns: int
    message_count: int
    topics: list[TopicInfo]

    @property
    def duration_ns(self) -> int:
        """Return the span from the first message to the last [ns]."""
        return self.end_ns - self.start_ns

    def as_json(self) -> dict:
        """Return the summary as JSON-ready data (``bag_info --json``)."""
        data = asdict(self)
        data.update(duration_ns=self.duration_ns, duration_s=self.duration_ns * 1e-9,
                    start=_utc(self.start_ns), end=_utc(self.end_ns))
        return data


def _utc(stamp_ns: int) -> str:
    seconds, nanoseconds = divmod(stamp_ns, 1_000_000_000)
    moment = datetime.fromtimestamp(seconds, timezone.utc)
    return f'{moment:%Y-%m-%dT%H:%M:%S}.{nanoseconds:09d}Z'


def bag_info(path: str | Path) -> BagInfo:
    """Return what the bag at ``path`` holds; BagError names what is wrong with it."""
    path = Path(path)
    with Bag(path, allow_empty=True) as bag:
        details = bag.metadata
        topics = [TopicInfo(connection.topic, connection.msgtype, connection.msgcount,
                            getattr(connection.ext, 'serialization_format', 'cdr'))
                  for connection in bag.connections]
        # rosbags' end is one past the last message (an exclusive bound); ros2 bag info's is
        # the last message's, start plus the metadata's duration
        start, end = bag.start_time, bag.end_time - 1
    counted = sum(topic.count for topic in topics)
    if not counted:
        start = end = 0     # no message, no span (rosbags gives extremes of its own)
    if path.is_dir():
        files = [path / name for name in details['relative_file_paths']]
        storage = details['storage_identifier']
    else:
        files, storage = [path], _STORAGE_BY_SUFFIX.get(path.suffix, path.suffix.lstrip('.'))
    listed = [{'path': file.name, 'size_bytes': file.stat().st_size} for file in files]
    return BagInfo(
        path=str(path), files=listed, size_bytes=sum(f['size_bytes'] for f in listed),
        storage_identifier=storage, ros_distro=details.get('ros_distro') or '',
        compression_format=details.get('compression_format') or '',
        compression_mode=details.get('compression_mode') or '',
        start_ns=start, end_ns=end, message_count=counted,
        topics=sorted(topics, key=lambda topic: topic.name))


def _size(size_bytes: int) -> str:
    size, unit = float(size_bytes), 'B'
    for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB'):
        if size < 1024.0 or unit == 'TiB':
            break
        size /= 1024.0
    return f'{size:.0f} {unit}' if unit == 'B' else f'{size:.1f} {unit}'


def format_info(info: BagInfo) -> str:
    """Return the summary as ``ros2 bag info`` lays it out (times in UTC, and since the epoch)."""
    def moment(stamp_ns: int) -> str:
        return f'{_utc(stamp_ns)} ({stamp_ns // 1_000_000_000}.{stamp_ns % 1_000_000_000:09d})'

    rows = [('Files', [file['path'] for file in info.files]),
            ('Bag size', [_size(info.size_bytes)]),
            ('Storage id', [info.storage_identifier]),
            ('ROS Distro', [info.ros_distro or 'unknown'])]
    if info.compression_format:
        rows.append(('Compression', [f'{info.compression_format} ({info.compression_mode})']))
    rows += [('Duration', [f'{info.duration_ns // 1_000_000_000}.'
                           f'{info.duration_ns % 1_000_000_000:09d}s']),
             ('Start', [moment(info.start_ns)]), ('End', [moment(info.end_ns)]),
             ('Messages', [str(info.message_count)]),
             ('Topic information', [
                 f'Topic: {topic.name} | Type: {topic.type} | Count: {topic.count} | '
                 f'Serialization Format: {topic.serialization_format}'
                 for topic in info.topics] or ['none'])]
    lines = []
    for label, values in rows:
        for index, value in enumerate(values):
            lines.append(f'{label + ":" if index == 0 else "":<19}{value}')
    return '\n'.join(lines)
