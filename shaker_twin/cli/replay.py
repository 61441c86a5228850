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

Before the first message it waits for the subscribers already running to match its publishers
(:func:`wait_for_subscribers`, at most a few seconds), so they get the bag from its first
message; ``--delay SECONDS`` waits that long instead. At the bag's end it waits (a few seconds at
most) until its reliable subscribers have acknowledged the last messages, which would otherwise
go with the process. ``--qos-profile-overrides-path`` gives
topics a QoS of the user's (rosbag2's YAML format, :mod:`shaker_twin.bags.qos_overrides`).

As ``ros2 bag play``: ``--start-offset`` and ``--playback-duration`` / ``--playback-until``
play a window of the bag; ``--exclude REGEX`` leaves topics out; ``--start-paused`` waits for
a resume. While it plays, the replay node offers rosbag2's control services (``~/pause``,
``~/resume``, ``~/toggle_paused``, ``~/is_paused``, ``~/play_next``, and, with
rosbag2_interfaces installed, ``~/set_rate`` and ``~/seek``: rosbag2_interfaces' types where
they are installed, ``std_srvs/srv/Trigger`` otherwise) and two parameters, ``rate`` and
``seek_s`` (bag-relative seconds), that set the same from ``ros2 param set``. On a terminal the
keys control it too: space pauses and resumes, the right arrow plays the next message, up and
down change the rate by 10 %. The clock is :mod:`shaker_twin.bags.playback`'s.
"""

import argparse
import sys
import threading
import time
from typing import Sequence

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosbags.interfaces import QosDurability, QosReliability
from rosgraph_msgs.msg import Clock

from shaker_twin.bags.errors import BagError
from shaker_twin.bags.playback import Playback, SEEK, STOP
from shaker_twin.bags.qos_overrides import load_qos_overrides
from shaker_twin.bags.reader import Bag
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (CommandParser, existing_file, non_negative, positive,
                                     regex, split_ros_args, warn)
from shaker_twin.cli.replay_controls import Keyboard, offer_controls
from shaker_twin.cli.terminal import LiveBlock, progress_bar
from shaker_twin.nodes.messages import message_class
from shaker_twin.nodes.qos import use_twin_discovery, with_overrides
from shaker_twin.nodes.spin import finish_node
from shaker_twin.process import EXIT_OK, StopRequest

PROG = 'replay'
CLOCK_PERIOD_NS = 1_000_000
#: How long replay waits, at most, for the subscribers already running to match its
#: publishers [s]. A process with Fast DDS's default discovery settings is found by a process
#: started after it either at once or only at its next announcement, which comes every 3 s:
#: measured, a publisher beside a waiting plain subscriber matched it after 0.05-0.08 s in
#: about half the tries and after 2.0-2.9 s in the others (BENCHMARKS.md, "discovery").
MATCH_WAIT_S = 3.3
#: How long the subscribers seen must stay as they are, every one matched, before the first
#: message [s]: the wait ends that early when every topic played has a subscriber matched.
SETTLED_S = 0.3
#: Longest the wait goes on for subscribers seen but not matched (a QoS they cannot take) [s].
UNMATCHED_WAIT_S = 6.0
#: Fastest playback asked for: a thousand times the recorded speed.
MAX_RATE = 1000.0
#: Latest bag time there is [s]: a bag's times are signed 64-bit nanoseconds since the epoch.
MAX_BAG_S = 9.2e9


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Play a bag back onto its topics '
                           'with its timing.')
    parser.add_argument('bag')
    parser.add_argument('--rate', type=positive(MAX_RATE), default=1.0, metavar='FACTOR',
                        help='playback speed (2: twice as fast)')
    parser.add_argument('--clock', action='store_true', help='publish /clock with bag time')
    parser.add_argument('--loop', action='store_true', help='start again at the end')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='only these topics')
    parser.add_argument('--exclude', type=regex, metavar='REGEX',
                        help='leave out the topics this regular expression matches (search)')
    parser.add_argument('--start-offset', type=non_negative(MAX_BAG_S), default=0.0,
                        metavar='SECONDS',
                        help='start this far into the bag')
    window = parser.add_mutually_exclusive_group()
    window.add_argument('--playback-duration', type=positive(MAX_BAG_S), metavar='SECONDS',
                        help='play this much bag time from the start offset')
    window.add_argument('--playback-until', type=non_negative(MAX_BAG_S), metavar='STAMP',
                        help='play up to this bag time, in seconds since the epoch (as '
                        'ros2 bag play --playback-until-sec)')
    parser.add_argument('--start-paused', action='store_true',
                        help='wait, paused, for a resume (the space key, or ~/resume)')
    parser.add_argument('--qos-profile-overrides-path', type=existing_file, metavar='FILE',
                        help="QoS to publish named topics with, in rosbag2's YAML format "
                        '(docs/bags.md)')
    parser.add_argument('--delay', type=non_negative(3600.0), metavar='SECONDS',
                        help='wait this long before playing, instead of waiting for the '
                        'subscribers already running to match (at most '
                        f'{MATCH_WAIT_S:g} s; at once when every topic played has one)')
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
    qos_overrides = load_qos_overrides(args.qos_profile_overrides_path) \
        if args.qos_profile_overrides_path else {}
    reader = Bag(args.bag)
    connections = [c for c in reader.connections if (not args.topics or c.topic in args.topics)
                   and not (args.exclude and args.exclude.search(c.topic))]
    if not connections:
        reader.close()
        known = ', '.join(sorted({c.topic for c in reader.connections}))
        raise BagError(f'{args.bag}: none of the topics asked for is in the bag; it has {known}')
    begin_ns = reader.start_time + round(args.start_offset * 1e9)
    end_ns = reader.end_time - 1
    if args.playback_duration is not None:
        end_ns = min(end_ns, begin_ns + round(args.playback_duration * 1e9))
    if args.playback_until is not None:
        end_ns = min(end_ns, round(args.playback_until * 1e9))
    windowed = args.playback_duration is not None or args.playback_until is not None
    if begin_ns > reader.end_time - 1 or end_ns < begin_ns:
        start, span = reader.start_time, (reader.end_time - 1 - reader.start_time) * 1e-9
        reader.close()
        raise BagError(f'{args.bag}: the window asked for (--start-offset, --playback-duration, '
                       f'--playback-until) holds no bag time: the bag spans {span:.9g} s from '
                       f'{start * 1e-9:.9f} s since the epoch')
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
    own_profiles = use_twin_discovery([])
    rclpy.init(args=[PROG, *ros_args], signal_handler_options=SignalHandlerOptions.NO)
    screen = LiveBlock()
    played = 0
    playback = Playback(reader.start_time, reader.end_time - 1, args.rate, args.start_paused,
                        MAX_RATE)
    keyboard = Keyboard(playback, screen.log)
    executor, spinner, spun_out = None, None, threading.Event()
    try:
        node = Node('replay')
        if own_profiles:
            node.get_logger().info(own_profiles)
        publishers = {c.topic: node.create_publisher(
            classes[c.topic], c.topic, with_overrides(_qos(c), qos_overrides.get(c.topic, {})))
            for c in connections}
        clock = node.create_publisher(Clock, '/clock', 10) if args.clock else None
        offer_controls(node, playback, screen.log)
        # the services are answered on a thread of their own: the loop below waits for the
        # messages' times, not for requests
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        spinner = threading.Thread(target=_spin, args=(executor, spun_out), daemon=True)
        spinner.start()
        total = (end_ns - reader.start_time) * 1e-9
        # a volatile topic's messages published before a subscriber has matched are not its
        if args.delay is not None:
            stop.wait(args.delay)
        else:
            for line in wait_for_subscribers(node, list(publishers.values()), stop):
                warn(PROG, line)
        keyboard.start()
        if args.start_paused:
            screen.log(f'{PROG}: paused at {args.start_offset:g} s: space or '
                       f'{node.get_fully_qualified_name()}/resume goes on')
        begin = begin_ns
        while not stop.is_set():
            playback.begin(begin)
            last_clock = -CLOCK_PERIOD_NS
            next_bar = 0.0
            sought = None
            for connection, timestamp, data in reader.raw_messages(connections):
                if timestamp < begin:
                    continue           # before the window, or before where a seek went
                if windowed and timestamp > end_ns:
                    # (without a window the whole bag is read: a message stamped beyond the
                    # span metadata.yaml gives is damage, which Bag.raw_messages then names)
                    break
                # a stop or a control wakes the wait at once, however far off the message is
                action = playback.wait_until_due(timestamp, stop.is_set)
                if action == STOP:
                    break
                if action == SEEK:
                    sought = playback.take_seek()
                    break
                if clock is not None and timestamp - last_clock >= CLOCK_PERIOD_NS:
                    sec, nanosec = divmod(timestamp, 1_000_000_000)
                    message = Clock()
                    message.clock.sec, message.clock.nanosec = sec, nanosec
                    clock.publish(message)
                    last_clock = timestamp
                publishers[connection.topic].publish(bytes(data))
                playback.played(timestamp)
                played += 1
                now = playback.clock()
                if now >= next_bar:
                    screen.show([progress_bar(PROG, (timestamp - reader.start_time) * 1e-9,
                                              total) + (' (paused)' if playback.paused else '')])
                    next_bar = now + 0.5
            if sought is not None:
                begin = sought        # the bag again from there, paused if it was
                continue
            if not args.loop or stop.is_set():
                break
            begin = begin_ns
        if not stop.is_set():
            screen.show([progress_bar(PROG, total, total)])
            # the last messages are still in the writers' histories: a process that ends now
            # takes them with it, unacknowledged (a subscriber one message short)
            finish_node(node)
    finally:
        keyboard.stop()
        # the services' thread ends before the node and the context go (destroying them under
        # a waiting executor aborts the process)
        spun_out.set()
        if spinner is not None:
            spinner.join(timeout=2.0)
        if executor is not None:
            executor.remove_node(node)
            node.destroy_node()
        reader.close()
        rclpy.try_shutdown()
        screen.close()
    why = f'{stop.signal_name} received; ' if stop.signal_name else ''
    print(f'{PROG}: {why}played {played} messages on {len(connections)} topics')
    return EXIT_OK


def wait_for_subscribers(node: Node, publishers: list, stop: StopRequest) -> list[str]:
    """Wait until the subscribers running have matched ``publishers`` (bounded); say who has not.

    Done after :data:`SETTLED_S` without change, every subscriber seen matched, once every
    topic has one or :data:`MATCH_WAIT_S` has passed (one found late is found by then); given
    up after :data:`UNMATCHED_WAIT_S` while a subscriber seen is not matched. Returns a line
    per topic whose subscribers did not all match.
    """
    started = last_change = time.monotonic()
    last_state = None
    while not stop.is_set():
        now = time.monotonic()
        state = [(node.count_subscribers(publisher.topic_name),
                  publisher.get_subscription_count()) for publisher in publishers]
        if state != last_state:
            last_state, last_change = state, now
        matched = all(count >= seen for seen, count in state)
        settled = now - last_change >= SETTLED_S
        if matched and settled and (all(count for _, count in state)
                                    or now - started >= MATCH_WAIT_S):
            return []
        if now - started >= UNMATCHED_WAIT_S:
            return [f'{publisher.topic_name}: {seen - count} of its {seen} subscribers did not '
                    f'match in {UNMATCHED_WAIT_S:g} s (a QoS they cannot take? '
                    '--qos-profile-overrides-path); playing'
                    for publisher, (seen, count) in zip(publishers, state) if count < seen]
        stop.wait(0.02)
    return []


def _spin(executor, done: threading.Event) -> None:
    """Answer the control services until ``done``."""
    while not done.is_set():
        try:
            executor.spin_once(timeout_sec=0.1)
        except Exception:  # noqa: B902 - shut down meanwhile: the replay is ending
            return


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``replay``; see ``replay --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
