# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``record``: write the twin's topics (or the topics named) to a rosbag2 bag.

Subscribes with ``raw=True`` and writes the serialized bytes as they arrive (rosbag2 metadata
version 9, mcap by default, sqlite3 on request, optional zstd), stamped with the receive time
on the node clock. Each topic's type is found on the graph and its publishers' QoS offers are
recorded; the subscription adapts to them (reliable when every publisher is, else best effort),
as rosbag2 does. Topics that appear later are picked up. Ctrl-C, SIGTERM or the end of
``--duration`` closes the bag, so it is complete and valid.
"""

import argparse
import math
import os
import sys
import time
from typing import Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)

from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.common import EXIT_OK, run_command, StopRequest
from shaker_twin.cli.terminal import LiveBlock
from shaker_twin.nodes.messages import message_class
from shaker_twin.nodes.qos import CRANK_STREAM, OUTPUT_STREAMS, RECORDER_DEPTH
from shaker_twin.nodes.queued import take_queued

PROG = 'record'
#: The twin's own topics, recorded when none are named.
TWIN_TOPICS = [CRANK_STREAM, *OUTPUT_STREAMS, 'linkage/markers', '/diagnostics']
DISCOVERY_PERIOD_S = 0.5


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog=PROG, description='Record topics to a rosbag2 bag; '
                                     "with no topics named, the twin's own.")
    parser.add_argument('topics', nargs='*', metavar='TOPIC')
    parser.add_argument('-o', '--output', required=True, metavar='DIR', help='new bag folder')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--duration', type=float, metavar='SECONDS',
                        help='stop after this many seconds (default: until Ctrl-C or SIGTERM)')
    parser.add_argument('--compress', action='store_true', help='zstd per message')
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


class Recorder:
    """Subscribes to the topics as they appear and writes what arrives."""

    def __init__(self, node: Node, writer: BagWriter, topics: list[str]):
        self.node = node
        self.writer = writer
        self.wanted = {self._resolve(topic) for topic in topics}
        self.counts: dict[str, int] = {}
        self.seen: set[str] = set()
        self._subscriptions = {}

    def _resolve(self, topic: str) -> str:
        if topic.startswith('/'):
            return topic
        namespace = self.node.get_namespace().rstrip('/')
        return f'{namespace}/{topic}'

    def discover(self) -> None:
        """Subscribe to every wanted topic that now has a publisher."""
        for topic, types in self.node.get_topic_names_and_types():
            if topic not in self.wanted or topic in self.seen:
                continue
            offers = self.node.get_publishers_info_by_topic(topic)
            if not offers:
                continue
            msgtype = types[0]
            try:
                subscribed_class = message_class(msgtype)
            except LookupError as error:
                self.seen.add(topic)
                self.node.get_logger().error(f'cannot record {topic}: {error.args[0]}')
                continue
            profiles = [info.qos_profile for info in offers]
            reliable = all(p.reliability == ReliabilityPolicy.RELIABLE for p in profiles)
            qos = QoSProfile(depth=RECORDER_DEPTH, reliability=ReliabilityPolicy.RELIABLE
                             if reliable else ReliabilityPolicy.BEST_EFFORT)
            self.writer.add_topic(topic, msgtype, [_offer(p) for p in profiles])
            self.counts[topic] = 0
            self.seen.add(topic)
            self._subscriptions[topic] = self.node.create_subscription(
                subscribed_class, topic, lambda data, topic=topic: self._on_message(topic, data),
                qos, raw=True)

    def _on_message(self, topic: str, data: bytes) -> None:
        clock = self.node.get_clock()
        for taken in (data, *take_queued(self._subscriptions[topic], 500)):
            self.writer.write(topic, clock.now().nanoseconds, taken)
            self.counts[topic] += 1

    def missing(self) -> list[str]:
        """Return the wanted topics not seen yet."""
        return sorted(self.wanted - self.seen)

    def close(self) -> None:
        """Stop receiving."""
        for subscription in self._subscriptions.values():
            self.node.destroy_subscription(subscription)
        self._subscriptions.clear()


def _size(path) -> int:
    return sum(os.path.getsize(os.path.join(root, name))
               for root, _, names in os.walk(path) for name in names)


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        _parser().error(f'--duration must be a positive number of seconds, got {args.duration}')
    stop = StopRequest()
    writer = BagWriter(args.output, args.storage, args.compress)
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    screen = LiveBlock()
    try:
        node = Node('recorder')
        recorder = Recorder(node, writer, args.topics or TWIN_TOPICS)
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        started = time.monotonic()
        next_discovery = next_status = started
        while not stop.is_set():
            now = time.monotonic()
            if args.duration is not None and now - started >= args.duration:
                break
            if now >= next_discovery and recorder.missing():
                recorder.discover()
                next_discovery = now + DISCOVERY_PERIOD_S
            if now >= next_status:
                total = sum(recorder.counts.values())
                screen.show([f'{PROG}: {args.output}  {now - started:6.1f} s  {total} messages '
                             f'on {len(recorder.counts)} topics  {_size(args.output) / 1e6:.1f} '
                             f'MB' + (f'  waiting for {len(recorder.missing())} topics'
                                      if recorder.missing() else '')])
                next_status = now + 1.0
            executor.spin_once(timeout_sec=0.02)
        recorder.close()
        node.destroy_node()
    finally:
        writer.close()
        rclpy.try_shutdown()
        screen.close()
    why = f'{stop.signal_name} received; ' if stop.signal_name else ''
    print(f'{PROG}: {why}wrote {args.output}: ' + ', '.join(
        f'{topic} {count}' for topic, count in sorted(recorder.counts.items())))
    if recorder.missing():
        print(f'{PROG}: never seen: {", ".join(recorder.missing())}')
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``record``; see ``record --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
