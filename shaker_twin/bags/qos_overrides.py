# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""QoS overrides files, in rosbag2's format (``--qos-profile-overrides-path``).

A mapping of topic names to the policies ``record`` subscribes, or ``replay`` publishes,
that topic with, in place of the ones it would choose::

    /trays/upper/accel:
      reliability: best_effort
      history: keep_last
      depth: 100
    /tf_static:
      durability: transient_local
      deadline: {sec: 1, nsec: 0}

The keys are rosbag2's: ``history``, ``depth``, ``reliability``, ``durability``,
``deadline``, ``lifespan``, ``liveliness``, ``liveliness_lease_duration`` and
``avoid_ros_namespace_conventions``; the policies are ``ros2 topic``'s short names; a duration
gives both ``sec`` and ``nsec``. A policy not given keeps what the tool would have chosen.
Anything else (an unknown key, a policy that does not exist, a depth that is not a whole
number) is a :class:`~shaker_twin.bags.errors.BagError` naming the file, the topic and the key.

Pure: what comes back is plain data (policy names, nanoseconds), made into rclpy profiles by
:func:`shaker_twin.nodes.qos.with_overrides`.
"""

from pathlib import Path
from typing import Any

from rosbags.interfaces import QosDurability, QosHistory, QosLiveliness, QosReliability
import yaml

from shaker_twin.bags.errors import BagError

#: The policies each key takes, by their short names (``ros2 topic pub --help``).
POLICIES = {
    'history': [m.name.lower() for m in QosHistory if m != QosHistory.UNKNOWN],
    'reliability': [m.name.lower() for m in QosReliability if m != QosReliability.UNKNOWN],
    'durability': [m.name.lower() for m in QosDurability if m != QosDurability.UNKNOWN],
    # manual_by_node is deprecated and not in rclpy
    'liveliness': [m.name.lower() for m in QosLiveliness
                   if m not in (QosLiveliness.UNKNOWN, QosLiveliness.MANUAL_BY_NODE)],
}
DURATIONS = ('deadline', 'lifespan', 'liveliness_lease_duration')
KEYS = (*POLICIES, 'depth', *DURATIONS, 'avoid_ros_namespace_conventions')
#: Seconds a duration may give: rmw_time_t's are unsigned 64-bit (rosbag2's "infinite" is
#: 2147483647 s and 4294967295 ns).
MAX_SECONDS = 2**63 // 1_000_000_000


def load_qos_overrides(path: str | Path) -> dict[str, dict[str, Any]]:
    """Return a QoS overrides file as ``{topic: {key: value}}``, every value checked.

    Policies come back as their short names (``'best_effort'``), durations in nanoseconds,
    ``depth`` as a whole number, the namespace flag as a bool. Raises BagError naming the
    file, topic and key at fault.
    """
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text(encoding='utf-8'))
    except OSError as error:
        raise BagError(f'{path}: cannot read the QoS overrides: {error.strerror}') from None
    except UnicodeDecodeError as error:
        raise BagError(f'{path}: not text (byte {error.start} is not UTF-8)') from None
    except yaml.YAMLError as error:
        mark = getattr(error, 'problem_mark', None)
        where = f' at line {mark.line + 1}, column {mark.column + 1}' if mark else ''
        raise BagError(f'{path}: not readable YAML{where}: '
                       f'{getattr(error, "problem", None) or error}') from None
    if document is None:
        return {}
    if not isinstance(document, dict):
        raise BagError(f'{path}: must map topic names to QoS policies, got '
                       f'{type(document).__name__}')
    overrides = {}
    for topic, policies in document.items():
        if not isinstance(topic, str) or not topic:
            raise BagError(f'{path}: {topic!r} is not a topic name')
        if not isinstance(policies, dict):
            raise BagError(f'{path}: {topic}: must map QoS policy names to values, got '
                           f'{policies!r}')
        overrides[topic] = {key: _value(path, topic, key, value)
                            for key, value in policies.items()}
    return overrides


def _value(path: Path, topic: str, key: Any, value: Any) -> Any:
    where = f'{path}: {topic}: {key}'
    if key in POLICIES:
        if not isinstance(value, str) or value.lower() not in POLICIES[key]:
            raise BagError(f'{where}: must be one of {", ".join(POLICIES[key])}, got {value!r}')
        return value.lower()
    if key == 'depth':
        if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value < 2**31:
            raise BagError(f'{where}: must be a whole number, 0 or more, got {value!r}')
        return value
    if key in DURATIONS:
        if not isinstance(value, dict) or set(value) != {'sec', 'nsec'}:
            raise BagError(f'{where}: must give sec and nsec (and nothing else), got {value!r}')
        sec, nsec = value['sec'], value['nsec']
        for name, part, high in (('sec', sec, MAX_SECONDS), ('nsec', nsec, 2**32 - 1)):
            if isinstance(part, bool) or not isinstance(part, int) or not 0 <= part <= high:
                raise BagError(f'{where}.{name}: must be a whole number from 0 to {high}, got '
                               f'{part!r}')
        return min(sec * 1_000_000_000 + nsec, 2**63 - 1)
    if key == 'avoid_ros_namespace_conventions':
        if not isinstance(value, bool):
            raise BagError(f'{where}: must be true or false, got {value!r}')
        return value
    raise BagError(f'{path}: {topic}: unknown key {key!r}; the keys are {", ".join(KEYS)}')
