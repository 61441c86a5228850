# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Checking a rosbag2 bag's ``metadata.yaml`` before anything reads it.

rosbags reads the fields it needs without checking their types, so a damaged file used to end
later, far from its cause: a ``message_count`` that is not a number raised a TypeError when
the counts were summed. :func:`check_metadata` reads the file as plain YAML (a tag that would
build a Python object is refused) and checks every field rosbag2 v4 to v9 writes and the tools
read. Each fault is one :class:`~shaker_twin.bags.errors.BagError` that names the file and
the field, by its path in the file (``topics_with_message_count[2].message_count``).
"""

from pathlib import Path
from typing import Any

import yaml

from shaker_twin.bags.errors import BagError

#: The metadata versions rosbag2 has written that the tools read (Jazzy writes 9).
VERSIONS = range(1, 10)
#: The storage plugins the tools read.
STORAGES = ('mcap', 'sqlite3')
ROOT = 'rosbag2_bagfile_information'


class _Fields:
    """Checks fields of one mapping, naming each by its path."""

    def __init__(self, path: Path, where: str, mapping: Any):
        self.path, self.where = path, where
        if not isinstance(mapping, dict):
            self.fail('', f'must be a mapping, got {_shown(mapping)}')
        self.mapping = mapping

    def name(self, key: str) -> str:
        return f'{self.where}.{key}' if self.where else key

    def fail(self, key: str, problem: str):
        field = self.name(key) if key else self.where or ROOT
        raise BagError(f'{self.path}: {field} {problem}')

    def get(self, key: str, required: bool = True) -> Any:
        if key not in self.mapping:
            if required:
                self.fail(key, 'is missing')
            return None
        return self.mapping[key]

    def integer(self, key: str, minimum: int | None = 0, required: bool = True) -> int | None:
        value = self.get(key, required)
        if value is None and not required:
            return None
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(key, f'must be a whole number, got {_shown(value)}')
        if minimum is not None and value < minimum:
            self.fail(key, f'must be at least {minimum}, got {value}')
        return value

    def text(self, key: str, required: bool = True) -> str | None:
        value = self.get(key, required)
        if value is None and not required:
            return None
        if not isinstance(value, str):
            self.fail(key, f'must be text, got {_shown(value)}')
        return value

    def items(self, key: str, required: bool = True) -> list:
        value = self.get(key, required)
        if value is None and not required:
            return []
        if not isinstance(value, list):
            self.fail(key, f'must be a list, got {_shown(value)}')
        return value

    def nested(self, key: str, required: bool = True) -> '_Fields | None':
        value = self.get(key, required)
        if value is None and not required:
            return None
        return _Fields(self.path, self.name(key), value)


def _shown(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + '...'


#: The QoS policies of an offer, named (rosbag2 v4-v8 as numbers, v9 as text).
_POLICIES = ('history', 'reliability', 'durability', 'liveliness')
_DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')


def _check_offers(topic_metadata: _Fields, offers: Any) -> None:
    """Check a topic's QoS offers: a list (v9), or YAML text of one (v4 to v8)."""
    key = 'offered_qos_profiles'
    if offers is None or offers == '':
        return
    if isinstance(offers, str):
        try:
            offers = yaml.safe_load(offers)
        except yaml.YAMLError as error:
            topic_metadata.fail(key, f'is not readable YAML: {getattr(error, "problem", error)}')
        if offers is None:
            return
    if not isinstance(offers, list):
        topic_metadata.fail(key, f'must be a list of offers, got {_shown(offers)}')
    for index, entry in enumerate(offers):
        offer = _Fields(topic_metadata.path, f'{topic_metadata.name(key)}[{index}]', entry)
        offer.integer('depth')
        for policy in _POLICIES:
            value = offer.get(policy, required=False)
            if value is not None and (isinstance(value, bool) or
                                      not isinstance(value, (int, str))):
                offer.fail(policy, f'must be a name or a number, got {_shown(value)}')
        for duration in _DURATIONS:
            nested = offer.nested(duration)
            assert nested is not None
            nested.integer('sec', minimum=None)
            nested.integer('nsec', minimum=None)
        if not isinstance(offer.get('avoid_ros_namespace_conventions'), bool):
            offer.fail('avoid_ros_namespace_conventions', 'must be true or false, got '
                       f'{_shown(offer.mapping["avoid_ros_namespace_conventions"])}')


def check_metadata(folder: Path) -> dict:
    """Return ``folder/metadata.yaml``'s ``rosbag2_bagfile_information``, checked field by field.

    Raises BagError naming the field that is missing or wrong.

    Checked: plain YAML; ``version`` (1 to 9); ``storage_identifier`` (mcap or sqlite3);
    ``relative_file_paths`` (text); ``duration`` and ``starting_time`` (whole nanoseconds);
    ``message_count`` (whole, and the sum of the topics'); each topic's ``name``, ``type``,
    ``serialization_format`` (text), ``offered_qos_profiles`` (a list, or YAML text of one:
    each offer's depth, policies, durations and namespace flag) and ``message_count``;
    ``compression_format`` and ``compression_mode`` (text); ``files`` (v5 on: each a path,
    times and a count); ``custom_data`` (a mapping of text) and
    ``ros_distro`` (text) where present.
    """
    path = folder / 'metadata.yaml'
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except UnicodeDecodeError as error:
        raise BagError(f'{path}: not text (byte {error.start} is not UTF-8)') from None
    except yaml.constructor.ConstructorError as error:
        raise BagError(f'{path}: not plain YAML: {error.problem} (line '
                       f'{error.problem_mark.line + 1 if error.problem_mark else "?"}); a '
                       "bag's metadata never builds objects") from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise BagError(f'{path}: not readable YAML{where}: '
                       f'{getattr(error, "problem", None) or error}') from None
    top = _Fields(path, '', document)
    info = top.nested(ROOT)
    assert info is not None
    version = info.integer('version', minimum=None)
    assert version is not None
    if version not in VERSIONS:
        info.fail('version', f'is {version}; the tools read rosbag2 metadata versions '
                  f'{VERSIONS.start} to {VERSIONS.stop - 1}')
    storage = info.text('storage_identifier')
    if storage not in STORAGES:
        info.fail('storage_identifier', f'is {storage!r}; the tools read '
                  + ' and '.join(STORAGES))
    files = info.items('relative_file_paths')
    for index, name in enumerate(files):
        if not isinstance(name, str) or not name:
            info.fail(f'relative_file_paths[{index}]', f'must be a file name, got {_shown(name)}')
    for key, inner in (('duration', 'nanoseconds'), ('starting_time', 'nanoseconds_since_epoch')):
        nested = info.nested(key)
        assert nested is not None
        nested.integer(inner)
    total = info.integer('message_count')
    counted = 0
    for index, entry in enumerate(info.items('topics_with_message_count')):
        topic = _Fields(path, f'{ROOT}.topics_with_message_count[{index}]', entry)
        counted += topic.integer('message_count') or 0
        topic_metadata = topic.nested('topic_metadata')
        assert topic_metadata is not None
        for key in ('name', 'type', 'serialization_format'):
            topic_metadata.text(key)
        topic_metadata.text('type_description_hash', required=False)
        _check_offers(topic_metadata, topic_metadata.get('offered_qos_profiles',
                                                         required=False))
    if total != counted:
        info.fail('message_count', f'is {total}, but its topics_with_message_count sum to '
                  f'{counted}: the metadata is inconsistent')
    for key in ('compression_format', 'compression_mode', 'ros_distro'):
        info.text(key, required=False)
    for index, entry in enumerate(info.items('files', required=False)):
        file = _Fields(path, f'{ROOT}.files[{index}]', entry)
        file.text('path')
        file.integer('message_count')
        for key, inner in (('duration', 'nanoseconds'),
                           ('starting_time', 'nanoseconds_since_epoch')):
            nested = file.nested(key)
            assert nested is not None
            nested.integer(inner)
    custom = info.get('custom_data', required=False)
    if custom is not None and not (isinstance(custom, dict) and all(
            isinstance(key, str) and isinstance(value, str) for key, value in custom.items())):
        info.fail('custom_data', f'must be a mapping of text to text, got {_shown(custom)}')
    return info.mapping
