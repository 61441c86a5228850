# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``calibrate``: fit the twin to the rig as built, from a recording of its encoder and IMUs.

Reads the crank encoder (``crank/joint_state``, through the kinematics node's own rules and the
nominal parameters file's ``crank.*``) and each tray's accelerometer (``rig/<tray>/imu``, REP
145: the orientation from the messages, or ``--mounting`` where they mark it unknown), window
by window, and fits by nonlinear least squares on every sample of the measured accelerations
(:mod:`shaker_twin.model.rig.calibration`): by default ``crank.angle_offset``, ``geometry.l_oa``,
``geometry.l_kf`` and ``geometry.l_lq``; ``--fit`` adds others. Writes a parameters file (the
nominal values, the fitted ones replaced) that every node and ``validate`` take as it is, and a
report with standard errors and correlations. Exit 0: converged and supported by the data; 1:
not converged, or a parameter the recording cannot separate from another (named: nothing is
written then but the report); 2: the bag or an option cannot be used.
"""

import argparse
import datetime
import json
import math
import sys
from typing import Sequence

import numpy as np

from shaker_twin import topics
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.reader import Bag
from shaker_twin.bags.recording import recording_windows
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (add_params_file, CommandParser, number, output_file,
                                     output_folder, per_tray)
from shaker_twin.cli.terminal import LiveBlock, progress_bar
from shaker_twin.model.errors import GeometryError
from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.rig.calibration import (Calibration, CalibrationFeed, CalibrationResult,
                                               MIN_CYCLES)
from shaker_twin.parameters.machine import (crank_settings_from_params_file,
                                            linkage_from_params_file, parameters_file_text,
                                            resolve_params_file)
from shaker_twin.parameters.registry import NODE_PARAMETERS
from shaker_twin.process import CommandError, EXIT_CHECK_FAILED, EXIT_OK

PROG = 'calibrate'
#: What is fitted unless told otherwise (the contract's defaults).
DEFAULT_FIT = ('crank.angle_offset', 'geometry.l_oa', 'geometry.l_kf', 'geometry.l_lq')


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description='Fit the twin to a rig recording (encoder '
                           'and accelerometers): geometry, encoder offset, sensor lags.')
    parser.add_argument('bag', help='rosbag2 folder (mcap or sqlite3) of the rig')
    parser.add_argument('-o', '--output', required=True, metavar='FILE.yaml', type=output_file,
                        help='the fitted parameters file to write')
    add_params_file(parser, 'the nominal geometry and encoder')
    parser.add_argument('--report', metavar='FILE.json', type=output_file,
                        help='write the report as JSON')
    parser.add_argument('--fit', action='extend', nargs='+', default=[], metavar='NAME',
                        help='fit these too: geometry.<name>, imu.<tray>.lag_ms, '
                        'imu.<tray>.mounting.<roll|pitch|yaw> (where the messages mark the '
                        'orientation unknown)')
    parser.add_argument('--plots', metavar='DIR', type=output_folder,
                        help="write each tray's residuals before and after the fit as PNG")
    parser.add_argument('--mounting', action='append', default=[], metavar='TRAY=R,P,Y',
                        type=per_tray(3, '--mounting', 100.0),
                        help='accelerometer mounting (roll, pitch, yaw in machine_frame, rad) '
                        'where the Imu messages mark their orientation unknown; the start '
                        'of a fitted mounting')
    parser.add_argument('--namespace', default='/', help="the topics' namespace in the bag")
    parser.add_argument('--window-s', type=number(1e-3, 1e6), default=10.0, metavar='SECONDS',
                        help='bag time read at once; memory is bounded by it, not by the bag')
    return parser


def _feed(args, settings) -> CalibrationFeed:
    """Read the bag into the accelerometer Grams, window by window."""
    feed = CalibrationFeed(settings)
    with Bag(args.bag, args.namespace, settings.joint) as bag:
        if bag.topic(topics.CRANK) is None:
            raise BagError(f'{args.bag}: no encoder: no {topics.CRANK} topic under namespace '
                           f'{args.namespace!r}; topics: {", ".join(sorted(bag.topics))}')
        if not any(bag.topic(topics.rig_imu(tray)) is not None for tray in TRAYS):
            raise BagError(f'{args.bag}: no accelerometer: none of '
                           + ', '.join(topics.rig_imu(tray) for tray in TRAYS))
        screen = LiveBlock(sys.stderr) if sys.stderr.isatty() else None
        total, done = (bag.end_time - bag.start_time) * 1e-9, 0.0
        for window in recording_windows(bag, int(args.window_s * 1e9)):
            done = min(done + args.window_s, total)
            if screen is not None:
                screen.show([progress_bar(PROG, done, total)])
            try:
                feed.add(window)
            except ValueError as error:
                raise BagError(f'{args.bag}: {error}') from None
        if screen is not None:
            screen.show([])
            screen.close()
    return feed


def _check_usable(args, feed: CalibrationFeed, fitted: list[str], mountings: dict) -> None:
    if feed.crank_count < 2:
        raise BagError(f'{args.bag}: {topics.CRANK} has {feed.crank_count} usable samples')
    used = {tray: gram for tray, gram in feed.grams.items() if gram.samples}
    if not used or max(gram.cycles for gram in used.values()) < 1.0:
        raise BagError(f'{args.bag}: the crank never reached a steady speed while the '
                       'accelerometers recorded (calibrate fits steady running: |epsilon| '
                       'under 1 % of omega^2, above 0.5 Hz)')
    cycles = min(gram.cycles for gram in used.values())
    if cycles < MIN_CYCLES:
        raise BagError(f'{args.bag}: {cycles:.1f} steady crank cycles; calibrate needs at least '
                       f'{MIN_CYCLES:g}')
    for tray, gram in used.items():
        fits_mounting = any(name.startswith(f'imu.{tray}.mounting.') for name in fitted)
        if not gram.in_machine_frame and tray not in mountings and not fits_mounting:
            raise BagError(f'{args.bag}: {topics.rig_imu(tray)} marks its orientation unknown: '
                           f'give --mounting {tray}=ROLL,PITCH,YAW or fit it (--fit '
                           f'imu.{tray}.mounting.yaw ...)')


def _parameters_file(args, result: CalibrationResult) -> str:
    """Return the fitted parameters file: every node's nominal values, the fitted replaced."""
    nominal = resolve_params_file(args.params_file)
    kinematics = {spec.name for spec in NODE_PARAMETERS['kinematics']}
    changes = {parameter.name: float(value) for parameter, value in
               zip(result.parameters, result.fitted) if parameter.name in kinematics}
    fitted = ', '.join(f'{p.name} {v:.9g} +- {s:.2g}' for p, v, s in
                       zip(result.parameters, result.fitted, result.std_error)
                       if p.name in changes)
    header = (f'# calibrate: {args.bag}, {datetime.date.today().isoformat()}; nominal '
              f'{nominal}\n# fitted: {fitted}\n# rms residual {result.rms_before:.4g} -> '
              f'{result.rms_after:.4g} m/s^2; the report has the correlations\n')
    return parameters_file_text(nominal, changes, header)


def _report(args, result: CalibrationResult, feed: CalibrationFeed) -> dict:
    names = [p.name for p in result.parameters]
    refused = set(result.inseparable)
    return {
        'bag': str(args.bag),
        'parameters': {p.name: {'nominal': p.nominal,
                                'fitted': None if p.name in refused else float(v),
                                'std_error': None if p.name in refused else float(s),
                                'unit': p.unit}
                       for p, v, s in zip(result.parameters, result.fitted, result.std_error)},
        'rms_residual_before_mps2': result.rms_before,
        'rms_residual_after_mps2': result.rms_after,
        'correlations': {first: {second: float(result.correlations[i, j])
                                 for j, second in enumerate(names) if j != i}
                         for i, first in enumerate(names)},
        'warnings': list(result.warnings),
        'converged': result.converged,
        'solver_message': result.message,
        'samples': result.samples,
        'steady_cycles': result.cycles,
        'crank_samples': feed.crank_count,
        'crank_dropped': feed.crank_dropped,
    }


def _print(result: CalibrationResult) -> None:
    print(f'{PROG}: {sum(result.samples.values())} accelerometer samples of '
          f'{", ".join(result.samples)} over {result.cycles:.0f} steady crank cycles')
    print(f'  {"parameter":30s} {"nominal":>12s} {"fitted":>14s} {"std error":>10s}  change')
    for parameter, value, error in zip(result.parameters, result.fitted, result.std_error):
        change = (f'{100 * (value - parameter.nominal) / parameter.nominal:+.3f} %'
                  if parameter.nominal and parameter.unit == 'm' else
                  f'{value - parameter.nominal:+.5g} {parameter.unit}')
        print(f'  {parameter.name:30s} {parameter.nominal:12.6g} {value:14.9g} {error:10.2g}  '
              f'{change}')
    print(f'  rms residual {result.rms_before:.4f} -> {result.rms_after:.4f} m/s^2')
    for warning in result.warnings:
        print(f'{PROG}: warning: {warning}')


def _plots(folder, calibration: Calibration, result: CalibrationResult, feed) -> list[str]:
    from shaker_twin.cli.plots import write_calibration_plots
    residuals = {}
    for tray, gram in calibration.grams.items():
        if not gram.recent:
            continue
        recent = np.vstack(gram.recent)
        angle, speed, acceleration, force = (recent[:, 0], recent[:, 1], recent[:, 2],
                                             recent[:, 3:6])
        before_after = []
        for values in (calibration.nominal, result.fitted):
            rotation, _ = calibration.rotation(tray, values)
            measured = force @ rotation.T
            measured[:, 2] -= STANDARD_GRAVITY
            linkage = calibration.linkage(values)
            model = linkage.solve(angle + calibration.shift(tray, values), speed,
                                  acceleration).tray(tray).acceleration
            before_after.append(np.column_stack([measured[:, 0] - model[:, 0],
                                                 measured[:, 2] - model[:, 1]]))
        residuals[tray] = (np.mod(angle, 2 * math.pi), *before_after)
    return [str(path) for path in write_calibration_plots(folder, residuals)]


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    fitted = list(dict.fromkeys([*DEFAULT_FIT, *args.fit]))
    geometry = linkage_from_params_file(args.params_file).geometry
    settings = crank_settings_from_params_file(args.params_file)
    mountings = {tray: tuple(values) for tray, values in args.mounting}
    feed = _feed(args, settings)
    _check_usable(args, feed, fitted, mountings)
    try:
        calibration = Calibration(geometry, feed.grams, fitted, mountings,
                                  settings.angle_offset)
    except ValueError as error:
        raise CommandError(str(error)) from None
    result = calibration.fit()
    _print(result)
    report = _report(args, result, feed)
    problems = []
    if not result.converged:
        problems.append(f'the fit did not converge: {result.message}')
    if result.inseparable:
        problems.append('this recording cannot tell apart ' + ', '.join(result.inseparable)
                        + ': fit fewer of them (or record more trays)')
    if not problems:
        try:
            calibration.linkage(result.fitted)
        except GeometryError as error:
            problems.append(f'the fitted geometry does not assemble: {error}')
    if args.plots:
        report['plots'] = _plots(args.plots, calibration, result, feed)
    report['pass'] = not problems
    report['problems'] = problems
    if args.report:
        with open(args.report, 'w', encoding='utf-8') as stream:
            json.dump(report, stream, indent=2)
    if problems:
        for problem in problems:
            print(f'{PROG}: {problem}; {args.output} not written')
        return EXIT_CHECK_FAILED
    with open(args.output, 'w', encoding='utf-8') as stream:
        stream.write(_parameters_file(args, result))
    print(f'{PROG}: wrote {args.output}' + (f' and {args.report}' if args.report else ''))
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``calibrate``; see ``calibrate --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
