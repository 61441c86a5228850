# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Recovering the bag of a recorder that died mid-write (SIGKILL, power loss).

Such a bag has no ``metadata.yaml`` and, for mcap, a file cut off after its last complete
chunk, with no summary or footer. :func:`recover` reads the mcap file's records in order up to
the first incomplete one, keeping every complete message with its topic, type and recorded QoS
offers, and writes them to a new, complete bag. An sqlite3 bag is read from its database.
"""

from pathlib import Path
import sqlite3

from mcap.records import Channel, Message, Schema
from mcap.stream_reader import StreamReader
from rosbags.rosbag2.metadata import parse_qos

from shaker_twin.bags.errors import BagError
from shaker_twin.bags.writer import BagWriter


def _offers(text: str):
    """Return the QoS offers recorded as ``text``; none when the text is damaged."""
    try:
        return parse_qos(text or '')
    except Exception:  # noqa: B902 - rosbags raises its ReaderError, YAML errors, and more
        return None


def mcap_records(path: Path):
    """Yield (topic, msgtype, offers, log_time, data); stop quietly at a truncation."""
    schemas, channels = {}, {}
    with open(path, 'rb') as stream:
        records = StreamReader(stream, emit_chunks=False).records
        while True:
            try:
                record = next(records)
            except StopIteration:
                return
            except Exception:  # noqa: B902 - the cut-off tail raises whatever it breaks
                return
            if isinstance(record, Schema):
                schemas[record.id] = record.name
            elif isinstance(record, Channel):
                offers = _offers(record.metadata.get('offered_qos_profiles', ''))
                channels[record.id] = (record.topic, schemas.get(record.schema_id), offers)
            elif isinstance(record, Message) and record.channel_id in channels:
                topic, msgtype, offers = channels[record.channel_id]
                yield topic, msgtype, offers, record.log_time, record.data


#: Rows read per query from a damaged sqlite3 bag; a range that fails is split down to rows.
_ROWS_PER_QUERY = 512


def _sqlite_rows(connection, low: int, high: int):
    """Yield the readable rows with ids in [low, high), splitting around damaged pages."""
    try:
        rows = connection.execute('SELECT topic_id, timestamp, data FROM messages WHERE '
                                  'id >= ? AND id < ? ORDER BY id', (low, high)).fetchall()
    except sqlite3.DatabaseError:
        if high - low <= 1:
            return  # this row sits on a damaged page: lost
        middle = (low + high) // 2
        yield from _sqlite_rows(connection, low, middle)
        yield from _sqlite_rows(connection, middle, high)
        return
    yield from rows


def sqlite_records(path: Path):
    """Yield (topic, msgtype, offers, timestamp, data) from a rosbag2 sqlite3 database.

    Rows come in the order they were written (the recorder's receive order), range by range
    of ids, so a damaged page loses only the rows on it.
    """
    try:
        connection = sqlite3.connect(f'file:{path}?mode=ro', uri=True)
        # the offers parsed once per topic: parsing them per message made repair slow
        topics = {row[0]: (row[1], row[2], _offers(row[3])) for row in
                  connection.execute('SELECT id, name, type, offered_qos_profiles FROM topics')}
        last = connection.execute('SELECT max(id) FROM messages').fetchone()[0] or 0
    except sqlite3.DatabaseError as error:
        raise BagError(f'{path}: the database cannot be read: {error}') from None
    except UnicodeDecodeError as error:
        # a flipped byte in a topic's name, type or offers (found by test_bag_faults)
        raise BagError(f'{path}: the topics table is damaged: byte {error.start} of a text '
                       'field is not UTF-8; without it no message can be put on its topic') \
            from None
    for low in range(0, last + 1, _ROWS_PER_QUERY):
        for topic_id, timestamp, data in _sqlite_rows(connection, low, low + _ROWS_PER_QUERY):
            if topic_id not in topics or not isinstance(data, bytes) \
                    or not isinstance(timestamp, int) or timestamp < 0:
                continue  # a damaged row: no topic to put it on, or no time
            name, msgtype, offers = topics[topic_id]
            yield name, msgtype, offers, timestamp, data


def storage_records(path: Path):
    """Yield (topic, msgtype, offers, timestamp, data) of one .mcap or .db3 file, as stored."""
    return mcap_records(path) if path.suffix == '.mcap' else sqlite_records(path)


def recover(bag: str | Path, output: str | Path, storage: str = 'mcap') -> dict[str, int]:
    """Write every complete message of the damaged ``bag`` to the new bag ``output``.

    Returns the messages kept per topic. Raises :class:`BagError` when nothing can be read.
    """
    bag = Path(bag)
    files = sorted(bag.glob('*.mcap')) + sorted(bag.glob('*.db3')) if bag.is_dir() else [bag]
    if not files or not all(f.exists() for f in files):
        raise BagError(f'{bag}: no .mcap or .db3 file to recover')
    kept: dict[str, int] = {}
    with BagWriter(output, storage) as writer:
        for path in files:
            for topic, msgtype, offers, timestamp, data in storage_records(path):
                if msgtype is None:
                    continue
                if topic not in kept:
                    writer.add_topic(topic, msgtype, offers or None)
                    kept[topic] = 0
                writer.write(topic, timestamp, data)
                kept[topic] += 1
    if not kept:
        raise BagError(f'{bag}: no complete message could be recovered')
    return kept
