# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the CPU of the whole twin at 1 kHz, against a floor twin in the same run.

The twin is crank_driver, kinematics and monitor, each in its own process as bringup runs them.
The floor twin does the same traffic with the least rclpy can do, each process on the same
executor: a driver that publishes pre-serialized crank states on the 1 ms grid (five a tick at
200 Hz, as crank_driver batches them), the floor kinematics of ``bench_kinematics_node`` (raw
crank in, eleven pre-serialized outputs out), and a monitor that takes its five streams raw and
does nothing with them. Each runs for a while, with and without a recorder (``record``, the
same for both); the CPU of every process is read from outside after a warm-up. Run from the
repository's top:

    python -m benchmarks.bench_twin [--seconds 15] [--rounds 3] [--update BENCHMARKS.md]
"""

import argparse
import os
from pathlib import Path
import random
import shutil
import signal
import statistics
import subprocess
import sys
import tempfile
import time

import psutil

from benchmarks.report import benchmark_parser, publish
from shaker_twin import topics
from shaker_twin.nodes.qos import fast_dds_profiles

SECTION = 'twin'
GOAL_RATIO = 1.0
WARM_UP_S = 4.0
RATE_HZ = 1000


def floor_driver() -> None:
    """In a process: pre-serialized crank states on the 1 ms grid of the node clock."""
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.nodes.messages import crank_state_bytes
    from shaker_twin.nodes.qos import STREAM_PUBLISHER
    from shaker_twin.nodes.spin import spin_node

    class FloorDriver(Node):
        def __init__(self):
            super().__init__('crank_driver')
            self.send = self.create_publisher(JointState, topics.CRANK,
                                              STREAM_PUBLISHER).publish
            template = crank_state_bytes(0, 0, 0.0, 0.0)
            self.head, self.tail = template[:4], template[12:]
            self.next_ns = None
            self.create_timer(1.0 / 200.0, self.tick)

        def tick(self):
            now = self.get_clock().now().nanoseconds
            if self.next_ns is None:
                self.next_ns = now
            while self.next_ns <= now:
                sec, nanosec = divmod(self.next_ns, 1_000_000_000)
                self.send(self.head + sec.to_bytes(4, 'little') + nanosec.to_bytes(4, 'little')
                          + self.tail)
                self.next_ns += 1_000_000

    sys.exit(spin_node('floor_driver', FloorDriver, None))


def floor_monitor() -> None:
    """In a process: the monitor's five streams taken raw, and nothing done with them."""
    from geometry_msgs.msg import AccelStamped, WrenchStamped
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from shaker_twin.model.mechanism.geometry import TRAYS
    from shaker_twin.nodes.qos import STREAM_SUBSCRIBER
    from shaker_twin.nodes.queued import take_queued
    from shaker_twin.nodes.spin import spin_node

    class FloorMonitor(Node):
        def __init__(self):
            super().__init__('monitor')
            streams = [(AccelStamped, topics.tray(tray, 'accel')) for tray in TRAYS]
            streams += [(JointState, topics.CRANK),
                        (WrenchStamped, topics.CRANK_WRENCH)]
            self.inputs = []
            for kind, topic in streams:
                index = len(self.inputs)
                self.inputs.append(self.create_subscription(
                    kind, topic, lambda _data, index=index: self.drain(index),
                    STREAM_SUBSCRIBER, raw=True))

        def drain(self, index):
            for _ in take_queued(self.inputs[index], 200):
                pass

    sys.exit(spin_node('floor_monitor', FloorMonitor, None))


def _command(module: str, *arguments: str) -> list[str]:
    return [sys.executable, '-m', module, *arguments]


def _measure(commands: dict[str, list[str]], seconds: float) -> dict[str, float]:
    """Start the processes, and return each one's CPU [% of a core] after the warm-up."""
    started = {name: subprocess.Popen(command, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
               for name, command in commands.items()}
    try:
        handles = {name: psutil.Process(process.pid) for name, process in started.items()}
        time.sleep(WARM_UP_S)
        before = {name: handle.cpu_times() for name, handle in handles.items()}
        start = time.monotonic()
        time.sleep(seconds)
        after = {name: handle.cpu_times() for name, handle in handles.items()}
        wall = time.monotonic() - start
    finally:
        for process in started.values():
            process.send_signal(signal.SIGINT)
        for process in started.values():
            try:
                process.wait(timeout=15)
            except subprocess.TimeoutExpired:
                process.kill()
    return {name: 100.0 * ((after[name].user + after[name].system)
                           - (before[name].user + before[name].system)) / wall
            for name in commands}


def cpu_table(results: dict[str, list[dict[str, float]]], roles, against: str | None = None
              ) -> tuple[list[str], dict[str, float]]:
    """Return a markdown table of interleaved runs, and each run's median total [% of a core].

    ``results`` maps a run's name to its measurements (each :func:`_measure`'s CPU by role); a
    row holds the median of each role and of the total, and with ``against`` (a run's name)
    the total over that run's median total.
    """
    totals = {name: statistics.median(sum(cpu.values()) for cpu in measured)
              for name, measured in results.items()}
    lines = ['| run | ' + ' | '.join(f'{role} [%]' for role in roles) + ' | total [%] |'
             + (f' / {against} |' if against else ''),
             '| --- |' + ' ---: |' * (len(roles) + 1 + bool(against))]
    for name, measured in results.items():
        lines.append(f'| {name} | ' + ' | '.join(
            f'{statistics.median(cpu[role] for cpu in measured):.1f}' for role in roles)
            + f' | {totals[name]:.1f} |'
            + (f' {totals[name] / totals[against]:.2f} |' if against else ''))
    return lines, totals


def run(seconds: float, rounds: int = 3) -> list[str]:
    """Measure both twins, without and with a recorder; return the section, as lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    folder = Path(tempfile.mkdtemp(prefix='bench_twin-'))
    # every process with the discovery settings bringup gives the twin's (no preallocation:
    # the floor twin's processes have other endpoints than the roles name)
    profiles = folder / 'participant.xml'
    profiles.write_text(fast_dds_profiles([], preallocate=False))
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profiles)
    me = 'benchmarks.bench_twin'
    twins = {
        'twin': {'crank_driver': _command('shaker_twin.nodes.crank_driver'),
                 'kinematics': _command('shaker_twin.nodes.kinematics'),
                 'monitor': _command('shaker_twin.nodes.monitor')},
        'floor twin': {'crank_driver': _command(me, '--floor-driver'),
                       'kinematics': _command('benchmarks.bench_kinematics_node', '--floor'),
                       'monitor': _command(me, '--floor-monitor')},
    }
    results: dict[str, list[dict[str, float]]] = {}
    try:
        # round after round, every configuration in turn: a slow minute of the shared machine
        # falls on all of them
        for _ in range(rounds):
            for recorded in (False, True):
                for name, commands in twins.items():
                    commands = dict(commands)
                    bag = folder / 'bag'
                    if recorded:
                        commands['record'] = _command('shaker_twin.cli.record', '-o', str(bag))
                    label = name + (' + record' if recorded else '')
                    results.setdefault(label, []).append(_measure(commands, seconds))
                    shutil.rmtree(bag, ignore_errors=True)
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    roles = ['crank_driver', 'kinematics', 'monitor', 'record']
    for measured in results.values():
        for cpu in measured:
            cpu.setdefault('record', 0.0)
    lines, totals = cpu_table(results, roles)
    ratios = {recorded: totals['twin' + suffix] / totals['floor twin' + suffix]
              for recorded, suffix in ((False, ''), (True, ' + record'))}
    met = ratios[False] <= GOAL_RATIO
    lines += ['', f'Medians of {rounds} rounds. The twin against the floor twin: '
              f'{ratios[False]:.2f}x without the recorder, {ratios[True]:.2f}x with it (all '
              'processes counted; a run without the recorder shows 0.0 for it).',
              f'Goal (issue 32): the twin at most {GOAL_RATIO:g}x the floor twin at {RATE_HZ} Hz: '
              f'{"met" if met else "NOT met"} in this run.']
    return lines


def main() -> None:
    """Run the benchmark (or, with --floor-driver / --floor-monitor, one of its processes)."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=15.0)
    parser.add_argument('--rounds', type=int, default=3,
                        help='rounds of every configuration, interleaved; medians compared')
    parser.add_argument('--floor-driver', action='store_true', help=argparse.SUPPRESS)
    parser.add_argument('--floor-monitor', action='store_true', help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.floor_driver:
        return floor_driver()
    if args.floor_monitor:
        return floor_monitor()
    publish(SECTION, f'The whole twin at {RATE_HZ} Hz (crank_driver, kinematics, monitor in '
            'their own processes) against the floor twin in the same run (the same traffic '
            'with nothing computed, each process on the same executor), each for '
            f'{args.seconds:g} s after a {WARM_UP_S:g} s warm-up, without and with a '
            'recorder; CPU of each process read from outside, in % of one core.',
            run(args.seconds, args.rounds),
            'python -m benchmarks.bench_twin --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
