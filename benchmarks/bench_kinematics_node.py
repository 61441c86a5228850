# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the kinematics node's CPU and highest rate, against the rclpy floor node.

A feeder process publishes crank states at each rate for a fixed time, each stamped with the
wall clock just before it is sent; this process records every ``trays/upper/accel`` on arrival.
Reported per rate: the delivered fraction (upper accels received / crank states sent), the
latency from a sample's stamp to the receipt of its upper accel (p50, p99), and the CPU of the
node under test, in all and per crank sample. The floor node, in the same harness and on the
same executor, is the cheapest rclpy node that could do the job: raw crank bytes in, the eleven
output messages out, pre-serialized, with the crank's stamp spliced in, computing nothing.
Run from the repository's top:

    python -m benchmarks.bench_kinematics_node [--seconds 10] [--repeats 3] \
        [--update BENCHMARKS.md]

With ``--repeats N`` every (node, rate) runs N times, all interleaved, and the table gives each
run's CPU and the medians; the ratio is of the medians.
"""

import argparse
import math
import os
from pathlib import Path
import random
import struct
import subprocess
import sys
import tempfile
import time

import numpy as np
import psutil

from benchmarks.report import benchmark_parser, publish
from shaker_twin import topics
from shaker_twin.nodes.qos import fast_dds_profiles

RATES_HZ = tuple(int(rate) for rate in os.environ.get(
    'SHAKER_BENCH_RATES', '1000,2000,4000,8000').split(','))
SECTION = 'kinematics-node'
#: Goals against the floor measured in the same run: CPU per sample at 1 kHz (issue 32's
#: 1.3x), highest lossless rate, p50 latency at 1 kHz.
GOAL_CPU_RATIO, GOAL_RATE_FRACTION, GOAL_P50_MS = 1.3, 0.8, 0.2


def feed(rate: float, seconds: float) -> None:
    """In the feeder process: publish crank states at ``rate`` for ``seconds``; print count."""
    import rclpy
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.nodes.messages import crank_state_bytes
    from shaker_twin.nodes.qos import STREAM_PUBLISHER

    rclpy.init()
    node = Node('bench_feeder')
    publisher = node.create_publisher(JointState, topics.CRANK, STREAM_PUBLISHER)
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


def floor_node() -> None:
    """In the node process: the floor, eleven pre-serialized messages out per crank state in."""
    from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.model.mechanism.geometry import TRAYS
    from shaker_twin.nodes.messages import FrameEncoder
    from shaker_twin.nodes.qos import STREAM_PUBLISHER, STREAM_SUBSCRIBER
    from shaker_twin.nodes.queued import take_queued
    from shaker_twin.nodes.spin import spin_node

    class Floor(Node):
        def __init__(self):
            super().__init__('kinematics')
            encoder = FrameEncoder('machine_frame')
            kinds = [(PoseStamped, 'pose', encoder.pose(0, 0, 0.0, 0.0)),
                     (TwistStamped, 'twist', encoder.twist(0, 0, 0.0, 0.0)),
                     (AccelStamped, 'accel', encoder.accel(0, 0, 0.0, 0.0))]
            wrench = encoder.wrench(0, 0, 0.0, 0.0, 0.0)
            outputs = [(topics.tray(tray, name), kind, template) for tray in TRAYS
                       for kind, name, template in kinds]
            outputs += [(topics.CRANK_WRENCH, WrenchStamped, wrench),
                        (topics.FRAME_WRENCH, WrenchStamped, wrench)]
            # each message as the bytes before and after the stamp (bytes 4 to 12)
            self.outputs = [(self.create_publisher(kind, topic, STREAM_PUBLISHER).publish,
                             template[:4], template[12:]) for topic, kind, template in outputs]
            self.input = self.create_subscription(JointState, topics.CRANK, self.on_crank,
                                                  STREAM_SUBSCRIBER, raw=True)

        def on_crank(self, payload):
            for taken in (payload, *take_queued(self.input, 200)):
                stamp = taken[4:12]
                for send, head, tail in self.outputs:
                    send(head + stamp + tail)

    sys.exit(spin_node('floor', Floor, None))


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
    subscription = listener.create_subscription(AccelStamped, topics.tray('upper', 'accel'),
                                                on_accel, qos, raw=True)
    executor = SingleThreadedExecutor()
    executor.add_node(listener)
    # the feeder starts once the node under test is up and heard here (bounded)
    deadline = time.monotonic() + 30.0
    while subscription.get_publisher_count() < 1 and time.monotonic() < deadline:
        executor.spin_once(timeout_sec=0.05)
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
            'cpu_per_sample_us': 1e6 * cpu / 100.0 / rate if rate else math.nan,
            'p50': float(np.percentile(latencies, 50)) if len(latencies) else math.nan,
            'p99': float(np.percentile(latencies, 99)) if len(latencies) else math.nan,
            'over_2ms': float(np.mean(latencies > 2.0)) if len(latencies) else math.nan,
            'cpu': cpu}


def _median_row(rows: list[dict]) -> dict:
    """Return the run of median CPU among ``rows`` (one node, one rate), lossless if all were."""
    chosen = dict(sorted(rows, key=lambda row: row['cpu'])[len(rows) // 2])
    chosen['received'] = min(row['received'] - row['sent'] for row in rows) + chosen['sent']
    chosen['cpu_runs'] = [row['cpu'] for row in rows]
    return chosen


def run(seconds: float, repeats: int = 1) -> list[str]:
    """Run both nodes at every rate and return the BENCHMARKS.md section, as lines."""
    import rclpy
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    # every process of the harness with the discovery settings bringup gives the twin's
    profiles = Path(tempfile.mkdtemp()) / 'participant.xml'
    profiles.write_text(fast_dds_profiles([], preallocate=False))
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profiles)
    rclpy.init()
    subjects = {
        'kinematics': [sys.executable, '-m', 'shaker_twin.nodes.kinematics'],
        'floor': [sys.executable, '-m', 'benchmarks.bench_kinematics_node', '--floor'],
    }
    # interleaved, rate by rate and run by run, so that a slow minute of the shared machine
    # hits both
    runs: dict[tuple[str, int], list[dict]] = {}
    for rate in RATES_HZ:
        for _ in range(repeats):
            for name, command in subjects.items():
                runs.setdefault((name, rate), []).append(_measure(command, rate, seconds))
    rclpy.shutdown()
    results = {name: [_median_row(runs[(name, rate)]) for rate in RATES_HZ]
               for name in subjects}
    lines = ['| node | rate [Hz] | sent | delivered | latency p50 [ms] | p99 [ms] | CPU [%] '
             '| CPU per sample [us] | CPU of each run [%] |',
             '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | --- |']
    for name, rows in results.items():
        for row in rows:
            lines.append(f'| {name} | {row["rate"]} | {row["sent"]} | {row["fraction"]:.4f} | '
                         f'{row["p50"]:.2f} | {row["p99"]:.2f} | {row["cpu"]:.0f} | '
                         f'{row["cpu_per_sample_us"]:.0f} | '
                         + ', '.join(f'{cpu:.1f}' for cpu in row['cpu_runs']) + ' |')

    def highest_lossless(rows):
        return max([row['rate'] for row in rows if row['received'] >= row['sent']], default=0)
    ours = highest_lossless(results['kinematics'])
    floor = highest_lossless(results['floor'])
    base_rate = RATES_HZ[0]
    at_base = {name: next(row for row in rows if row['rate'] == base_rate)
               for name, rows in results.items()}
    cpu_ratio = at_base['kinematics']['cpu'] / at_base['floor']['cpu'] \
        if at_base['floor']['cpu'] else math.inf
    p50_gap = at_base['kinematics']['p50'] - at_base['floor']['p50']
    rate_fraction = ours / floor if floor else 0.0
    goals = {f'CPU per sample at {base_rate} Hz at most {GOAL_CPU_RATIO:g}x the floor':
             cpu_ratio <= GOAL_CPU_RATIO,
             f"highest lossless rate at least {GOAL_RATE_FRACTION:.0%} of the floor's":
             rate_fraction >= GOAL_RATE_FRACTION,
             f"p50 latency at {base_rate} Hz within {GOAL_P50_MS:g} ms of the floor's":
             p50_gap <= GOAL_P50_MS}
    lines += ['', f'At {base_rate} Hz the kinematics node uses {cpu_ratio:.2f}x the CPU of the '
              f'floor ({at_base["kinematics"]["cpu_per_sample_us"]:.0f} against '
              f'{at_base["floor"]["cpu_per_sample_us"]:.0f} us per sample), and its p50 latency '
              f"is {p50_gap:+.2f} ms from the floor's.",
              f'Highest lossless rate tested: kinematics {ours} Hz, floor {floor} Hz '
              f'({rate_fraction:.0%} of the floor).',
              'Goals: ' + '; '.join(f'{goal}: {"met" if met else "NOT met"}'
                                    for goal, met in goals.items()) + '.']
    return lines


def main() -> None:
    """Run the benchmark (or, with --feed / --pass-through, one of its processes)."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--repeats', type=int, default=1,
                        help='runs per node and rate, interleaved; the medians are compared')
    parser.add_argument('--feed', type=float, help=argparse.SUPPRESS)
    parser.add_argument('--floor', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.feed:
        return feed(args.feed, args.seconds)
    if args.floor:
        return floor_node()
    if args.repeats < 1:
        parser.error(f'--repeats must be at least 1, got {args.repeats}')
    publish(SECTION, f'The kinematics node fed crank states for {args.seconds:g} s at each rate '
            'by a feeder process, against the floor node in the same harness and on the same '
            'executor (raw crank bytes in, the eleven outputs out pre-serialized with the '
            "crank's stamp spliced in, computing nothing; the two interleaved rate by rate). "
            "Latency: stamp (wall clock at sending) to receipt of the upper tray's accel in the "
            'benchmark process. Three processes share the two cores. CPU per sample is the '
            "node's CPU time over the samples sent; each row is the run of median CPU of "
            f"{args.repeats}, lossless only if every run was. The floor publishes with rclpy's "
            "Publisher.publish; the kinematics node calls the publisher handle's publish_raw "
            '(the call publish makes, without its Python wrapper).',
            run(args.seconds, args.repeats),
            f'python -m benchmarks.bench_kinematics_node --repeats {args.repeats} '
            '--update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
