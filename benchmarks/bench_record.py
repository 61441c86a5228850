# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: record keeps every message of the twin fed with crank states at 2000 Hz.

The feeder of bench_kinematics_node publishes crank states at the rate for a fixed time into a
kinematics node; ``record`` records all the twin's topics. Counted from the bag afterwards:
crank states recorded against those sent, and each tray topic against the crank states. The
recorder's CPU over the feed is read from outside, per message recorded, beside the kinematics
node's (which turns each crank state into eleven messages: the baseline of the same run) and a
fixed pure-Python reference workload. Run from the repository's top:

    python -m benchmarks.bench_record [--seconds 10] [--update BENCHMARKS.md]
"""

import os
from pathlib import Path
import random
import signal
import subprocess
import sys
import tempfile
import time

import psutil

from benchmarks.report import benchmark_parser, publish, reference_workload
from shaker_twin import topics
from shaker_twin.bags.reader import Bag
from shaker_twin.model.mechanism.geometry import TRAYS

SECTION = 'record'
RATE_HZ = 2000


def run(seconds: float) -> list[str]:
    """Run feeder, kinematics and record; return the section's lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'bag'
        kinematics = subprocess.Popen([sys.executable, '-m', 'shaker_twin.nodes.kinematics'],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        recorder = subprocess.Popen([sys.executable, '-m', 'shaker_twin.cli.record', '-o',
                                     str(bag)], stdout=subprocess.DEVNULL,
                                    stderr=subprocess.DEVNULL)
        time.sleep(3.0)   # discovery: the recorder subscribes as the topics appear
        reference_before = reference_workload()
        watched = {'record': psutil.Process(recorder.pid),
                   'kinematics': psutil.Process(kinematics.pid)}
        before = {name: sum(process.cpu_times()[:2]) for name, process in watched.items()}
        feeder = subprocess.run([sys.executable, '-m', 'benchmarks.bench_kinematics_node',
                                 '--feed', str(RATE_HZ), '--seconds', str(seconds)],
                                capture_output=True, text=True, check=True)
        sent = int(feeder.stdout.strip())
        time.sleep(2.0)   # what is still queued (both within the measure)
        cpu = {name: sum(process.cpu_times()[:2]) - before[name]
               for name, process in watched.items()}
        reference = min(reference_before, reference_workload())
        recorder.send_signal(signal.SIGINT)
        recorder.wait(timeout=30)
        kinematics.send_signal(signal.SIGINT)
        kinematics.wait(timeout=30)
        with Bag(bag) as recording:
            counts = {topic.lstrip('/'): count for topic, count in recording.counts.items()}
    crank = counts.get(topics.CRANK, 0)
    trays = {topics.tray(tray, kind): counts.get(topics.tray(tray, kind), 0)
             for tray in TRAYS for kind in ('pose', 'twist', 'accel')}
    lines = ['| topic | sent | recorded | lost |', '| --- | ---: | ---: | ---: |',
             f'| crank/joint_state | {sent} | {crank} | {sent - crank} |']
    lines += [f'| {topic} | {sent} | {count} | {sent - count} |'
              for topic, count in trays.items()]
    lost = sent - crank + sum(sent - count for count in trays.values())
    recorded = sum(counts.values())
    span = seconds + 2.0
    lines += ['', f'CPU over the {seconds:g} s feed and 2 s after it: the recorder '
              f'{100 * cpu["record"] / span:.0f} % of a core, '
              f'{1e6 * cpu["record"] / max(recorded, 1):.1f} us a message recorded '
              f'({recorded} on {len(counts)} topics); the kinematics node '
              f'{100 * cpu["kinematics"] / span:.0f} %; recorder / kinematics '
              f'{cpu["record"] / max(cpu["kinematics"], 1e-9):.2f}. Reference workload '
              f'(benchmarks.report.reference_workload) {1e3 * reference:.1f} ms in this run.',
              '', f'Goal: nothing lost at {RATE_HZ} Hz with all the twin topics: '
              f'{"met" if lost == 0 else f"NOT met ({lost} messages lost)"} in this run.']
    return lines


def main() -> None:
    """Run the benchmark."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=10.0)
    args = parser.parse_args()
    publish(SECTION, f'record on the twin fed crank states at {RATE_HZ} Hz for '
            f'{args.seconds:g} s (feeder, kinematics node and recorder in three processes on '
            'the two cores); counts from the bag.', run(args.seconds),
            'python -m benchmarks.bench_record --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
