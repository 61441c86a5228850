# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the card twin of several versions against one floor twin, interleaved in one run.

For a bisect of the twin's CPU: each version is a checkout (``git worktree add /tmp/v060
f435f49``); its crank_driver, kinematics and monitor run from it (``PYTHONPATH``), each its own
process at 1 kHz, and the floor twin of :mod:`benchmarks.bench_twin` (three relays doing the
same traffic with nothing computed) runs from this checkout, round after round, so that every
version's CPU has the floor beside it in the same run. Reported: the median over the rounds of
each process and of the total, and the total's ratio to the floor's median.

    python -m benchmarks.bench_versions /tmp/v060 /tmp/v090 . [--rounds 2] [--seconds 10]
        [--update BENCHMARKS.md]
"""

import os
from pathlib import Path
import random
import sys
import tempfile

from benchmarks.bench_twin import _command, _measure, cpu_table
from benchmarks.report import benchmark_parser, publish
from shaker_twin.nodes.qos import fast_dds_profiles, PROFILES_VARIABLE

SECTION = 'versions'
ROLES = ('crank_driver', 'kinematics', 'monitor')
FLOOR = 'floor twin'


def run(checkouts: list[Path], rounds: int, seconds: float) -> list[str]:
    """Measure the floor and every checkout, round after round; return the section's lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    here = Path(__file__).resolve().parents[1]
    me = 'benchmarks.bench_twin'
    floor = {'crank_driver': _command(me, '--floor-driver'),
             'kinematics': _command('benchmarks.bench_kinematics_node', '--floor'),
             'monitor': _command(me, '--floor-monitor')}
    twin = {role: _command(f'shaker_twin.nodes.{role}') for role in ROLES}
    results: dict[str, list[dict[str, float]]] = {FLOOR: [], **{str(c): [] for c in checkouts}}
    with tempfile.TemporaryDirectory() as folder:
        # one Fast DDS profile for every process (the discovery settings bringup gives)
        profiles = Path(folder) / 'participant.xml'
        profiles.write_text(fast_dds_profiles([], preallocate=False))
        os.environ[PROFILES_VARIABLE] = str(profiles)
        for _ in range(rounds):
            for name in results:
                os.environ['PYTHONPATH'] = str(here if name == FLOOR else Path(name).resolve())
                results[name].append(_measure(floor if name == FLOOR else twin, seconds))
    os.environ.pop('PYTHONPATH', None)
    lines, _ = cpu_table(results, ROLES, against=FLOOR)
    lines += ['', f'Medians of {rounds} rounds; every round runs the floor twin and each '
              f'version in turn for {seconds:g} s after a warm-up.']
    return lines


def main() -> None:
    """Run the benchmark; print its section, with --update also write it."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('checkouts', nargs='+', type=Path,
                        help='checkouts of the versions to measure (git worktree add ...)')
    parser.add_argument('--rounds', type=int, default=2)
    parser.add_argument('--seconds', type=float, default=10.0)
    args = parser.parse_args()
    for checkout in args.checkouts:
        if not (checkout / 'shaker_twin' / 'nodes' / 'kinematics.py').is_file():
            sys.exit(f'bench_versions: error: {checkout}: not a checkout of shaker_twin')
    publish(SECTION, 'The card twin (crank_driver, kinematics, monitor at 1 kHz, each its own '
            'process) of several versions against one floor twin, interleaved in one run; CPU '
            'of each process read from outside, in % of one core.',
            run(args.checkouts, args.rounds, args.seconds),
            'python -m benchmarks.bench_versions ' + ' '.join(str(c) for c in args.checkouts)
            + f' --rounds {args.rounds} --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
