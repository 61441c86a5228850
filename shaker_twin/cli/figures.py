# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``figures``: the model's figures at an operating point, beside the paper's where it has them."""

import argparse
import json
import math
import sys
from typing import Sequence

from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import add_params_file, CommandParser, output_file, positive
from shaker_twin.model.mechanism.figures import cycle_figures, STANDARD_GRAVITY
from shaker_twin.model.mechanism.kinematics import TRAY_HINGES, TRAYS
from shaker_twin.model.mechanism.paper import (compare_with_paper, Comparison, PAPER_FREQUENCY_HZ,
                                               READING_TOLERANCE)
from shaker_twin.model.mechanism.speed_law import MAX_FREQUENCY_HZ
from shaker_twin.parameters.machine import linkage_from_params_file, resolve_params_file
from shaker_twin.process import EXIT_OK

PROG = 'figures'


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog=PROG, description="Print the conveyor model's figures for one crank cycle at a "
        "constant frequency; at the paper's 10 Hz, beside the figures the paper reports.")
    add_params_file(parser, "the geometry (the package's is the paper's)")
    parser.add_argument('--frequency', type=positive(MAX_FREQUENCY_HZ), default=PAPER_FREQUENCY_HZ,
                        metavar='HZ',
                        help="crank frequency in Hz (default: %(default)s, the paper's)")
    parser.add_argument('--json', metavar='FILE', type=output_file,
                        help='also write every figure, SI units, to FILE as JSON')
    return parser


def _table(figures, comparisons) -> list[str]:
    lines = []
    header = f'{"":18s}{"":6s}' + ''.join(
        f'{f"{tray} ({TRAY_HINGES[tray]})":>26s}' for tray in TRAYS)
    lines.append(header)
    lines.append(f'{"quantity":18s}{"unit":6s}' + f'{"model":>10s}{"paper":>9s}{"dev":>7s}' * 3)
    by_quantity: dict[tuple[str, str], dict[str, Comparison]] = {}
    for row in comparisons:
        by_quantity.setdefault((row.quantity, row.unit), {})[row.tray] = row
    for (quantity, unit), rows in by_quantity.items():
        cells = []
        for tray in TRAYS:
            row = rows.get(tray)
            if row is None:
                cells.append(f'{"":>26s}')
                continue
            mark = ' ' if row.within else '!'
            if row.reading_low != 0.0:
                cells.append(f'{row.model:>10.4g}{row.paper:>9s}{row.deviation:>+6.0%}{mark}')
            else:
                cells.append(f'{row.model:>10.2f}{row.paper:>9s}{row.deviation:>+6.2f}{mark}')
        lines.append(f'{quantity:18s}{unit:6s}' + ''.join(cells))
    return lines


def _summary(figures) -> list[str]:
    lines = [f'{"at this operating point":30s}' + ''.join(f'{tray:>14s}' for tray in TRAYS)]
    rows = [
        ('peak |a_x| [g]', lambda f: f'{f.peak_acceleration_g[0]:.3f}'),
        ('peak a_z up / down [g]',
         lambda f: f'{f.acceleration_max[1] / STANDARD_GRAVITY:.3f}/'
                   f'{-f.acceleration_min[1] / STANDARD_GRAVITY:.3f}'),
        ('throw number', lambda f: f'{f.throw_number:.3f}'),
        ('stroke x / z [mm]', lambda f: f'{f.stroke[0] * 1e3:.2f}/{f.stroke[1] * 1e3:.2f}'),
        ('path slope [deg]', lambda f: f'{f.path_slope:.1f}'),
    ]
    for label, cell in rows:
        lines.append(f'{label:30s}' + ''.join(f'{cell(figures[t]):>14s}' for t in TRAYS))
    return lines


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    params_file = resolve_params_file(args.params_file)
    linkage = linkage_from_params_file(params_file)
    figures = cycle_figures(linkage, args.frequency)
    omega = 2.0 * math.pi * args.frequency
    geometry = linkage.geometry
    print(f'shaker_twin model: crank at {args.frequency:g} Hz ({omega:.2f} rad/s), branch '
          f'{geometry.branch}, l_oa {geometry.l_oa * 1e3:g} mm; hinges in machine_frame '
          f'(x along the conveyor, z up); g0 = {STANDARD_GRAVITY} m/s^2')
    print(f'geometry from {params_file}')
    paper_point = args.frequency == PAPER_FREQUENCY_HZ and not args.params_file
    if paper_point:
        comparisons = compare_with_paper(figures)
        print()
        print('Against the paper (Korendiy et al. 2025, Figs. 3-4; velocity and acceleration '
              'as +/- amplitudes):')
        for line in _table(figures, comparisons):
            print(line)
        inside = sum(row.within for row in comparisons)
        print(f"{inside} of {len(comparisons)} figures within the paper's reading precision "
              f'({READING_TOLERANCE:.0%}, or between a reading and the value implied')
        print('by its own amplitude); "!" marks the others.')
    print()
    for line in _summary(figures):
        print(line)
    if args.json:
        report = {'frequency_hz': args.frequency, 'geometry': geometry.as_parameters(),
                  'trays': {tray: figures[tray].as_dict() for tray in TRAYS}}
        with open(args.json, 'w', encoding='utf-8') as stream:
            json.dump(report, stream, indent=2)
    sys.stdout.flush()
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``figures``; see ``figures --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
