# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the whole twin's CPU against the same processes of an earlier checkout.

The rig node (its encoder and three accelerometers at ``--rate-hz``), kinematics, monitor and
the material node with ``motion_source: rig``, each its own process as ``bringup --rig-sim
--material`` runs them; the CPU of each is read from outside after a warm-up, ``--runs``
times, alternating with the same four processes run from ``--baseline`` (a checkout of an
earlier version: ``git worktree add /tmp/before <commit>``). Beside them the reference
workload, timed in the same run. Where the material read the monitor's ``rig/<tray>/accel``
(before 0.10.1), the monitor republished the three accelerometers for it; now it reads
``rig/<tray>/imu`` itself and the monitor publishes nothing it does not have to.

    python -m benchmarks.bench_whole_twin --baseline /tmp/before [--runs 3] [--seconds 10]
        [--update BENCHMARKS.md]
"""

import os
from pathlib import Path
import random
import statistics
import sys

from benchmarks.bench_twin import _command, _measure, cpu_table
from benchmarks.report import benchmark_parser, publish, reference_workload
from shaker_twin.nodes.qos import PROFILES_VARIABLE

SECTION = 'whole-twin'
ROLES = ('rig', 'kinematics', 'monitor', 'material')


def _commands(rate_hz: float) -> dict[str, list[str]]:
    rate = f'{rate_hz!r}'
    arguments = {'rig': ['-p', f'publish_rate_hz:={rate}', '-p', 'ramp_time_s:=0.5'],
                 'monitor': ['-p', f'rig.expected_rate_hz:={rate}'],
                 'material': ['-p', 'motion_source:=rig'], 'kinematics': []}
    return {role: _command(f'shaker_twin.nodes.{role}', '--ros-args', *arguments[role])
            for role in ROLES}


def run(baseline: Path, runs: int, seconds: float, rate_hz: float) -> list[str]:
    """Measure both, interleaved; return the section's lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    here = Path(__file__).resolve().parents[1]
    sources = {'this checkout': here, f'baseline ({baseline})': baseline}
    results: dict[str, list[dict[str, float]]] = {name: [] for name in sources}
    references = []
    for _ in range(runs):
        for name, source in sources.items():
            # each side with its own version's Fast DDS profile (its nodes write it)
            os.environ['PYTHONPATH'] = str(source)
            os.environ.pop(PROFILES_VARIABLE, None)
            results[name].append(_measure(_commands(rate_hz), seconds))
            references.append(reference_workload())
    os.environ.pop('PYTHONPATH', None)
    lines, totals = cpu_table(results, ROLES)
    ours, before = totals.values()
    lines += ['', f'Medians of {runs} runs each, interleaved; the whole twin now / the baseline: '
              f'{ours / before:.2f} ({before - ours:+.1f} % of a core saved). Reference '
              f'workload {statistics.median(references) * 1e3:.1f} ms (median of '
              f'{len(references)}, timed between the runs).']
    return lines


def main() -> None:
    """Run the benchmark; print its section, with --update also write it."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--baseline', type=Path, required=True,
                        help='a checkout of the earlier version to measure beside this one')
    parser.add_argument('--runs', type=int, default=3)
    parser.add_argument('--seconds', type=float, default=10.0)
    parser.add_argument('--rate-hz', type=float, default=1000.0)
    args = parser.parse_args()
    if not (args.baseline / 'shaker_twin' / '__init__.py').is_file():
        sys.exit(f'bench_whole_twin: error: --baseline {args.baseline}: no shaker_twin in it')
    publish(SECTION, f'The whole twin at {args.rate_hz:g} Hz (rig, kinematics, monitor, material '
            'on the rig, each its own process), against the same processes from an earlier '
            f'checkout in the same run, each for {args.seconds:g} s after a warm-up; CPU of '
            'each process read from outside, in % of one core.',
            run(args.baseline, args.runs, args.seconds, args.rate_hz),
            f'python -m benchmarks.bench_whole_twin --baseline BEFORE --runs {args.runs} '
            '--update BENCHMARKS.md (BEFORE: git worktree add BEFORE 1a5271d, 0.10.0)',
            args.update)


if __name__ == '__main__':
    main()
