# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the input rate the kinematics node keeps up with, against a pass-through node.

A feeder process publishes crank states at each rate for a fixed time, each stamped with the
wall clock just before it is sent; this process records every ``trays/upper/accel`` on arrival.
Reported per rate: the delivered fraction (upper accels received / crank states sent), the
latency from a sample's stamp to the receipt of its upper accel (p50, p99), and the CPU of the
node under test. The pass-through node, in the same harness, takes each crank state the same way
(subscription, queue draining) and publishes nine messages with its stamp, computing nothing:
the rclpy floor. Run from the repository's top:

    python -m benchmarks.bench_kinematics_node [--seconds 10] [--update BENCHMARKS.md]
"""

import argparse
import math
import os
import random
import struct
import subprocess
import sys
import time

import numpy as np
import psutil

from benchmarks.report import benchmark_parser, publish

RATES_HZ = tuple(int(rate) for rate in os.environ.get(
    'SHAKER_BENCH_RATES', '500,1000,2000,4000').split(','))
SECTION = 'kinematics-node'
GOAL_LOSSLESS_HZ, GOAL_P99_MS, GOAL_FRACTION = 2000, 2.0, 0.8


def feed(rate: float, seconds: float) -> None:
    """In the feeder process: publish crank states at ``rate`` for ``seconds``; print count."""
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.nodes.messages import crank_state_bytes
    from shaker_twin.nodes.qos import STREAM_PUBLISHER

    rclpy.init()
    node = Node('bench_feeder')
    publisher = node.create_publisher(JointState, 'crank/joint_state', STREAM_PUBLISHER)
    deadline = time.monotonic() + 20.0
    while publisher.get_subscription_count() < 2 and time.monotonic() < deadline:
        time.sleep(0.05)   # the node under test and the benchmark's own listener
    time.sleep(1.0)
    sent, omega, period = 0, 2 * math.pi * 10.0, 1.0 / rate
    start = time.monotonic()
    while True:
        due = start + sent * period
        now = time.monotonic()
        if due - start >= seconds:
            break
        if due > now:
            time.sleep(due - now)
        stamp = time.time_ns()
        sec, nanosec = divmod(stamp, 1_000_000_000)
        publisher.publish(crank_state_bytes(sec, nanosec, omega * sent * period, omega))
        sent += 1
    print(sent, flush=True)
    time.sleep(1.0)   # let the last samples leave before the participant goes
    node.destroy_node()
    rclpy.shutdown()


def pass_through() -> None:
    """In the node process: the floor node, nine messages out per crank state in."""
    from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.model.geometry import TRAYS
    from shaker_twin.nodes.messages import FrameEncoder
    from shaker_twin.nodes.qos import STREAM_PUBLISHER, STREAM_SUBSCRIBER
    from shaker_twin.nodes.queued import take_queued
    from shaker_twin.nodes.spin import spin_node

    class PassThrough(Node):
        def __init__(self):
            super().__init__('kinematics')
            encoder = FrameEncoder('machine_frame')
            self.encode = (encoder.pose, encoder.twist, encoder.accel)
            self.outputs = [self.create_publisher(kind, f'trays/{tray}/{name}', STREAM_PUBLISHER)
                            for tray in TRAYS for kind, name in (
                                (PoseStamped, 'pose'), (TwistStamped, 'twist'),
                                (AccelStamped, 'accel'))]
            self.input = self.create_subscription(JointState, 'crank/joint_state', self.on_crank,
                                                  STREAM_SUBSCRIBER)

        def on_crank(self, message):
            for taken in (message, *take_queued(self.input, 200)):
                sec, nanosec = taken.header.stamp.sec, taken.header.stamp.nanosec
                for index, publisher in enumerate(self.outputs):
                    publisher.publish(self.encode[index % 3](sec, nanosec, 0.0, 0.0))

    sys.exit(spin_node('pass_through', PassThrough, None))


def _measure(command: list[str], rate: int, seconds: float) -> dict:
    from geometry_msgs.msg import AccelStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    from shaker_twin.nodes.queued import take_queued

    node_process = subprocess.Popen(command, stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL, start_new_session=True)
    listener = Node('bench_listener')
    arrivals: list[tuple[int, int]] = []
    # best effort, as the twin's own subscribers: no retransmission waits inside the figures
    qos = QoSProfile(depth=50000, reliability=ReliabilityPolicy.BEST_EFFORT)
    header = struct.Struct('<4xiI')

    def on_accel(data):
        for taken in (data, *take_queued(subscription, 1000)):
            sec, nanosec = header.unpack_from(taken)
            arrivals.append((time.time_ns(), sec * 1_000_000_000 + nanosec))
    subscription = listener.create_subscription(AccelStamped, 'trays/upper/accel', on_accel,
                                                qos, raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    feeder = subprocess.Popen([sys.executable, '-m', 'benchmarks.bench_kinematics_node',
                               '--feed', str(rate), '--seconds', str(seconds)],
                              stdout=subprocess.PIPE, text=True, start_new_session=True)
    node_cpu = psutil.Process(node_process.pid)
    before = None
    while feeder.poll() is None:
        executor.spin_once(timeout_sec=0.01)
        if before is None and arrivals:
            before = (node_cpu.cpu_times(), time.monotonic())
    end = time.monotonic() + 1.0
    while time.monotonic() < end:
        executor.spin_once(timeout_sec=0.01)
    sent = int(feeder.stdout.read().strip() or 0)
    cpu_after, wall_after = node_cpu.cpu_times(), time.monotonic()
    node_process.send_signal(2)
    try:
        node_process.wait(timeout=10)
    except subprocess.TimeoutExpired:
        node_process.kill()
    executor.remove_node(listener)
    listener.destroy_node()
    latencies = np.array([(arrived - stamp) * 1e-6 for arrived, stamp in arrivals])
    cpu = 0.0
    if before is not None:
        used = (cpu_after.user + cpu_after.system) - (before[0].user + before[0].system)
        cpu = 100.0 * used / (wall_after - before[1])
    return {'rate': rate, 'sent': sent, 'received': len(arrivals),
            'fraction': len(arrivals) / sent if sent else 0.0,
            'p50': float(np.percentile(latencies, 50)) if len(latencies) else math.nan,
            'p99': float(np.percentile(latencies, 99)) if len(latencies) else math.nan,
            'over_2ms': float(np.mean(latencies > 2.0)) if len(latencies) else math.nan,
            'cpu': cpu}


def run(seconds: float) -> list[str]:
    """Run both nodes at every rate and return the BENCHMARKS.md section, as lines."""
    import rclpy
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    rclpy.init()
    subjects = {
        'kinematics': [sys.executable, '-m', 'shaker_twin.nodes.kinematics'],
        'pass-through': [sys.executable, '-m', 'benchmarks.bench_kinematics_node',
                         '--pass-through'],
    }
    results = {name: [_measure(command, rate, seconds) for rate in RATES_HZ]
               for name, command in subjects.items()}
    rclpy.shutdown()
    lines = ['| node | rate [Hz] | sent | delivered | latency p50 [ms] | p99 [ms] | over 2 ms '
             '| CPU [%] |', '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    for name, rows in results.items():
        for row in rows:
            lines.append(f'| {name} | {row["rate"]} | {row["sent"]} | {row["fraction"]:.4f} | '
                         f'{row["p50"]:.2f} | {row["p99"]:.2f} | {row["over_2ms"]:.1%} | '
                         f'{row["cpu"]:.0f} |')

    def highest_lossless(rows):
        return max([row['rate'] for row in rows if row['received'] >= row['sent']], default=0)
    ours = highest_lossless(results['kinematics'])
    floor = highest_lossless(results['pass-through'])
    at_goal = next(row for row in results['kinematics'] if row['rate'] == GOAL_LOSSLESS_HZ)
    met = (at_goal['received'] >= at_goal['sent'] and at_goal['p99'] < GOAL_P99_MS
           and floor and ours >= GOAL_FRACTION * floor)
    tail = {name: max(row['over_2ms'] for row in rows) for name, rows in results.items()}
    floor_p99 = min(row['p99'] for row in results['pass-through'])
    lines += ['', f'Samples later than 2 ms, worst rate: kinematics {tail["kinematics"]:.1%}, '
              f'pass-through {tail["pass-through"]:.1%}; the pass-through p99 is '
              f'{floor_p99:.1f} ms at best' + (
                  ', so no node in this harness on this machine meets a 2 ms p99: the tail is '
                  "rclpy's, DDS's and the shared machine's scheduling."
                  if floor_p99 >= GOAL_P99_MS else '.')]
    lines += ['', f'Highest lossless rate tested: kinematics {ours} Hz, pass-through {floor} Hz '
              f'({ours / floor:.0%} of the floor).' if floor else 'The pass-through node lost '
              'samples at every rate.',
              f'Goal: no loss at {GOAL_LOSSLESS_HZ} Hz, p99 below {GOAL_P99_MS:g} ms, at least '
              f"{GOAL_FRACTION:.0%} of the pass-through node's highest lossless rate: "
              f'{"met" if met else "NOT met"} in this run.']
    return lines


def main() -> None:
    """Run the benchmark (or, with --feed / --pass-through, one of its processes)."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--feed', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--pass-through', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.feed:
        return feed(args.feed, args.seconds)
    if args.pass_through:
        return pass_through()
    publish(SECTION, f'The kinematics node fed crank states for {args.seconds:g} s at each rate '
            'by a feeder process, against a pass-through node in the same harness (same '
            'subscription and queue draining, nine messages out per input, no computing). '
            "Latency: stamp (wall clock at sending) to receipt of the upper tray's accel in the "
            'benchmark process. Three processes share the two cores.', run(args.seconds),
            'python -m benchmarks.bench_kinematics_node --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
