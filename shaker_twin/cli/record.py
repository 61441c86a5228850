# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``record``: write the twin's topics (or the topics named) to a rosbag2 bag.

Subscribes with ``raw=True`` and writes the serialized bytes as they arrive (rosbag2 metadata
version 9, mcap by default, sqlite3 on request, optional zstd). Each message is stamped with its
own receive time, as rosbag2 in Jazzy records it: the middleware's reception stamp of each
message taken (system time), or the node clock at its reception under ``use_sim_time``; the
stamps of a topic are strictly increasing. The subscriptions belong to a hidden node,
``_recorder_reader``, that no executor spins: every 10 ms the recorder takes what each holds
(its history keeps ten seconds of a 1 kHz stream), instead of a callback for each message.
Each topic's type is found on the graph and its publishers' QoS offers are recorded; the
subscription adapts to them as rosbag2 does (reliable when every publisher is,
else best effort; transient local when every publisher is, so a latched message such as
``/tf_static``'s is recorded). A type that rosbags' Jazzy store does not know is registered
from its ``.msg`` definition, found in the ament index or in a ``--msg-dir``; what still cannot
be recorded is named once, and the rest goes on. Topics that appear later are picked up; once
every topic asked for is matched, ``record`` says so on one line (``bringup`` waits for it).

When the twin's trays are recorded, the bag also gets their static frames on ``/tf_static``
(``machine_frame`` -> ``<tray>_tray``), made from the geometry the recorded kinematics node
reports through its parameter service (:class:`TwinFrames`): viewers such as Foxglove place the
machine from the bag alone, and this needs no tf2_msgs here.

``--max-bag-size`` and ``--max-bag-duration`` split the bag into files as rosbag2 does (one
``metadata.yaml`` listing them; :class:`~shaker_twin.bags.writer.BagWriter`), between two
messages: none is lost at a boundary. ``--chunk-compression`` compresses an mcap bag's chunks
(zstd or lz4), ``--compress`` each message (zstd). ``--qos-profile-overrides-path`` gives
named topics a subscription QoS of the user's (rosbag2's YAML format).

Ctrl-C, SIGTERM or the end of ``--duration`` takes what is still queued, then closes the bag, so
it is complete and valid. What never reached the bag is counted from the publishers' sequence
numbers (:mod:`shaker_twin.bags.sequence`) and reported per topic at the end, with exit code 1;
for the twin's own topics, an output topic with fewer messages than the crank topic is reported
too.
"""

import argparse
import os
from pathlib import Path
import re
import struct
import sys
import time
from typing import Sequence

import rclpy
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import parameter_value_to_python
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import QoSProfile
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.task import Future
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import get_types_from_msg

from shaker_twin import topics
from shaker_twin.bags.cdr import CRANK_JOINT, is_plain_cdr_le, joint_state_sample
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.qos_overrides import load_qos_overrides
from shaker_twin.bags.sequence import SequenceGaps, STAMP_JUMP_NS, StampMatcher
from shaker_twin.bags.writer import BagWriter, CHUNK_COMPRESSIONS, TYPESTORE
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (CommandParser, duration, existing_file, existing_folder,
                                     new_path, number, regex, split_ros_args)
from shaker_twin.cli.terminal import LiveBlock
from shaker_twin.model.errors import GeometryError
from shaker_twin.model.mechanism.crank_stream import FIT_START_SAMPLES
from shaker_twin.model.mechanism.geometry import GEOMETRY_PARAMETERS, TRAYS
from shaker_twin.nodes.messages import message_class
from shaker_twin.nodes.qos import (adapted_qos, RECORDER_DEPTH, use_twin_discovery,
                                   with_overrides)
from shaker_twin.nodes.queued import polled_node, polled_subscription, take_queued_with_info
from shaker_twin.nodes.spin import new_executor
from shaker_twin.parameters.machine import FRAME_PARAMETERS, static_frames
from shaker_twin.process import (EXIT_CHECK_FAILED, EXIT_OK, pin_mmap_threshold,
                                 RECORD_READY_LINE, release_free_heap, StopRequest)

PROG = 'record'
#: The twin's own topics, recorded when none are named.
TWIN_TOPICS = list(topics.TWIN)
#: How often the graph is looked at for topics not recorded yet [s].
DISCOVERY_PERIOD_S = 0.2
#: ... and once every topic is recorded, for publishers that come and go (a respawned node, a
#: second publisher, which stops the loss count) [s]: the graph query is not free.
SETTLED_DISCOVERY_PERIOD_S = 2.0
#: The line ``record`` prints once every topic asked for is matched (supervisors wait for it).
READY_LINE = RECORD_READY_LINE
#: The header stamp of a serialized stamped message (after the encapsulation header).
_STAMP = struct.Struct('<iI')
#: Longest the stop spends taking what is still queued [s].
FINAL_DRAIN_S = 8.0
#: How often the subscriptions are read [s] (at most: the executor's work wakes it sooner).
#: Their histories hold ten seconds of a 1 kHz stream; a look every 10 ms takes ten messages of
#: each, where a callback a message cost the recorder half as much CPU again.
POLL_PERIOD_S = 0.01
#: Most messages taken from one subscription in one look, so one topic cannot hold up the rest.
POLL_LIMIT = 1000
#: Longest a message is taken to have waited in its history, under use_sim_time [s]: its
#: stamp is the node clock's now less that wait (the reception stamp is system time).
MAX_WAIT_S = 1.0
#: The smallest file --max-bag-size may ask for [bytes]: below it a file holds a few messages.
MIN_FILE_BYTES = 4096
#: How often the recorder gives its free heap pages back to the system [s]
#: (:func:`shaker_twin.process.release_free_heap`; an hour's second half grew +1.0 % without,
#: +0.0 % with it: RELIABILITY.md, runs 20 and 21).
HEAP_RELEASE_PERIOD_S = 30.0


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Record topics to a rosbag2 bag; '
                           "with no topics named, the twin's own.")
    parser.add_argument('topics', nargs='*', metavar='TOPIC')
    parser.add_argument('-e', '--regex', type=regex, metavar='REGEX',
                        help='also record every topic this regular expression matches (search), '
                        'as it appears; with no TOPIC, only those')
    parser.add_argument('-x', '--exclude', type=regex, metavar='REGEX',
                        help='leave out every topic this regular expression matches (search)')
    parser.add_argument('-o', '--output', required=True, metavar='DIR', type=new_path,
                        help='new bag folder')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--duration', type=duration(), metavar='SECONDS',
                        help='stop after this many seconds (default: until Ctrl-C or SIGTERM)')
    compression = parser.add_mutually_exclusive_group()
    compression.add_argument('--compress', action='store_true', help='zstd per message')
    compression.add_argument('--chunk-compression', choices=CHUNK_COMPRESSIONS,
                             help="compress an mcap bag's chunks (rosbag2's zstd_fast and "
                             'zstd_small storage presets compress this way)')
    parser.add_argument('--max-bag-size', type=number(MIN_FILE_BYTES, integer=True),
                        metavar='BYTES',
                        help='start a new file of the bag before one would hold more than this '
                        'many bytes of messages (before compression), as ros2 bag record does')
    parser.add_argument('--max-bag-duration', type=duration(), metavar='SECONDS',
                        help='start a new file of the bag when one spans this many seconds')
    parser.add_argument('--qos-profile-overrides-path', type=existing_file, metavar='FILE',
                        help="QoS to subscribe named topics with, in rosbag2's YAML format "
                        '(docs/bags.md)')
    parser.add_argument('--msg-dir', action='append', default=[], metavar='DIR',
                        type=existing_folder,
                        help='a folder of .msg definitions (PKG/msg/NAME.msg or NAME.msg) for '
                        'types rosbags does not know; the ament index is searched too')
    return parser


def _time(duration) -> QosTime:
    sec, nsec = divmod(duration.nanoseconds, 1_000_000_000)
    return QosTime(sec=sec, nsec=nsec)


def _offer(profile: QoSProfile) -> Qos:
    """Return an rclpy QoS profile as the rosbags Qos recorded in the metadata."""
    return Qos(QosHistory(profile.history.value), profile.depth,
               QosReliability(profile.reliability.value),
               QosDurability(profile.durability.value), _time(profile.deadline),
               _time(profile.lifespan), QosLiveliness(profile.liveliness.value),
               _time(profile.liveliness_lease_duration), False)


def find_definition(msgtype: str, folders: Sequence[str | os.PathLike]) -> str | None:
    """Return the ``.msg`` text of ``msgtype`` (``pkg/msg/Name``) from ``folders`` or the index."""
    package, _, name = msgtype.split('/')
    candidates = [Path(folder) / package / 'msg' / f'{name}.msg' for folder in folders]
    candidates += [Path(folder) / f'{name}.msg' for folder in folders]
    try:
        from ament_index_python.packages import (get_package_share_directory,
                                                 PackageNotFoundError)
        try:
            candidates.append(Path(get_package_share_directory(package)) / 'msg' / f'{name}.msg')
        except (PackageNotFoundError, ValueError, OSError):
            pass   # not in the index, or no index at all (AMENT_PREFIX_PATH unset)
    except ImportError:
        pass
    for candidate in candidates:
        if candidate.is_file():
            return candidate.read_text(encoding='utf-8')
    return None


def register_type(msgtype: str, folders: Sequence[str | os.PathLike]) -> None:
    """Make rosbags' store know ``msgtype`` and the types it uses, from ``.msg`` definitions.

    Raises LookupError naming the first type whose definition is found nowhere.
    """
    missing, found = [msgtype], {}
    while missing:
        name = missing.pop()
        if name in TYPESTORE.types or name in found:
            continue
        text = find_definition(name, folders)
        if text is None:
            raise LookupError(f'no .msg definition of {name} in the ament index or a --msg-dir')
        types = get_types_from_msg(text, name)
        found.update(types)
        for _constants, fields in types.values():
            missing += [used for _field, kind in fields for used in _type_names(kind)]
    TYPESTORE.register(found)


def _type_names(kind) -> list[str]:
    """Return the message types a field's type description names (nested in arrays too)."""
    if isinstance(kind, str):
        return [kind] if '/' in kind else []
    if isinstance(kind, tuple):
        return [name for part in kind for name in _type_names(part)]
    return []


class Recorder:
    """Subscribes to the topics as they appear and writes what arrives."""

    def __init__(self, node: Node, writer: BagWriter, names: list[str],
                 msg_dirs: Sequence[str] = (), pattern: re.Pattern[str] | None = None,
                 exclude: re.Pattern[str] | None = None,
                 qos_overrides: dict[str, dict] | None = None):
        """Record ``names``, and every topic ``pattern`` matches, but none ``exclude`` does.

        ``qos_overrides``: the QoS to subscribe some topics with, as
        :func:`~shaker_twin.bags.qos_overrides.load_qos_overrides` reads them.
        """
        self.node = node
        self.writer = writer
        self.msg_dirs = list(msg_dirs)
        self._namespace = node.get_namespace().rstrip('/')
        self._pattern, self._exclude = pattern, exclude
        self._qos_overrides = {self.resolved(topic): override
                               for topic, override in (qos_overrides or {}).items()}
        self.wanted = {self.resolved(topic) for topic in names
                       if not (exclude and exclude.search(self.resolved(topic)))}
        self.counts: dict[str, int] = {}
        self.gaps: dict[str, SequenceGaps] = {}
        self.seen: set[str] = set()
        #: Topics that cannot be recorded, with why (named once, when found).
        self.refused: dict[str, str] = {}
        #: The subscriptions, on a node no executor spins (:meth:`poll` reads them): a callback
        #: a message cost half as much CPU again, and the EventsExecutor's queue of one event
        #: per message grew without bound when the recorder fell behind.
        self._reader = polled_node(node, f'{node.get_name()}_reader')
        self._subscriptions: dict[str, Subscription] = {}
        self._last_stamp: dict[str, int] = {}
        #: added to every stamp: the sum of the clock's jumps back, so the bag's time runs on
        self._clock_offset = 0
        self._newest_clock: int | None = None
        # the twin's outputs against its crank samples, by stamp (when both are recorded)
        self._crank = self.resolved(topics.CRANK)
        #: whether the crank is an encoder's position only, from its first message (None: no
        #: message yet): the kinematics' speed fit then starts with samples it has no output for
        self._position_only: bool | None = None
        self.matchers = {self.resolved(topic): StampMatcher() for topic in topics.OUTPUTS
                         if self.resolved(topic) in self.wanted} \
            if self._crank in self.wanted else {}
        # the middleware's reception stamps are system time: usable unless the node's clock
        # is another (use_sim_time)
        self._reception_stamps = node.get_clock().clock_type == ClockType.SYSTEM_TIME and \
            not node.get_parameter('use_sim_time').value

    def resolved(self, topic: str) -> str:
        """Return ``topic`` resolved in the recorder's namespace."""
        return topic if topic.startswith('/') else f'{self._namespace}/{topic}'

    def _refuse(self, topic: str, why: str) -> None:
        self.seen.add(topic)
        self.refused[topic] = why
        self.node.get_logger().error(f'cannot record {topic}: {why}')

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic in self._subscriptions:
                self.gaps[topic].publishers_seen(self.node.count_publishers(topic))
            if topic in self.seen:
                continue
            if topic not in self.wanted:
                if not (self._pattern and self._pattern.search(topic)) or (
                        self._exclude and self._exclude.search(topic)):
                    continue
                self.wanted.add(topic)     # matched by --regex: recorded from now on
            offers = self.node.get_publishers_info_by_topic(topic)
            if not offers:
                continue
            msgtype = types[0]
            try:
                subscribed_class = message_class(msgtype)
                if msgtype not in TYPESTORE.types:
                    register_type(msgtype, self.msg_dirs)
            except LookupError as error:
                self._refuse(topic, error.args[0])
                continue
            profiles = [info.qos_profile for info in offers]
            qos = adapted_qos(profiles, RECORDER_DEPTH)
            if topic in self._qos_overrides:
                qos = with_overrides(qos, self._qos_overrides[topic])
            try:
                self.writer.add_topic(topic, msgtype, [_offer(p) for p in profiles])
            except Exception as error:  # noqa: B902 - rosbags refuses a definition many ways
                self._refuse(topic, f'rosbags cannot describe {msgtype}: {error}')
                continue
            self.counts[topic] = 0
            self.gaps[topic] = SequenceGaps()
            self.gaps[topic].publishers_seen(len(offers))
            self.seen.add(topic)
            self._subscriptions[topic] = polled_subscription(self._reader, subscribed_class,
                                                             topic, qos)

    def poll(self, limit: int = POLL_LIMIT) -> int:
        """Write what every subscription holds (up to ``limit`` a topic); return how many."""
        now = self._clock_now()      # once a look: it notices a clock that went back
        wall_now = time.time_ns()
        taken = 0
        for topic, subscription in list(self._subscriptions.items()):
            for payload, info in take_queued_with_info(subscription, limit):
                taken += 1
                self._write(topic, self._stamp(info, now, wall_now), payload,
                            info.get('publication_sequence_number'))
        return taken

    def _stamp(self, info: dict, now: int, wall_now: int) -> int:
        """Return a taken message's stamp: its reception time, or the node clock's at it.

        Under use_sim_time the reception stamp (system time) says how long the message waited
        to be taken: the node clock's ``now`` less that wait (at most :data:`MAX_WAIT_S`),
        so what one look takes keeps its spacing.
        """
        if self._reception_stamps:
            return info['received_timestamp']
        waited = min(max(wall_now - info['received_timestamp'], 0), round(MAX_WAIT_S * 1e9))
        return max(now - waited, 0)     # 0: no /clock yet, as the clock itself says

    def _clock_now(self) -> int:
        """Return the node clock's now [ns]; a jump back is said once and added to the offset."""
        now = self.node.get_clock().now().nanoseconds
        newest = self._newest_clock
        if newest is not None and now < newest - STAMP_JUMP_NS:
            # a looping replay (--loop --clock) or a stepped wall clock: the bag's time runs
            # on by the jump, so its stamps keep their spacing (clamped, every message of the
            # next loop would be stamped a nanosecond after the last one's)
            self._clock_offset += newest - now
            self.node.get_logger().warning(
                f'the clock went back {(newest - now) * 1e-9:.3g} s (a looping replay, a '
                f"stepped clock): the bag's time runs on, {self._clock_offset * 1e-9:.3g} s "
                'ahead of the clock from here')
            newest = now
        self._newest_clock = now if newest is None else max(newest, now)
        return now

    def _write(self, topic: str, stamp: int, payload: bytes, number: int | None) -> None:
        # strictly increasing per topic, whatever the clocks did; a reception stamp taken
        # before a jump back of the wall clock but written after it is placed by the offset
        stamp = max(stamp + self._clock_offset, self._last_stamp.get(topic, -1) + 1)
        self._last_stamp[topic] = stamp
        self.writer.write(topic, stamp, payload)
        self.counts[topic] += 1
        self.gaps[topic].take(number)
        if self.matchers and is_plain_cdr_le(payload) and len(payload) >= 12 and (
                topic == self._crank or topic in self.matchers):
            sample = _STAMP.unpack_from(payload, 4)
            sample_ns = sample[0] * 1_000_000_000 + sample[1]
            if topic == self._crank:
                if self._position_only is None:
                    self._position_only = _position_only(payload)
                    for matcher in self.matchers.values():
                        matcher.fit_samples = FIT_START_SAMPLES if self._position_only else 0
                for matcher in self.matchers.values():
                    matcher.crank(sample_ns)
            else:
                self.matchers[topic].output(sample_ns)

    def drain(self, seconds: float = FINAL_DRAIN_S) -> None:
        """Take everything still queued on every subscription (bounded by ``seconds``)."""
        deadline = time.monotonic() + seconds
        while self.poll() and time.monotonic() < deadline:
            pass

    def matched(self) -> bool:
        """Tell whether every wanted topic is subscribed and matched to a publisher."""
        return not self.missing() and all(
            subscription.get_publisher_count() > 0
            for subscription in self._subscriptions.values())

    def missing(self) -> list[str]:
        """Return the wanted topics not seen yet."""
        return sorted(self.wanted - self.seen)

    def losses(self) -> list[str]:
        """Return, per topic, what never reached the bag: sequence gaps, unmatched outputs."""
        lines = [f'{topic}: {gaps.lost} messages never reached the bag (gaps in the '
                 "publisher's sequence numbers)" for topic, gaps in sorted(self.gaps.items())
                 if gaps.countable and gaps.lost]
        for matcher in self.matchers.values():
            matcher.finish()
        lines += [f'{topic}: no message for {matcher.missing} crank samples inside its span'
                  for topic, matcher in self.matchers.items() if matcher.missing]
        return lines

    def unmatched_at_ends(self) -> list[str]:
        """Return the output topics that lack messages for crank samples at the ends.

        Before a topic's first message and after its last: the recorder started or stopped
        while the twin ran, which is not a loss by itself (bringup, which holds the crank and
        stops in order, counts it as one). Call after :meth:`losses`.
        """
        return [f'{topic}: no message for {matcher.at_ends} crank samples before its first or '
                'after its last' for topic, matcher in self.matchers.items()
                if matcher.at_ends]

    def close(self) -> None:
        """Stop receiving."""
        for subscription in self._subscriptions.values():
            self._reader.destroy_subscription(subscription)
        self._subscriptions.clear()
        self._reader.destroy_node()


class TwinFrames:
    """Writes the recorded twin's static frames to ``/tf_static``, once.

    They are made from the parameters of the kinematics node that publishes the tray poses
    being recorded (asked through its parameter service), so the bag places the machine it
    holds, whatever geometry that node was given; and they need no tf2_msgs on this machine.
    """

    #: What is asked of the kinematics node.
    NAMES = [spec.name for spec in GEOMETRY_PARAMETERS] + list(FRAME_PARAMETERS)

    def __init__(self, recorder: Recorder):
        self._recorder = recorder
        node = recorder.node
        self._pose_topic = recorder.resolved(topics.tray(TRAYS[0], 'pose'))
        #: Whether there is anything to do: the twin's trays recorded, /tf_static not live.
        self.wanted = (self._pose_topic in recorder.wanted
                       and topics.TF_STATIC not in recorder.wanted)
        self.written = False
        #: Why the frames could not be written, if they could not.
        self.problem = ''
        self._node = node
        self._client: AsyncParameterClient | None = None
        self._future: Future | None = None
        self._publisher = ''

    def poll(self) -> None:
        """Ask once the kinematics node is found; write once it has answered."""
        if not self.wanted or self.written or self.problem:
            return
        if self._client is None:
            # a publisher is seen before its node's name is (_NODE_NAME_UNKNOWN_)
            publishers = [info for info in
                          self._node.get_publishers_info_by_topic(self._pose_topic)
                          if not info.node_name.startswith('_')]
            if not publishers:
                return
            namespace = publishers[0].node_namespace.rstrip('/')
            self._publisher = f'{namespace}/{publishers[0].node_name}'
            self._client = AsyncParameterClient(self._node, self._publisher)
        if self._future is None:
            if self._client.services_are_ready():
                self._future = self._client.get_parameters(self.NAMES)
            return
        if not self._future.done():
            return
        response = self._future.result()
        if response is None or len(response.values) != len(self.NAMES):
            self.problem = 'the kinematics node did not report its geometry'
            return
        values = dict(zip(self.NAMES, (parameter_value_to_python(v) for v in response.values)))
        if None in values.values():
            self.problem = (f'{self._publisher}, which publishes {self._pose_topic}, has no '
                            'geometry parameters (not a kinematics node)')
            return
        try:
            frames = static_frames(values)
        except (GeometryError, KeyError, TypeError, ValueError) as error:
            self.problem = f'its reported geometry gives no frames: {error}'
            return
        self._recorder.writer.write_static_frames(frames,
                                                  self._node.get_clock().now().nanoseconds)
        self.written = True


def _position_only(payload: bytes) -> bool:
    """Tell whether a crank message is an encoder's position without a velocity."""
    try:
        _, found, position, velocity = joint_state_sample(payload, CRANK_JOINT)
    except BagError:
        return False
    return found and position is not None and velocity is None


def _size(path) -> int:
    return sum(os.path.getsize(os.path.join(root, name))
               for root, _, names in os.walk(path) for name in names)


def _main(argv: Sequence[str] | None) -> int:
    own, ros_args = split_ros_args(argv)
    parser = _parser()
    args = parser.parse_args(own)
    if args.chunk_compression and args.storage != 'mcap':
        parser.error(f'argument --chunk-compression: is for mcap bags, not {args.storage}')
    qos_overrides = load_qos_overrides(args.qos_profile_overrides_path) \
        if args.qos_profile_overrides_path else {}
    stop = StopRequest()
    # before the first large block: its buffers are mapped and unmapped, never kept
    pin_mmap_threshold()
    # --ros-args: a namespace moves the twin's topics it records; use_sim_time, remaps, logs.
    # rclpy first: --ros-args it refuses leave no empty bag behind
    own_profiles = use_twin_discovery(['record'])
    rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    try:
        writer = BagWriter(args.output, args.storage, args.compress, args.chunk_compression,
                           args.max_bag_size, None if args.max_bag_duration is None
                           else round(args.max_bag_duration * 1e9))
    except BaseException:
        rclpy.try_shutdown()
        raise
    screen = LiveBlock()
    try:
        node = Node('recorder')
        if own_profiles:
            node.get_logger().info(own_profiles)
        names = args.topics or ([] if args.regex else TWIN_TOPICS)
        recorder = Recorder(node, writer, names, args.msg_dir, args.regex, args.exclude,
                            qos_overrides)
        frames = TwinFrames(recorder)
        executor = new_executor()
        executor.add_node(node)
        started = time.monotonic()
        next_discovery = next_status = started
        next_release = started + HEAP_RELEASE_PERIOD_S
        ready = False
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - started >= args.duration:
                break
            if now >= next_discovery:
                recorder.discover()
                next_discovery = now + (DISCOVERY_PERIOD_S if recorder.missing()
                                        else SETTLED_DISCOVERY_PERIOD_S)
            frames.poll()
            if not ready and recorder.matched():
                ready = True
                screen.log(f'{PROG}: {READY_LINE} ({len(recorder.counts)} topics)')
            if now >= next_status:
                total = sum(recorder.counts.values())
                screen.show([f'{PROG}: {args.output}  {now - started:6.1f} s  {total} messages '
                             f'on {len(recorder.counts)} topics  {_size(args.output) / 1e6:.1f} '
                             f'MB' + (f'  waiting for {len(recorder.missing())} topics'
                                      if recorder.missing() else '')])
                next_status = now + 1.0
            if now >= next_release:
                release_free_heap()
                next_release = now + HEAP_RELEASE_PERIOD_S
            recorder.poll()
            executor.spin_once(timeout_sec=POLL_PERIOD_S)
        recorder.drain()
        executor.remove_node(node)
        recorder.close()
        node.destroy_node()
    finally:
        writer.close()
        rclpy.try_shutdown()
        screen.close()
    why = f'{stop.signal_name} received; ' if stop.signal_name else ''
    files = f' ({len(writer.files)} files)' if writer.split else ''
    print(f'{PROG}: {why}wrote {args.output}{files}: ' + ', '.join(
        f'{topic} {count}' for topic, count in sorted(recorder.counts.items())))
    if frames.wanted and not frames.written:
        print(f'{PROG}: no {topics.TF_STATIC} in the bag: '
              + (frames.problem or 'the kinematics node never answered'))
    if recorder.missing():
        print(f'{PROG}: never seen: {", ".join(recorder.missing())}')
    for topic, why in sorted(recorder.refused.items()):
        print(f'{PROG}: not recorded: {topic}: {why}')
    losses = recorder.losses()
    for line in losses:
        print(f'{PROG}: lost: {line}')
    for line in recorder.unmatched_at_ends():
        print(f'{PROG}: unmatched at the ends: {line}')
    return EXIT_CHECK_FAILED if losses else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``record``; see ``record --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
