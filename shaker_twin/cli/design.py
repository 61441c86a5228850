# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``design``: the parameters that give the figures you ask for -- offline, no ROS graph.

Free some of the machine's parameters within bounds (``--free frequency_hz=6:14``), then ask
for targets (``--target upper.peak_g_x=2.5``) or an objective (``--maximize
products.lower.rate_kg_s``), with constraints (``--constraint 'drive.peak_power_w<=30'``).
The result is a parameters file (``-o``) that runs as it is with ``bringup --params-file`` and
``screening --params-file``, and a table of the figures achieved beside what was asked
(``--json``: the same as JSON). ``--pareto A,B`` traces the trade-off between two figures
instead, and ``--plot DIR`` draws it. A target that cannot be reached, or constraints that
cannot all hold: exit 1, the nearest values found and what binds, no file written. The model
is :mod:`shaker_twin.model.design`; docs/design.md has the figures, methods and limits.
"""

import argparse
import datetime
import json
import math
import sys
import textwrap
import time
from typing import Sequence

from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (add_params_file, CommandParser, number, output_file,
                                     output_folder)
from shaker_twin.model.design.figures import DESIGN_PARAMETERS, FIGURES
from shaker_twin.model.design.search import (DesignError, DesignProblem, DesignResult,
                                             pareto_front, ParetoFront, parse_constraint,
                                             parse_free, parse_target, solve,
                                             TARGET_TOLERANCE)
from shaker_twin.parameters.machine import (machine_parameters, parameters_file_text,
                                            resolve_params_file)
from shaker_twin.process import EXIT_CHECK_FAILED, EXIT_OK

PROG = 'design'


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog=PROG, description='Find the parameters that meet targets or maximize or minimize a '
        'figure, within constraints: writes a parameters file for bringup and screening.',
        epilog='figures: ' + ', '.join(FIGURES) + '. free parameters: '
        + ', '.join(DESIGN_PARAMETERS) + '. docs/design.md explains them.')
    parser.add_argument('--free', action='append', default=[], metavar='NAME=LOW:HIGH',
                        help='a parameter the design may change, and its range (repeatable)')
    goal = parser.add_mutually_exclusive_group()
    goal.add_argument('--target', action='append', default=[], metavar='FIGURE=VALUE',
                      help='a figure to meet (repeatable)')
    goal.add_argument('--maximize', metavar='FIGURE', help='a figure to make as large as can be')
    goal.add_argument('--minimize', metavar='FIGURE', help='a figure to make as small as can be')
    goal.add_argument('--pareto', metavar='A,B',
                      help='trace the trade-off between two figures (each larger is better; '
                      'prefix min: where smaller is): the non-dominated designs of a sample')
    parser.add_argument('--constraint', action='append', default=[],
                        metavar="'FIGURE<=VALUE'",
                        help="a figure's bound: FIGURE<=VALUE or FIGURE>=VALUE (repeatable)")
    parser.add_argument('-o', '--output', metavar='FILE.yaml', type=output_file,
                        help='the parameters file to write (not with --pareto)')
    parser.add_argument('--json', action='store_true',
                        help='print the result as one JSON object instead of the tables')
    parser.add_argument('--tolerance', type=number(1e-9, 0.5), default=TARGET_TOLERANCE,
                        metavar='SHARE', help='relative error within which a target is met '
                        f'(default {TARGET_TOLERANCE:g}: 0.1 %%)')
    parser.add_argument('--samples', type=number(8, 65536, integer=True), default=256,
                        metavar='N', help='--pareto: designs sampled (default 256)')
    parser.add_argument('--plot', metavar='DIR', type=output_folder,
                        help='--pareto: write the trade-off as a PNG')
    parser.add_argument('--seed', type=number(0, 2 ** 32 - 1, integer=True), default=0,
                        metavar='N', help="the search's random seed (default 0: reproducible)")
    add_params_file(parser, 'the machine to start from (its geometry, speed, decks, material)')
    return parser


def _pareto_figures(text: str) -> tuple[tuple[str, str], tuple[bool, bool]]:
    parts = [part.strip() for part in text.split(',')]
    if len(parts) != 2 or not all(parts):
        raise DesignError(f'--pareto takes two figures, A,B, got {text!r}')
    names, larger = [], []
    for part in parts:
        smaller = part.startswith('min:')
        name = part.split(':', 1)[1] if part.startswith(('min:', 'max:')) else part
        if name not in FIGURES:
            raise DesignError(f'--pareto: unknown figure {name!r}; known: ' + ', '.join(FIGURES))
        names.append(name)
        larger.append(not smaller)
    if names[0] == names[1]:
        raise DesignError(f'--pareto needs two different figures, got {text!r}')
    return (names[0], names[1]), (larger[0], larger[1])


def _problem(args, base: dict) -> DesignProblem:
    free = [parse_free(text, DESIGN_PARAMETERS) for text in args.free]
    names = [item.name for item in free]
    repeated = sorted({name for name in names if names.count(name) > 1})
    if repeated:
        raise DesignError('--free names a parameter twice: ' + ', '.join(repeated))
    targets = dict(parse_target(text) for text in args.target)
    objective = args.maximize or args.minimize
    if args.pareto:
        objective = _pareto_figures(args.pareto)[0][0]
    if not targets and not objective:
        raise DesignError('say what to design for: --target FIGURE=VALUE, --maximize FIGURE, '
                          '--minimize FIGURE or --pareto A,B')
    if args.pareto and args.output:
        raise DesignError('--pareto traces many designs and writes no parameters file: drop -o '
                          '(pick a point of the trade-off and design it with --target)')
    if not args.pareto and not args.output:
        raise DesignError('-o FILE.yaml is required: the parameters file to write')
    return DesignProblem(base, free, targets, objective, maximize=not args.minimize,
                         constraints=[parse_constraint(text) for text in args.constraint],
                         tolerance=args.tolerance)


def _format(value: float | None) -> str:
    return '-' if value is None or not math.isfinite(value) else f'{value:.6g}'


def _report_lines(result: DesignResult, elapsed: float) -> list[str]:
    problem = result.problem
    lines = [f'{"free parameter":<34s}{"low":>12s}{"high":>12s}{"value":>14s}']
    for free in problem.free:
        lines.append(f'{free.name:<34s}{free.low:>12.6g}{free.high:>12.6g}'
                     f'{_format(result.free_values[free.name]):>14s}')
    for name, value in result.parameters.items():
        if name not in result.free_values:
            lines.append(f'{name:<34s}{"(follows the free geometry)":>24s}{_format(value):>14s}')
    lines += ['', f'{"figure":<34s}{"asked":>16s}{"achieved":>14s}  verdict']
    for name, target in problem.targets.items():
        achieved = result.figures.get(name, math.nan)
        error = abs(achieved - target) / max(abs(target), 1e-12)
        verdict = (f'met ({error * 100:.3g} % off)' if error <= problem.tolerance
                   else f'NOT met ({error * 100:.3g} % off)') if math.isfinite(achieved) \
            else 'NOT met (no value)'
        lines.append(f'{name:<34s}{"= " + format(target, "g"):>16s}{_format(achieved):>14s}  '
                     f'{verdict}')
    if problem.objective:
        sense = 'maximize' if problem.maximize else 'minimize'
        lines.append(f'{problem.objective:<34s}{sense:>16s}'
                     f'{_format(result.figures.get(problem.objective)):>14s}')
    for constraint in problem.constraints:
        achieved = result.figures.get(constraint.figure, math.nan)
        holds = str(constraint) not in result.broken
        verdict = ('holds, binds' if str(constraint) in result.binding else 'holds') if holds \
            else 'BROKEN'
        asked = f'{"<=" if constraint.at_most else ">="} {constraint.bound:g}'
        lines.append(f'{constraint.figure:<34s}{asked:>16s}{_format(achieved):>14s}  {verdict}')
    lines += ['', 'every figure at this design:']
    groups: dict[str, list[str]] = {}
    for name, value in result.figures.items():
        group, _, figure = name.rpartition('.')
        groups.setdefault(group, []).append(f'{figure} {_format(value)}')
    for group, figures in groups.items():
        lines += textwrap.wrap(', '.join(figures), width=99,
                               initial_indent=f'  {group + ":":<23s}',
                               subsequent_indent=' ' * 25)
    lines.append(f'searched {result.evaluations} candidates in {result.batches} batches, '
                 f'{elapsed:.1f} s')
    return lines


def _failure(result: DesignResult) -> str:
    problem = result.problem
    if result.refused:
        return f'no design found that can be built: {result.refused}'
    if not result.feasible:
        nearest = ', '.join(f'{c.figure} {_format(result.figures.get(c.figure))}'
                            for c in problem.constraints if str(c) in result.broken)
        return (f'the constraints cannot all hold within the free ranges: '
                f'{", ".join(result.broken)} broken at best ({nearest})')
    missed = [f'{name} = {target:g} (nearest {_format(result.figures.get(name))})'
              for name, target in problem.targets.items()
              if not abs(result.figures.get(name, math.nan) - target)
              <= problem.tolerance * max(abs(target), 1e-12)]
    binds = f'; what binds: {", ".join(result.binding)}' if result.binding else ''
    return f'cannot reach {", ".join(missed)} within the free ranges{binds}'


def _header(args, result: DesignResult) -> str:
    problem = result.problem
    asked = ([f'{name} = {value:g}' for name, value in problem.targets.items()]
             + ([f'{"maximize" if problem.maximize else "minimize"} {problem.objective}']
                if problem.objective else [])
             + [str(c) for c in problem.constraints])
    free = ', '.join(f'{name} {value:.9g}' for name, value in result.parameters.items())
    return (f'# design: {datetime.date.today().isoformat()}, from '
            f'{resolve_params_file(args.params_file)}\n# asked: {"; ".join(asked)}\n'
            f'# free: {free}\n# the table of figures: design ... --json, or screening and '
            f'sweep with this file\n')


def _pareto_lines(front: ParetoFront, elapsed: float) -> list[str]:
    a, b = front.figures
    lines = [f'trade-off {a} against {b}: {len(front.values)} non-dominated of '
             f'{len(front.sampled)} feasible designs ({front.evaluations} sampled)',
             f'{a:>30s}{b:>30s}  free parameters']
    for values, free in zip(front.values, front.free_values):
        lines.append(f'{_format(values[0]):>30s}{_format(values[1]):>30s}  '
                     + ', '.join(f'{_format(value)}' for value in free))
    lines.append(f'computed in {elapsed:.1f} s')
    return lines


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    started = time.perf_counter()
    base = machine_parameters(args.params_file)
    problem = _problem(args, base)
    if args.pareto:
        figures, larger = _pareto_figures(args.pareto)
        front = pareto_front(problem, figures, larger, args.samples, args.seed)
        elapsed = time.perf_counter() - started
        if args.json:
            print(json.dumps({'figures': list(figures), 'larger_is_better': list(larger),
                              'free': [free.name for free in problem.free],
                              'front': [{'figures': [float(v) for v in values],
                                         'free': [float(v) for v in free]}
                                        for values, free in zip(front.values,
                                                                front.free_values)],
                              'feasible_sampled': len(front.sampled),
                              'sampled': front.evaluations}, indent=1))
        else:
            for line in _pareto_lines(front, elapsed):
                print(line)
        if args.plot:
            from shaker_twin.cli.plots import write_pareto_plot
            written = write_pareto_plot(args.plot, front, [free.name for free in problem.free])
            print(f'wrote {written}', file=sys.stderr if args.json else sys.stdout)
        if not len(front.values):
            print(f'{PROG}: no sampled design holds every constraint', file=sys.stderr)
            return EXIT_CHECK_FAILED
        return EXIT_OK
    result = solve(problem, args.seed)
    elapsed = time.perf_counter() - started
    if args.json:
        print(json.dumps({**result.as_dict(), 'output': args.output if result.success else None,
                          'elapsed_s': elapsed}, indent=1))
    else:
        for line in _report_lines(result, elapsed):
            print(line)
    sys.stdout.flush()
    if not result.success:
        print(f'{PROG}: {_failure(result)}; {args.output} not written', file=sys.stderr)
        return EXIT_CHECK_FAILED
    text = parameters_file_text(args.params_file, result.parameters, _header(args, result))
    with open(args.output, 'w', encoding='utf-8') as stream:
        stream.write(text)
    if not args.json:
        print(f'wrote {args.output}: run it with bringup --params-file {args.output} (or '
              f'screening, sweep)')
    return EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``design``; see ``design --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
