# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the default sweep (4-20 Hz at 0.25 Hz) against one operating point at a time.

``sweep`` runs the point-mass model for every tray and frequency at once; the baseline calls
``operating_point`` per frequency (the same functions, the point mass for three cases at a
time). Both give the same rows (checked). Also timed: the ``sweep`` command as a user runs it,
in a fresh process, without and with ``--plot``. Run from the repository's top:

    python -m benchmarks.bench_sweep [--update BENCHMARKS.md]
"""

import subprocess
import sys
import tempfile
import time

from benchmarks.report import benchmark_parser, best_of, publish
from shaker_twin.model.sweep import frequency_grid, operating_point, sweep
from shaker_twin.parameters.machine import sweep_model

SECTION = 'sweep'
GOAL_S = 2.0


def _command_seconds(*extra: str) -> float:
    start = time.perf_counter()
    subprocess.run([sys.executable, '-m', 'shaker_twin.cli.sweep', *extra], check=True,
                   stdout=subprocess.DEVNULL)
    return time.perf_counter() - start


def run() -> list[str]:
    """Run the benchmark and return its section of BENCHMARKS.md, as lines."""
    model = sweep_model(None)
    frequencies = frequency_grid(4.0, 20.0, 0.25)
    batched = sweep(model, frequencies)
    single = [operating_point(model, f) for f in frequencies]
    assert [p.as_dict() for p in batched.points] == [p.as_dict() for p in single]
    sweep_s = best_of(lambda: sweep(model, frequencies), 5)
    baseline_s = best_of(lambda: [operating_point(model, f) for f in frequencies], 2)
    command_s = min(_command_seconds() for _ in range(3))
    with tempfile.TemporaryDirectory() as folder:
        plot_s = min(_command_seconds('--plot', f'{folder}/sweep.png') for _ in range(3))
    met = command_s < GOAL_S
    return ['| what | seconds |', '| --- | ---: |',
            f'| `sweep(...)`, 65 points (all trays and frequencies in one point-mass run) | '
            f'{sweep_s:.2f} |',
            f'| baseline: `operating_point` per frequency | {baseline_s:.2f} |',
            f'| the `sweep` command, fresh process | {command_s:.2f} |',
            f'| the `sweep --plot FILE.png` command, fresh process | {plot_s:.2f} |',
            '', f'Batched against the baseline: {baseline_s / sweep_s:.1f}x faster. Goal: the '
            f'4-20 Hz sweep at 0.25 Hz in under {GOAL_S:g} s: {"met" if met else "NOT met"} in '
            f'this run by the command ({command_s:.2f} s); with `--plot`, importing and drawing '
            f'with matplotlib adds {plot_s - command_s:.1f} s.']


def main() -> None:
    """Print the results; with --update, also write them into BENCHMARKS.md."""
    parser = benchmark_parser(__doc__)
    args = parser.parse_args()
    publish(SECTION, 'The default operating-point sweep, 65 crank frequencies from 4 to 20 Hz: '
            'per tray peak g, throw number, regime, point-mass and ideal conveying speeds, and '
            "the drive's figures. Best of 2-5 runs in one process; the commands best of 3.",
            run(), 'python -m benchmarks.bench_sweep --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
