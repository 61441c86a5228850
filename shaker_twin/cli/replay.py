# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``replay``: play a bag back onto its topics with its timing, like ``ros2 bag play``.

Publishes each message's stored bytes as they are (so payloads with trailing bytes go out
unchanged), at the recorded receive times scaled by ``--rate``, each topic with the QoS its
publishers offered when it was recorded (reliable if every offer was, durability likewise).
``--clock`` publishes ``/clock`` with the bag time of every message played (at most every
millisecond of bag time), so nodes run with ``use_sim_time`` follow the bag; with ``--loop``
the bag starts again, and bag time with it. A progress bar (bag time played / total) shows on a
terminal. Ctrl-C or SIGTERM stops at once, exit code 0.
"""

import argparse
import sys
import time
from typing import Sequence

import rclpy
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import QosDurability, QosReliability
from rosgraph_msgs.msg import Clock

from shaker_twin.bags.errors import BagError
from shaker_twin.bags.reader import Bag
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import CommandParser, non_negative, positive, split_ros_args, warn
from shaker_twin.cli.terminal import LiveBlock, progress_bar
from shaker_twin.nodes.messages import message_class
from shaker_twin.process import EXIT_OK, StopRequest

PROG = 'replay'
CLOCK_PERIOD_NS = 1_000_000
#: How long replay waits, by default, before the first message, for discovery [s].
DISCOVERY_DELAY_S = 0.5
#: Fastest playback asked for: a thousand times the recorded speed.
MAX_RATE = 1000.0


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Play a bag back onto its topics '
                           'with its timing.')
    parser.add_argument('bag')
    parser.add_argument('--rate', type=positive(MAX_RATE), default=1.0, metavar='FACTOR',
                        help='playback speed (2: twice as fast)')
    parser.add_argument('--clock', action='store_true', help='publish /clock with bag time')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    parser.add_argument('--delay', type=non_negative(3600.0), default=DISCOVERY_DELAY_S,
                        metavar='SECONDS',
                        help='wait this long before playing, for subscribers to discover the '
                        f'publishers (default {DISCOVERY_DELAY_S:g}; more on a busy machine)')
    return parser


def _qos(connection) -> QoSProfile:
    offers = connection.ext.offered_qos_profiles if hasattr(connection.ext,
                                                            'offered_qos_profiles') else []
    reliable = bool(offers) and all(o.reliability == QosReliability.RELIABLE for o in offers)
    latched = bool(offers) and all(o.durability == QosDurability.TRANSIENT_LOCAL for o in offers)
    depth = max([o.depth for o in offers] + [100])   # rclpy does not report history depth
    return QoSProfile(depth=depth, reliability=ReliabilityPolicy.RELIABLE if reliable or not
                      offers else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched
                      else DurabilityPolicy.VOLATILE)


def _main(argv: Sequence[str] | None) -> int:
    own, ros_args = split_ros_args(argv)
    args = _parser().parse_args(own)
    reader = Bag(args.bag)
    connections = [c for c in reader.connections if not args.topics or c.topic in args.topics]
    if not connections:
        reader.close()
        known = ', '.join(sorted({c.topic for c in reader.connections}))
        raise BagError(f'{args.bag}: none of the topics asked for is in the bag; it has {known}')
    classes = {}
    for connection in connections:
        try:
            classes[connection.topic] = message_class(connection.msgtype)
        except LookupError:
            if args.topics:
                reader.close()
                raise BagError(f'{args.bag}: topic {connection.topic} is {connection.msgtype}, '
                               'which is not installed here; leave it out of --topics') from None
            # as ros2 bag play does: a topic whose type is not here is left out, said once
            # (a bag's /tf_static on a machine without tf2_msgs)
            warn(PROG, f'not replaying {connection.topic}: {connection.msgtype} is not '
                 'installed here')
    connections = [c for c in connections if c.topic in classes]
    if not connections:
        reader.close()
        raise BagError(f'{args.bag}: no topic of the bag has its message type installed here')
    stop = StopRequest()
    # --ros-args: remaps of the bag's topics, a namespace for its node, log levels
    rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    screen = LiveBlock()
    played = 0
    try:
        node = Node('replay')
        publishers = {c.topic: node.create_publisher(classes[c.topic], c.topic, _qos(c))
                      for c in connections}
        clock = node.create_publisher(Clock, '/clock', 10) if args.clock else None
        start_ns, total = reader.start_time, (reader.end_time - reader.start_time) * 1e-9
        # a volatile topic's messages published before a subscriber has matched are not its
        stop.wait(args.delay)
        while not stop.is_set():
            wall_start = time.monotonic()
            last_clock = -CLOCK_PERIOD_NS
            next_bar = wall_start
            for connection, timestamp, data in reader.raw_messages(connections):
                due = wall_start + (timestamp - start_ns) * 1e-9 / args.rate
                # a stop wakes the wait at once, however far off the next message is; a message
                # already due costs only the flag's check
                wait = due - time.monotonic()
                if (wait > 0 and stop.wait(wait)) or stop.is_set():
                    break
                if clock is not None and timestamp - last_clock >= CLOCK_PERIOD_NS:
                    sec, nanosec = divmod(timestamp, 1_000_000_000)
                    message = Clock()
                    message.clock.sec, message.clock.nanosec = sec, nanosec
                    clock.publish(message)
                    last_clock = timestamp
                publishers[connection.topic].publish(bytes(data))
                played += 1
                now = time.monotonic()
                if now >= next_bar:
                    screen.show([progress_bar(PROG, (timestamp - start_ns) * 1e-9, total)])
                    next_bar = now + 0.5
            if not args.loop:
                break
        if not stop.is_set():
            screen.show([progress_bar(PROG, total, total)])
        node.destroy_node()
    finally:
        reader.close()
        rclpy.try_shutdown()
        screen.close()
    why = f'{stop.signal_name} received; ' if stop.signal_name else ''
    print(f'{PROG}: {why}played {played} messages on {len(connections)} topics')
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``replay``; see ``replay --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
