# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""How close a position-only encoder's tray accelerations come to the exact ones.

The crank turns at 10 Hz (the paper's operating point); an encoder of ``counts`` per turn is read
``rate`` times a second, its readings truncated to counts and wrapped (model/rig/), each
stamped with an error of ``jitter`` (RMS, Gaussian) against its true instant, as a driver that
stamps on receipt does. The kinematics node's stream (``crank_position_window_s`` 0.05 s)
estimates omega and epsilon; the upper tray's acceleration from them is compared with the exact
one at the true angle. Also: the lag on the crank driver's 2 s ramp to 10 Hz, exact readings.

    python -m benchmarks.encoder_accuracy [--seconds 3] [--update BENCHMARKS.md]

Prints a markdown table (README, "Running beside a rig", quotes it).
"""

import math

import numpy as np

from benchmarks.report import benchmark_parser, publish
from shaker_twin.model.mechanism.crank_stream import CrankStream, CrankStreamSettings
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.mechanism.speed_law import DriveProfile
from shaker_twin.model.rig.simulation import encoder_positions

FREQUENCY_HZ = 10.0


def tray_error(linkage: Linkage, counts: int, rate: float, jitter_s: float, seconds: float,
               seed: int = 0, tray: str = 'upper') -> tuple[float, float]:
    """Return (max, RMS) of |a - a_exact| [m/s^2] of ``tray`` past the first 0.1 s."""
    rng = np.random.default_rng(seed)
    omega = 2.0 * math.pi * FREQUENCY_HZ
    count = int(seconds * rate)
    times = np.arange(1, count + 1) / rate
    positions = encoder_positions(omega * times, counts)
    stamps = np.round((times + rng.normal(0.0, jitter_s, count)) * 1e9).astype(np.int64)
    stream = CrankStream.from_settings(CrankStreamSettings())
    kept, angle, speed, epsilon = [], [], [], []
    for index, (stamp, position) in enumerate(zip(stamps.tolist(), positions.tolist())):
        sample = stream.accept(stamp, position, None)
        if isinstance(sample, str):
            continue
        kept.append(index)
        angle.append(sample.angle)
        speed.append(sample.speed)
        epsilon.append(sample.acceleration)
    at = np.asarray(kept)
    exact = linkage.solve(omega * times[at], omega, 0.0).tray(tray).acceleration
    estimated = linkage.solve(np.asarray(angle), np.asarray(speed),
                              np.asarray(epsilon)).tray(tray).acceleration
    error = np.linalg.norm(estimated - exact, axis=1)[times[at] > 0.1]
    return float(np.max(error)), float(np.sqrt(np.mean(error ** 2)))


def ramp_error(linkage: Linkage, rate: float = 1000.0, tray: str = 'upper') -> float:
    """Return the worst |a - a_exact| [m/s^2] on the driver's 2 s ramp, exact wrapped readings."""
    profile = DriveProfile()
    profile.ramp_to(0.0, FREQUENCY_HZ, 2.0)
    stream = CrankStream.from_settings(CrankStreamSettings())
    index = linkage_index(tray)
    worst = 0.0
    for time in np.arange(1, int(2.5 * rate)) / rate:
        sample = stream.accept(int(round(time * 1e9)),
                               float(encoder_positions(profile.angle(time), 0)), None)
        if isinstance(sample, str):
            continue
        estimated = linkage.solve_sample(sample.angle, sample.speed, sample.acceleration)
        exact = linkage.solve_sample(profile.angle(time), profile.speed(time),
                                     profile.angular_acceleration(time))
        worst = max(worst, math.hypot(estimated[index] - exact[index],
                                      estimated[index + 1] - exact[index + 1]))
    return worst


def linkage_index(tray: str) -> int:
    """Return where ``tray``'s acceleration x is in :meth:`Linkage.solve_sample`'s 18 values."""
    return 6 * ('lower', 'intermediate', 'upper').index(tray) + 4


def run(seconds: float) -> list[str]:
    """Return the section's lines: the table, and the lag on the ramp."""
    linkage = Linkage(Geometry.paper())
    peak = float(np.max(np.linalg.norm(linkage.solve(
        np.linspace(0, 2 * math.pi, 3600), 2 * math.pi * FREQUENCY_HZ).tray('upper')
        .acceleration, axis=1)))
    lines = [f'Upper tray at {FREQUENCY_HZ:g} Hz, peak |a| {peak:.2f} m/s^2; error |a - a_exact| '
             f'max / RMS in m/s^2 (max in % of the peak), over {seconds:g} s.', '']
    jitters = (0.0, 20e-6, 50e-6)
    lines.append('| counts per turn | rate | ' + ' | '.join(
        f'stamp jitter {j * 1e6:g} us' for j in jitters) + ' |')
    lines.append('| --- | --- |' + ' --- |' * len(jitters))
    for counts in (1024, 4096, 65536):
        for rate in (500.0, 1000.0, 2000.0):
            cells = []
            for jitter in jitters:
                worst, rms = tray_error(linkage, counts, rate, jitter, seconds)
                cells.append(f'{worst:.3f} / {rms:.3f} ({100 * worst / peak:.2f} %)')
            lines.append(f'| {counts} | {rate:g} Hz | ' + ' | '.join(cells) + ' |')
    lines += ['', f'Lag on the 2 s ramp to 10 Hz (exact readings at 1 kHz): worst '
              f'{ramp_error(linkage):.3f} m/s^2.']
    return lines


def main() -> None:
    """Print the table (with --update, into BENCHMARKS.md)."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=3.0)
    args = parser.parse_args()
    publish('encoder', 'Accuracy of a position-only encoder: ' + __doc__.split('\n\n')[1]
            .replace('\n', ' '), run(args.seconds),
            'python -m benchmarks.encoder_accuracy --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
