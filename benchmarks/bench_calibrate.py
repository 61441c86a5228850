# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: calibrate's default fit on rig bags of 1 and 10 minutes at 1 kHz, beside validate.

The bags are rig_sim's: a 4096-count encoder and three accelerometers at 1 kHz, 0.3 m/s^2 of
noise, of a rig built differently from the drawing (crank radius +5 %, upper guide +2 %,
intermediate arm -3 %, encoder offset 0.3 rad). Each command runs in a fresh process, so its peak
RSS is its own; validate on the same bag, in the same run, is the baseline. Run from the
repository's top:

    python -m benchmarks.bench_calibrate [--update BENCHMARKS.md]
"""

from pathlib import Path
import resource
import subprocess
import sys
import tempfile
import time

from benchmarks.report import child_parser, publish, run_child

SECTION = 'calibrate'
DURATIONS_S = (60, 600)
TRUE_RIG = ('kinematics:\n  ros__parameters:\n    geometry.l_oa: 0.0021\n'
            '    geometry.l_lq: 0.2907\n    geometry.l_kf: 0.087688\n'
            '    crank.angle_offset: 0.3\n')


def _child(kind: str, bag: str) -> None:
    """In a fresh process: run one command on ``bag``; print its seconds and peak MiB."""
    start = time.perf_counter()
    if kind == 'calibrate':
        from shaker_twin.cli.calibrate import main as calibrate
        code = calibrate([bag, '-o', str(Path(bag).parent / 'fitted.yaml')])
        assert code == 0, code
    else:
        from shaker_twin.cli.validate import main as validate
        code = validate([bag, '--report', str(Path(bag).parent / 'report.json')])
        assert code in (0, 1), code      # the drawing does not match this rig: a FAIL
    seconds = time.perf_counter() - start
    print(seconds, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)


def _run(kind: str, bag: Path) -> tuple[float, float]:
    seconds, peak = run_child('benchmarks.bench_calibrate', kind, bag)
    return float(seconds), float(peak)


def run() -> list[str]:
    """Make the bags, run validate then calibrate on each, return the section's lines."""
    lines = ['| bag | validate [s] | calibrate [s] | calibrate / validate | validate peak RSS '
             '[MiB] | calibrate peak RSS [MiB] |', '| --- | ---: | ---: | ---: | ---: | ---: |']
    ratios, peaks = [], {}
    with tempfile.TemporaryDirectory() as folder:
        true_file = Path(folder) / 'true.yaml'
        true_file.write_text(TRUE_RIG)
        for duration in DURATIONS_S:
            bag = Path(folder) / f'rig_{duration}s'
            subprocess.run([sys.executable, '-m', 'shaker_twin.cli.rig_sim', '-o', str(bag),
                            '--duration', str(duration), '--params-file', str(true_file),
                            '--noise', '0.3', '--counts', '4096'], check=True,
                           capture_output=True)
            validate = _run('validate', bag)
            calibrate = _run('calibrate', bag)
            ratios.append(calibrate[0] / validate[0])
            peaks[duration] = calibrate[1]
            lines.append(f'| {duration} s | {validate[0]:.1f} | {calibrate[0]:.1f} | '
                         f'{ratios[-1]:.2f} | {validate[1]:.0f} | {calibrate[1]:.0f} |')
    growth = peaks[DURATIONS_S[-1]] / peaks[DURATIONS_S[0]]
    met = max(ratios) < 3.0 and growth <= 1.05
    lines += ['', f'Goal: calibrate under 3x the time of validate on the same bag, and its peak '
              f'RSS flat from the 1-minute to the 10-minute bag: {"met" if met else "NOT met"} '
              f'in this run (at most x{max(ratios):.2f} of validate; peak RSS x{growth:.2f}).']
    return lines


def main() -> None:
    """Run the benchmark (or, with --child, one command in its own process)."""
    args = child_parser(__doc__).parse_args()
    if args.child:
        return _child(*args.child)
    publish(SECTION, "calibrate's default fit (crank.angle_offset, geometry.l_oa, l_kf, l_lq) "
            'on rig bags made by rig_sim of a rig built differently from the drawing (encoder '
            'and three accelerometers at 1 kHz, mcap), beside validate on the same bag, each in '
            'a fresh process.', run(),
            'python -m benchmarks.bench_calibrate --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
