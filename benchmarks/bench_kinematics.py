# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: samples/s of the vectorised model against a per-sample pure-Python loop.

Both compute positions, velocities and accelerations (x and z) of the three trays' hinges from
crank angle, speed and angular acceleration, with the same formulas: ``Linkage.solve`` on arrays
against ``Linkage.solve_sample`` (the live nodes' path) called once per sample; the loop's
results are checked against the vectorised ones before timing. Each figure is the best of
several runs, on one core. Run from the repository's top:

    python -m benchmarks.bench_kinematics [--update BENCHMARKS.md]
"""

import math

import numpy as np

from benchmarks.report import benchmark_parser, best_of, publish
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage

SIZES = (1_000, 100_000, 1_000_000)
SECTION = 'kinematics'


def _check_baseline_agrees(linkage: Linkage, phi, omega, epsilon) -> None:
    motion = linkage.solve(phi, omega, epsilon)
    for index in range(0, len(phi), max(1, len(phi) // 50)):
        expected = []
        for hinge in (motion.hinge_b, motion.hinge_k, motion.hinge_q):
            for array in (hinge.position, hinge.velocity, hinge.acceleration):
                expected += list(array[index])
        got = linkage.solve_sample(phi[index], omega[index], epsilon[index])
        np.testing.assert_allclose(got, expected, rtol=1e-12, atol=1e-15)


GOAL_RATE, GOAL_RATIO = 10e6, 20.0


def run() -> list[str]:
    """Run the benchmark and return its section of BENCHMARKS.md, as lines."""
    linkage = Linkage(Geometry.paper())
    rng = np.random.default_rng(2025)
    lines = ['| samples N | vectorised [samples/s] | per-sample loop [samples/s] | ratio |',
             '| ---: | ---: | ---: | ---: |']
    for size in SIZES:
        phi = rng.uniform(0.0, 2.0 * math.pi, size)
        omega = rng.uniform(50.0, 70.0, size)
        epsilon = rng.normal(0.0, 100.0, size)
        _check_baseline_agrees(linkage, phi, omega, epsilon)
        linkage.solve(phi, omega, epsilon)  # warm-up
        vectorised = best_of(lambda: linkage.solve(phi, omega, epsilon),
                             repeats=20 if size < 1e6 else 7)
        # the loop's rate does not depend on N; 100 000 samples time it well enough
        loop_count = min(size, 100_000)
        samples = list(zip(phi[:loop_count].tolist(), omega[:loop_count].tolist(),
                           epsilon[:loop_count].tolist()))
        solve_sample = linkage.solve_sample
        loop = best_of(lambda: [solve_sample(*s) for s in samples], repeats=3)
        vector_rate, loop_rate = size / vectorised, loop_count / loop
        lines.append(f'| {size:,} | {vector_rate:,.0f} | {loop_rate:,.0f} | '
                     f'{vector_rate / loop_rate:.0f}x |')
    met = vector_rate >= GOAL_RATE and vector_rate / loop_rate >= GOAL_RATIO
    lines += ['', f'Goal: at least {GOAL_RATE / 1e6:.0f} million samples/s at N = 1,000,000 and '
              f'{GOAL_RATIO:.0f}x the loop: {"met" if met else "NOT met"} in this run '
              f'({vector_rate / 1e6:.1f} million, {vector_rate / loop_rate:.0f}x).']
    return lines


def main() -> None:
    """Print the results; with --update, also write them into BENCHMARKS.md."""
    parser = benchmark_parser(__doc__)
    args = parser.parse_args()
    publish(SECTION, 'Positions, velocities and accelerations of all three trays (B, K, Q) '
            'from crank angle, speed and acceleration, `Linkage.solve` against the same '
            'formulas evaluated per sample in pure Python (`Linkage.solve_sample`, `math`), in '
            'the same process. Best of 7-20 runs; the loop is timed on up to 100,000 samples.',
            run(), 'python -m benchmarks.bench_kinematics --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
