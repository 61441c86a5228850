# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: what a node's spin loop costs per message, ``spin_once`` against ``spin_for``.

A feeder process publishes crank states on five topics at 1 kHz each (the monitor's five
streams: the crank, three tray accelerations, the crank wrench). In this process one node
takes them through raw subscriptions whose callbacks drain what is queued (as the nodes do,
:mod:`shaker_twin.nodes.queued`), on the EventsExecutor (:func:`shaker_twin.nodes.spin.
new_executor`). The node is spun for 5 s at a time, in turn by the loop of 0.9.4 and before
(``spin_once(timeout_sec=0.1)`` in a loop: one event a call) and by :func:`shaker_twin.nodes.
spin.spin_for` (every event of 0.1 s in the executor's C++ loop), four times each. The CPU is
this process's (every thread: the middleware's receiving ones too) over the messages taken;
the reference workload is timed in the same run. Run from the repository's top:

    python -m benchmarks.bench_spin [--update BENCHMARKS.md]
"""

import argparse
import os
import statistics
import subprocess
import sys
import time

from benchmarks.report import benchmark_parser, publish, reference_workload

SECTION = 'spin'
TOPICS = ('bench_spin/crank', 'bench_spin/lower', 'bench_spin/intermediate', 'bench_spin/upper',
          'bench_spin/wrench')
RATE_HZ = 1000.0
WINDOW_S = 5.0
PAIRS = 4
STOP_LATENCY_S = 0.1


def _feed(seconds: float) -> None:
    """In the feeder process: publish a crank state on every topic at RATE_HZ for ``seconds``."""
    import rclpy
    from sensor_msgs.msg import JointState

    from shaker_twin.nodes.messages import crank_state_bytes
    from shaker_twin.nodes.qos import STREAM_PUBLISHER
    rclpy.init()
    node = rclpy.create_node('bench_spin_feeder')
    publishers = [node.create_publisher(JointState, topic, STREAM_PUBLISHER) for topic in TOPICS]
    started = time.monotonic()
    sent = 0
    while time.monotonic() - started < seconds:
        payload = crank_state_bytes(*divmod(time.time_ns(), 1_000_000_000), 0.1 * sent, 62.8)
        for publisher in publishers:
            publisher.publish(payload)
        sent += 1
        time.sleep(max(0.0, started + sent / RATE_HZ - time.monotonic()))
    node.destroy_node()
    rclpy.try_shutdown()


def run() -> list[str]:
    """Spin the node by each loop in turn; return the BENCHMARKS.md section, as lines."""
    import rclpy
    from sensor_msgs.msg import JointState

    from shaker_twin.nodes.qos import STREAM_SUBSCRIBER
    from shaker_twin.nodes.queued import take_queued
    from shaker_twin.nodes.spin import new_executor, spin_for
    rclpy.init()
    node = rclpy.create_node('bench_spin_node')
    taken = [0]
    subscriptions = []

    def on_message(_payload, index):
        taken[0] += 1 + sum(1 for _ in take_queued(subscriptions[index], 200))
    for index, topic in enumerate(TOPICS):
        subscriptions.append(node.create_subscription(
            JointState, topic, lambda payload, index=index: on_message(payload, index),
            STREAM_SUBSCRIBER, raw=True))
    executor = new_executor()
    executor.add_node(node)
    loops = {'spin_once': lambda: executor.spin_once(timeout_sec=STOP_LATENCY_S),
             'spin_for': lambda: spin_for(executor, STOP_LATENCY_S)}
    reference_before = min(reference_workload() for _ in range(3))
    seconds = 5.0 + 2 * PAIRS * WINDOW_S + 2.0
    feeder = subprocess.Popen([sys.executable, '-m', 'benchmarks.bench_spin', '--feed',
                               str(seconds)], env=os.environ)
    per_message: dict[str, list[float]] = {name: [] for name in loops}
    counts: dict[str, list[int]] = {name: [] for name in loops}
    try:
        # until the feeder is found and its stream flows, then a second more
        found_by = time.monotonic() + 20.0
        while taken[0] == 0 and time.monotonic() < found_by:
            loops['spin_for']()
        warm_up = time.monotonic() + 1.0
        while time.monotonic() < warm_up:
            loops['spin_for']()
        for _ in range(PAIRS):
            for name, loop in loops.items():
                first, cpu = taken[0], time.process_time()
                end = time.monotonic() + WINDOW_S
                while time.monotonic() < end:
                    loop()
                count = taken[0] - first
                counts[name].append(count)
                per_message[name].append((time.process_time() - cpu) / max(count, 1) * 1e6)
    finally:
        feeder.wait(timeout=seconds + 30)
        executor.remove_node(node)
        node.destroy_node()
        rclpy.try_shutdown()
    reference_after = min(reference_workload() for _ in range(3))
    expected = RATE_HZ * len(TOPICS) * WINDOW_S
    lines = ['| loop | CPU per message, each 5 s [us] | median [us] | messages taken per 5 s '
             f'(of {expected:,.0f} sent) |', '| --- | --- | ---: | --- |']
    for name in loops:
        lines.append(f'| {name} | {", ".join(f"{value:.1f}" for value in per_message[name])} | '
                     f'{statistics.median(per_message[name]):.1f} | '
                     f'{", ".join(f"{count:,}" for count in counts[name])} |')
    ratios = [new / old for old, new in zip(per_message['spin_once'], per_message['spin_for'])]
    lines += ['', f'spin_for / spin_once, pair by pair: {", ".join(f"{r:.2f}" for r in ratios)} '
              f'(median {statistics.median(ratios):.2f}). Reference workload '
              f'{reference_before * 1e3:.1f} ms before, {reference_after * 1e3:.1f} ms after.']
    return lines


def main() -> None:
    """Run the benchmark (or, with --feed, its feeder process)."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--feed', type=float, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.feed is not None:
        _feed(args.feed)
        return
    publish(SECTION, 'A node taking five 1 kHz streams, spun by `spin_once` in a loop (0.9.4) and '
            'by `spin_for` (0.9.5) in turn, 5 s at a time, in one process; CPU of this process '
            'per message taken.', run(), 'python -m benchmarks.bench_spin --update BENCHMARKS.md',
            args.update)


if __name__ == '__main__':
    main()
