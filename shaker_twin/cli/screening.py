# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``screening``: what the three trays deliver at an operating point -- offline, no ROS graph.

Per operating point (a crank frequency and a feed rate), each tray's conveying speed,
residence time, bed depth and flows in, through its screen and over its end, each screen's
cut size, sharpness, undersize recovery and capacity, and the three products' flows and
sizes. ``--json`` prints one JSON object instead (docs/material.md has its fields);
``--plot DIR`` draws the partition curves and, over the frequencies, the products and cuts.
A tray that does not convey is said on stderr and the exit code is 1. The model is
:mod:`shaker_twin.model.material`.
"""

import argparse
import json
import sys
import time
from typing import Sequence

import numpy as np

from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (add_params_file, CommandParser, non_negative,
                                     output_folder, positive)
from shaker_twin.model.material.flow import CASCADE
from shaker_twin.model.material.properties import MATERIAL_PARAMETERS
from shaker_twin.model.mechanism.speed_law import MAX_FREQUENCY_HZ
from shaker_twin.model.monitoring.limits import LEVEL_NAMES
from shaker_twin.parameters.files import check_parameters_file
from shaker_twin.parameters.machine import material_model, resolve_params_file
from shaker_twin.process import EXIT_CHECK_FAILED, EXIT_OK

PROG = 'screening'
#: kg/s to kg/h, the unit the tables speak in.
PER_HOUR = 3600.0
_FEED_RATE = next(spec for spec in MATERIAL_PARAMETERS if spec.name == 'feed.rate')


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog=PROG, description='What the trays deliver: conveying, screening and the three '
        'products at each operating point, from the material and decks of the parameters '
        'file.')
    parser.add_argument('--frequency', type=positive(MAX_FREQUENCY_HZ), nargs='+',
                        metavar='HZ', help="crank frequencies (default: crank_driver's "
                        'frequency_hz from the parameters file)')
    parser.add_argument('--feed-rate', type=non_negative(_FEED_RATE.maximum), metavar='KG_S',
                        help='feed onto the upper tray [kg/s] (default: feed.rate from the '
                        'parameters file)')
    parser.add_argument('--json', action='store_true',
                        help='print one JSON object (SI units) instead of the tables')
    parser.add_argument('--plot', metavar='DIR', type=output_folder,
                        help='write partition curves and products against frequency as PNGs')
    add_params_file(parser, 'the geometry, deck angles, material, decks and screens')
    return parser


def _optional(value, scale: float, spec: str) -> str:
    return '-' if value is None else format(value * scale, spec)


def _mm(value) -> str:
    return _optional(value, 1000.0, '.2f')


def _table(point: dict, material) -> list[str]:
    head = (f'{"tray":<13s}{"speed":>7s}{"resid.":>8s}{"bed":>7s}{"in":>8s}{"through":>9s}'
            f'{"over end":>9s}{"d50":>7s}{"sharp":>7s}{"recov.":>8s}{"capacity":>10s}  level')
    units = (f'{"":<13s}{"m/s":>7s}{"s":>8s}{"mm":>7s}{"kg/h":>8s}{"kg/h":>9s}{"kg/h":>9s}'
             f'{"mm":>7s}{"":>7s}{"%":>8s}{"kg/h":>10s}')
    lines = [f'{point["frequency_hz"]:g} Hz, feed {point["feed_rate_kg_s"] * PER_HOUR:.1f} kg/h',
             head, units]
    for tray in CASCADE:
        figures = point['trays'][tray]
        cells = [_optional(figures['residence_s'], 1.0, '.1f'), _mm(figures['bed_depth_m']),
                 f'{figures["rate_in_kg_s"] * PER_HOUR:.1f}',
                 f'{figures["rate_through_kg_s"] * PER_HOUR:.1f}',
                 f'{figures["rate_over_end_kg_s"] * PER_HOUR:.1f}', _mm(figures['d50_m']),
                 _optional(figures['sharpness'], 1.0, '.2f'),
                 _optional(figures['undersize_recovery'], 100.0, '.1f'),
                 _optional(figures['capacity_feed_kg_s'], PER_HOUR, '.4g')]
        widths = (8, 7, 8, 9, 9, 7, 7, 8, 10)
        lines.append(f'{tray:<13s}{figures["speed_m_s"]:7.3f}'
                     + ''.join(f'{cell:>{width}s}' for cell, width in zip(cells, widths))
                     + f'  {LEVEL_NAMES[figures["level"]]}: {figures["message"]}')
    products = []
    for tray in CASCADE:
        product = point['products'][tray]
        fractions = np.asarray(product['mass_fractions'])
        mean = float(fractions @ material.sizes) if product['rate_kg_s'] > 0.0 else None
        products.append(f'{tray} {product["rate_kg_s"] * PER_HOUR:.1f} kg/h'
                        + ('' if mean is None else f' (mean size {mean * 1000:.2f} mm)'))
    lines.append('products: ' + ', '.join(products))
    return lines


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    started = time.perf_counter()
    path = resolve_params_file(args.params_file)
    overrides = {} if args.feed_rate is None else {'feed.rate': args.feed_rate}
    model = material_model(path, overrides=overrides)
    frequencies = args.frequency
    if frequencies is None:
        frequencies = [check_parameters_file(path, 'crank_driver').get('frequency_hz', 10.0)]
    feed_rate = float(check_parameters_file(path, 'material').get('feed.rate',
                                                                  _FEED_RATE.default)) \
        if args.feed_rate is None else args.feed_rate
    prediction = model.predict(frequencies, feed_rate)
    points = model.operating_points(prediction)
    elapsed = time.perf_counter() - started
    material = model.material
    if args.json:
        print(json.dumps({'sizes_m': [float(size) for size in material.sizes],
                          'operating_points': points}, indent=1))
    else:
        print(f'shaker_twin screening: {len(material.sizes)} size classes, '
              f'{material.sizes[0] * 1000:g} to {material.sizes[-1] * 1000:g} mm; friction '
              f'{material.friction:g}; decks: ' + ', '.join(
                  f'{tray} {model.decks[tray].screen.kind}'
                  + ('' if model.decks[tray].screen.is_plain
                     else f' {model.decks[tray].screen.aperture * 1000:g} mm')
                  for tray in CASCADE))
        for point in points:
            print()
            for line in _table(point, material):
                print(line)
        print()
        print('resid.: residence time; bed: mean depth; d50: cut size; sharp: d75/d25 (1 is a '
              'perfect cut); recov.: undersize passed; capacity: the feed at which the '
              'recovery falls by 5 %')
        print(f'computed in {elapsed:.2f} s')
    if args.plot:
        from shaker_twin.cli.plots import write_screening_plots
        for written in write_screening_plots(args.plot, material.sizes, points):
            print(f'wrote {written}', file=sys.stderr if args.json else sys.stdout)
    sys.stdout.flush()
    stalled = [(point['frequency_hz'], tray, point['trays'][tray]['message'])
               for point in points for tray in CASCADE if not point['trays'][tray]['conveyed']]
    for frequency, tray, message in stalled:
        print(f'{PROG}: at {frequency:g} Hz the {tray} tray: {message}',
              file=sys.stderr)
    return EXIT_CHECK_FAILED if stalled else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``screening``; see ``screening --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
