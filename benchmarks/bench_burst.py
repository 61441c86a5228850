# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: a drained burst of crank samples solved in one numpy call, or sample by sample.

The kinematics node takes every crank sample already queued in one callback (a burst). The
lever measured: solving the burst's tray motion and drive loads with the vectorised model
(``Linkage.solve`` and ``DriveModel.loads``) instead of the scalar path per sample
(``sample_coefficients``, ``motion_from_coefficients``, ``loads_from_coefficients``), which
the node uses. Both give the same floats, bit for bit (checked here). Run from the
repository's top:

    python -m benchmarks.bench_burst [--update BENCHMARKS.md]
"""

import numpy as np

from benchmarks.report import benchmark_parser, best_of, publish
from shaker_twin.parameters.machine import drive_from_params_file

SECTION = 'burst'
BURSTS = (1, 5, 16, 64, 200)


def _vectorised(drive, angle, speed, acceleration):
    motion = drive.linkage.solve(angle, speed, acceleration)
    loads = drive.loads(angle, speed, acceleration)
    columns = []
    for hinge in (motion.hinge_b, motion.hinge_k, motion.hinge_q):
        columns += [hinge.position, hinge.velocity, hinge.acceleration]
    return np.column_stack([*columns, loads.crank_torque, loads.shaking_force,
                            loads.shaking_moment]).tolist()


def _per_sample(drive, angle, speed, acceleration):
    rows = []
    for phi, omega, epsilon in zip(angle.tolist(), speed.tolist(), acceleration.tolist()):
        coefficients = drive.linkage.sample_coefficients(phi)
        torque, _, force_x, force_z, moment = drive.loads_from_coefficients(
            coefficients, omega, epsilon)
        rows.append([*drive.linkage.motion_from_coefficients(coefficients, omega, epsilon),
                     torque, force_x, force_z, moment])
    return rows


def run() -> list[str]:
    """Time both paths at each burst size; return the BENCHMARKS.md section, as lines."""
    drive = drive_from_params_file(None)
    lines = ['| burst [samples] | per sample, scalar [us] | vectorised [us] | vectorised / scalar '
             '| same floats |', '| ---: | ---: | ---: | ---: | --- |']
    ratios = {}
    for size in BURSTS:
        angle = np.linspace(0.0, 1.0, size)
        speed = np.full(size, 2 * np.pi * 10.0)
        acceleration = np.linspace(-3.0, 3.0, size)
        repeats = max(20, 2000 // size)
        scalar = best_of(lambda: [_per_sample(drive, angle, speed, acceleration)
                                  for _ in range(repeats)], 5) / repeats / size * 1e6
        vector = best_of(lambda: [_vectorised(drive, angle, speed, acceleration)
                                  for _ in range(repeats)], 5) / repeats / size * 1e6
        same = _vectorised(drive, angle, speed, acceleration) == _per_sample(
            drive, angle, speed, acceleration)
        lines.append(f'| {size} | {scalar:.2f} | {vector:.2f} | {vector / scalar:.2f} | '
                     f'{"yes" if same else "NO"} |')
        ratios[size] = vector / scalar
    wins = [size for size, ratio in ratios.items() if ratio < 1.0]
    lines += ['', 'Kept: the scalar path. At 1 kHz a burst is a few samples, where the '
              'vectorised call costs several times more; '
              + (f'it wins only from {wins[0]} samples, which only a node far behind its input '
                 'drains.' if wins else
                 f'it did not win at any burst measured (up to {BURSTS[-1]} samples).')]
    return lines


def main() -> None:
    """Run the benchmark."""
    args = benchmark_parser(__doc__).parse_args()
    publish(SECTION, 'Solving a drained burst of crank samples: the scalar model per sample '
            '(what the kinematics node does) against one vectorised call for the burst, best of '
            '5 in one process.', run(), 'python -m benchmarks.bench_burst --update BENCHMARKS.md',
            args.update)


if __name__ == '__main__':
    main()
