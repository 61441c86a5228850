# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``validate``: read a bag, recompute the model from its crank states, compare, report.

Needs no ROS graph. Per tray found in the bag:

- ``model``: the recorded twin outputs (``trays/<tray>/pose``, ``accel``) against a fresh
  recomputation from the recorded crank states, matched by stamp: the largest position and
  acceleration errors;
- ``measured`` (where ``rig/<tray>/imu`` is present): the accelerometer, turned into machine_frame
  acceleration (REP 145; orientation from the message, or ``--mounting`` when the message marks
  it unknown), against the model at its stamps (crank interpolated), by a first-harmonic fit
  at the crank frequency: amplitude ratios, phase lag, RMS error;
- ``g_levels``: peak horizontal and vertical g and the throw number (recorded outputs, else the
  recomputed model);
- ``pass``: against the thresholds below.

And, where the bag has the twin's ``drive/crank_wrench`` or ``drive/frame_wrench``, a ``drive``
entry: those wrenches against the drive loads recomputed with the parameters file's masses
(largest torque, frame force and moment errors), with its own ``pass``.

Exit code 0 when every check passes, 1 when one fails, 2 when the bag cannot be used.
"""

import argparse
import json
import sys
from typing import Any, Sequence

from shaker_twin import topics
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.reader import Bag
from shaker_twin.bags.recording import recording_windows
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (add_params_file, CommandParser, non_negative, number,
                                     output_file, output_folder, per_tray)
from shaker_twin.cli.terminal import LiveBlock, progress_bar
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.rig.accelerometer import rpy_quaternion
from shaker_twin.model.rig.validation import Validation
from shaker_twin.parameters.machine import crank_settings_from_params_file, drive_from_params_file
from shaker_twin.process import EXIT_CHECK_FAILED, EXIT_OK

PROG = 'validate'


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Compare a bag with the model: the '
                           "twin's recorded outputs, and a rig's accelerometers.")
    parser.add_argument('bag', help='rosbag2 folder (mcap or sqlite3)')
    parser.add_argument('--report', metavar='FILE.json', type=output_file,
                        help='write the report as JSON')
    parser.add_argument('--plots', metavar='DIR', type=output_folder,
                        help="write PNG figures like the paper's Figs. 3-4, and "
                        'model-against-measured overlays, into DIR')
    add_params_file(parser, 'geometry and masses')
    parser.add_argument('--namespace', default='/', help="the topics' namespace in the bag")
    parser.add_argument('--mounting', action='append', default=[], metavar='TRAY=R,P,Y',
                        type=per_tray(3, '--mounting', 100.0),
                        help='accelerometer mounting (roll, pitch, yaw in machine_frame, rad) '
                        'where the Imu messages mark their orientation unknown')
    parser.add_argument('--window-s', type=number(1e-3, 1e6), default=10.0, metavar='SECONDS',
                        help='bag time read at once; memory is bounded by it, not by the bag')
    limits = parser.add_argument_group('pass/fail thresholds')
    threshold = non_negative()
    limits.add_argument('--max-position-error', type=threshold, default=1e-9, metavar='M')
    limits.add_argument('--max-acceleration-error', type=threshold, default=1e-6,
                        metavar='MPS2')
    limits.add_argument('--max-amplitude-error', type=threshold, default=0.05,
                        metavar='FRACTION', help='largest |measured/model - 1| (default 0.05)')
    limits.add_argument('--max-phase-lag-ms', type=threshold, default=2.0, metavar='MS')
    limits.add_argument('--max-rms-error', type=threshold, default=1.0, metavar='MPS2')
    limits.add_argument('--max-torque-error', type=threshold, default=1e-6, metavar='NM',
                        help='recorded crank torque and frame moment against the model')
    limits.add_argument('--max-force-error', type=threshold, default=1e-6, metavar='N',
                        help='recorded frame force against the model')
    return parser


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    drive = drive_from_params_file(args.params_file)
    mountings = {tray: rpy_quaternion(*values) for tray, values in args.mounting}
    settings = crank_settings_from_params_file(args.params_file)
    validation = Validation(drive.linkage, TRAYS, settings, drive=drive, mountings=mountings)
    # the crank as the kinematics node reads it: its crank.joint, direction and offset
    with Bag(args.bag, args.namespace, settings.joint) as bag:
        if bag.topic(topics.CRANK) is None:
            raise BagError(f'{args.bag}: no {topics.CRANK} topic under namespace '
                           f'{args.namespace!r}; topics: {", ".join(sorted(bag.topics))}')
        # a progress bar on long bags, on a terminal only (logs and pipes stay clean)
        screen = LiveBlock(sys.stderr) if sys.stderr.isatty() else None
        total = (bag.end_time - bag.start_time) * 1e-9
        done = 0.0
        for window in recording_windows(bag, int(args.window_s * 1e9)):
            done = min(done + args.window_s, total)
            if screen is not None:
                screen.show([progress_bar(PROG, done, total)])
            missing = validation.measured.without_mounting(window)
            if missing:
                raise BagError(f'{args.bag}: ' + ', '.join(topics.rig_imu(t) for t in missing)
                               + ' mark their orientation unknown: give ' + ' '.join(
                                   f'--mounting {t}=ROLL,PITCH,YAW' for t in missing))
            validation.add(window)
        if screen is not None:
            screen.show([])
            screen.close()
    if validation.crank_count < 2:
        raise BagError(f'{args.bag}: {topics.CRANK} has {validation.crank_count} usable samples')
    report: dict[str, Any] = {
        'bag': str(args.bag), 'crank_samples': validation.crank_count,
        'crank_dropped': validation.dropped, 'crank_frequency_hz': validation.crank_frequency_hz,
        'trays': validation.report()}
    passed = True
    for tray, entry in report['trays'].items():
        checks = []
        model = entry.get('model', {})
        for key, limit in (('max_position_error_m', args.max_position_error),
                           ('max_acceleration_error_mps2', args.max_acceleration_error)):
            if model.get(key) is not None:
                checks.append(model[key] <= limit)
        checks += [model.get('position_unmatched', 0) == 0,
                   model.get('acceleration_unmatched', 0) == 0]
        measured = entry.get('measured')
        if measured is not None:
            if 'phase_lag_ms' in measured:
                checks += [abs(measured['amplitude_ratio_x'] - 1) <= args.max_amplitude_error,
                           abs(measured['amplitude_ratio_z'] - 1) <= args.max_amplitude_error,
                           abs(measured['phase_lag_ms']) <= args.max_phase_lag_ms,
                           measured['rms_error_mps2'] <= args.max_rms_error]
            else:
                checks.append(False)
        entry['pass'] = bool(all(checks))
        passed &= entry['pass']
    if not report['trays']:
        raise BagError(f'{args.bag}: no tray outputs and no rig/<tray>/imu to compare')
    drive_report = validation.drive_report()
    if drive_report is not None:
        checks = [drive_report.get('crank_torque_unmatched', 0) == 0,
                  drive_report.get('frame_unmatched', 0) == 0]
        for key, limit in (('max_crank_torque_error_nm', args.max_torque_error),
                           ('max_frame_moment_error_nm', args.max_torque_error),
                           ('max_frame_force_error_n', args.max_force_error)):
            if drive_report.get(key) is not None:
                checks.append(drive_report[key] <= limit)
        report['drive'] = {'model': drive_report, 'pass': bool(all(checks))}
        passed &= report['drive']['pass']
    report['pass'] = bool(passed)
    if args.plots and validation.last_window is not None:
        from shaker_twin.cli.plots import write_plots
        report['plots'] = [str(path) for path in write_plots(args.plots,
                                                             *validation.last_window)]
    _print(report)
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            json.dump(report, stream, indent=2)
    return EXIT_OK if passed else EXIT_CHECK_FAILED


def _largest(error: float | None, unit: str) -> str:
    """Return a largest error with its unit, or say that no message was matched to compare."""
    return 'none matched' if error is None else f'{error} {unit}'


def _print(report: dict) -> None:
    print(f'{PROG}: {report["bag"]}: {report["crank_samples"]} crank samples '
          f'({report["crank_dropped"]} dropped) at {report["crank_frequency_hz"]:.3f} Hz')
    for tray, entry in report['trays'].items():
        parts = []
        model = entry.get('model')
        if model:
            parts.append(f'model: position {_largest(model.get("max_position_error_m"), "m")}, '
                         f'accel {_largest(model.get("max_acceleration_error_mps2"), "m/s^2")}')
        measured = entry.get('measured')
        if measured and 'phase_lag_ms' in measured:
            parts.append(f'measured: amplitude x {measured["amplitude_ratio_x"]:.4f} z '
                         f'{measured["amplitude_ratio_z"]:.4f}, lag '
                         f'{measured["phase_lag_ms"]:+.3f} ms, rms '
                         f'{measured["rms_error_mps2"]:.3f} m/s^2')
        levels = entry['g_levels']
        parts.append(f'{levels["peak_horizontal_g"]:.3f} g / {levels["peak_vertical_g"]:.3f} g,'
                     f' throw {levels["throw_number"]:.3f}')
        print(f'  {tray:13s}{"PASS" if entry["pass"] else "FAIL"}  ' + '; '.join(parts))
    drive = report.get('drive')
    if drive is not None:
        model = drive['model']
        parts = [f'{label} {_largest(model[key], unit)}' for label, key, unit in (
            ('crank torque', 'max_crank_torque_error_nm', 'N m'),
            ('frame force', 'max_frame_force_error_n', 'N'),
            ('frame moment', 'max_frame_moment_error_nm', 'N m')) if key in model]
        print(f'  {"drive":13s}{"PASS" if drive["pass"] else "FAIL"}  model: ' + ', '.join(parts))
    print(f'{PROG}: {"PASS" if report["pass"] else "FAIL"}')


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``validate``; see ``validate --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
