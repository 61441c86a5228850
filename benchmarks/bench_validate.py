# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: validate's throughput and peak memory on twin bags of 1 and 10 minutes at 1 kHz.

Each figure comes from a fresh process, so peak RSS is that run's alone. Beside validate, in the
same run: plain iteration over the bag's raw messages with rosbags (the floor) and per-message
``deserialize_cdr`` (what a hand-rolled script would do). Run from the repository's top:

    python -m benchmarks.bench_validate [--update BENCHMARKS.md]
"""

from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

from benchmarks.report import child_parser, publish, run_child

SECTION = 'validate'
DURATIONS_S = (60, 600)


def _child(kind: str, bag: str) -> None:
    """In a fresh process: run one reader over ``bag``; print messages, seconds, peak MiB."""
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import get_typestore, Stores
    start = time.perf_counter()
    if kind == 'validate':
        from shaker_twin.bags.reader import Bag
        from shaker_twin.cli.validate import main as validate
        with Bag(bag) as opened:
            count = sum(opened.counts.values())
        code = validate([bag, '--report', str(Path(bag).parent / 'report.json')])
        assert code == 0, code
    else:
        typestore = get_typestore(Stores.ROS2_JAZZY)
        count = 0
        with AnyReader([Path(bag)]) as reader:
            for connection, _, data in reader.messages():
                if kind == 'deserialize':
                    typestore.deserialize_cdr(data, connection.msgtype)
                count += 1
    seconds = time.perf_counter() - start
    print(count, seconds, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def _run(kind: str, bag: Path) -> tuple[int, float, float]:
    count, seconds, peak = run_child('benchmarks.bench_validate', kind, bag)
    return int(count), float(seconds), float(peak)


def run() -> list[str]:
    """Make the bags, run the three readers on each, return the section's lines."""
    lines = ['| bag | messages | raw iteration [msg/s] | deserialize_cdr [msg/s] | validate '
             '[msg/s] | validate / raw | validate peak RSS [MiB] |',
             '| --- | ---: | ---: | ---: | ---: | ---: | ---: |']
    peaks, ratios = {}, []
    with tempfile.TemporaryDirectory() as folder:
        for duration in DURATIONS_S:
            bag = Path(folder) / f'twin_{duration}s'
            subprocess.run([sys.executable, '-m', 'shaker_twin.cli.rig_sim', '-o', str(bag),
                            '--duration', str(duration), '--twin-only'], check=True,
                           capture_output=True)
            raw = _run('raw', bag)
            deserialize = _run('deserialize', bag)
            validate = _run('validate', bag)
            rates = [count / seconds for count, seconds, _ in (raw, deserialize, validate)]
            peaks[duration] = validate[2]
            ratios.append(rates[2] / rates[0])
            lines.append(f'| {duration} s | {raw[0]:,} | {rates[0]:,.0f} | {rates[1]:,.0f} | '
                         f'{rates[2]:,.0f} | {rates[2] / rates[0]:.2f} | {validate[2]:.0f} |')
    growth = peaks[DURATIONS_S[-1]] / peaks[DURATIONS_S[0]]
    met = min(ratios) >= 0.5 and growth <= 1.05
    lines += ['', f'Goal: validate at least half the raw-iteration rate, and peak RSS flat from '
              f'the 1-minute to the 10-minute bag: {"met" if met else "NOT met"} in this run '
              f'(at least {min(ratios):.2f} of the raw rate; peak RSS x{growth:.2f}).']
    return lines


def main() -> None:
    """Run the benchmark (or, with --child, one reader in its own process)."""
    args = child_parser(__doc__).parse_args()
    if args.child:
        return _child(*args.child)
    publish(SECTION, 'validate on twin bags (crank, the nine tray topics and the two drive '
            'wrenches, 1 kHz, mcap) made by rig_sim --twin-only, against plain iteration over '
            'the raw messages and per-message deserialize_cdr with rosbags, each in a fresh '
            'process.', run(),
            'python -m benchmarks.bench_validate --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
