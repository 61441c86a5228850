# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: how long one design takes, and how it grows with the number of free parameters.

Designs from the package's parameters file, each timed once (the search is seeded, so each
run does the same work), beside a fixed pure-Python reference workload timed in the same run:
a kinematic target with 1, 2, 3 and 4 free parameters (geometry and speed), and a material
objective (the lower product's flow, maximized) with 1, 2 and 3. Each row says the
candidates the search evaluated, in how many batches, and whether it succeeded; the material
rows also the best of a full grid over the same variables, timed too. Goal: one design with
one or two free parameters <= 10 s.

    python -m benchmarks.bench_design [--update BENCHMARKS.md]
"""

import time

import numpy as np

from benchmarks.report import benchmark_parser, publish, reference_workload
from shaker_twin.model.design.figures import evaluate
from shaker_twin.model.design.search import DesignProblem, FreeParameter, grid, solve
from shaker_twin.parameters.machine import machine_parameters

SECTION = 'design'
#: Free parameters, added one at a time.
KINEMATIC_FREE = [FreeParameter('geometry.l_oa', 0.001, 0.004),
                  FreeParameter('frequency_hz', 6.0, 14.0),
                  FreeParameter('geometry.l_kf', 0.06, 0.12),
                  FreeParameter('trays.upper.deck_angle', -0.2, 0.2)]
#: One target figure per free parameter, each moved by the parameter beside it (the crank OA
#: and the speed both scale the g-levels, the power tells them apart); their values are the
#: figures of a machine inside the box (HIDDEN), which the search must find again.
KINEMATIC_TARGETS = ['upper.peak_g_x', 'drive.peak_power_w', 'intermediate.peak_g_z',
                     'upper.throw_number']
HIDDEN = {'geometry.l_oa': 0.0025, 'frequency_hz': 11.0, 'geometry.l_kf': 0.1,
          'trays.upper.deck_angle': 0.05}
MATERIAL_FREE = [FreeParameter('frequency_hz', 8.0, 13.0),
                 FreeParameter('trays.upper.deck_angle', -0.1, 0.1),
                 FreeParameter('trays.intermediate.deck_angle', -0.1, 0.1)]
#: Grid points per free parameter of the material rows' comparison grid.
GRID_POINTS = {1: 101, 2: 21, 3: 9}


def _row(kind: str, problem: DesignProblem, reference: float, figure: str,
         compare: bool) -> str:
    started = time.perf_counter()
    result = solve(problem)
    elapsed = time.perf_counter() - started
    cells = [kind, str(len(problem.free)), f'{elapsed:.2f}', f'{elapsed / reference:.0f}',
             str(result.evaluations), str(result.batches), 'yes' if result.success else 'NO',
             f'{result.figures[figure]:.7g}']
    if compare:
        started = time.perf_counter()
        _, found = grid(problem, [GRID_POINTS[len(problem.free)]] * len(problem.free))
        grid_elapsed = time.perf_counter() - started
        best = float(np.nanmax(found.values[figure]))
        cells += [f'{best:.7g} ({len(found.values[figure])} points, {grid_elapsed:.1f} s)']
    else:
        error = max(abs(result.figures[name] - value) / value
                    for name, value in problem.targets.items())
        cells += [f'largest target error {error:.1e}']
    return '| ' + ' | '.join(cells) + ' |'


def design_speed() -> list[str]:
    """Time the designs; return the table's lines."""
    base = machine_parameters(None)
    reference = reference_workload()
    rows = ['| design | free | time [s] | time / reference | candidates | batches | success '
            '| figure | check |', '| --- | --- | --- | --- | --- | --- | --- | --- | --- |']
    hidden = evaluate([{**base, **HIDDEN}], KINEMATIC_TARGETS).candidate(0)
    targets = [(name, hidden[name]) for name in KINEMATIC_TARGETS]
    for count in range(1, len(KINEMATIC_FREE) + 1):
        problem = DesignProblem(base, KINEMATIC_FREE[:count], targets=dict(targets[:count]))
        rows.append(_row('kinematic targets', problem, reference, targets[0][0], False))
    for count in range(1, len(MATERIAL_FREE) + 1):
        problem = DesignProblem(base, MATERIAL_FREE[:count], objective='products.lower.rate_kg_s')
        rows.append(_row('maximize products.lower.rate_kg_s', problem, reference,
                         'products.lower.rate_kg_s', True))
    after = reference_workload()
    rows += ['', f'Reference workload (a fixed pure-Python loop): {reference * 1000:.1f} ms '
             f'before, {after * 1000:.1f} ms after. Kinematic targets: one per free parameter '
             f'({", ".join(f"{name} = {value:.4g}" for name, value in targets)}, in that order: '
             'the figures of l_oa 2.5 mm, 11 Hz, l_kf 100 mm, upper deck at 0.05 rad, with the '
             "parameters not free at the file's values). "
             'Check: for targets the largest relative error at the design; for the objective '
             'the best of a full grid over the same box (the design must be at least as good).']
    return rows


def main() -> None:
    """Run the benchmark."""
    args = benchmark_parser(__doc__).parse_args()
    publish(SECTION, 'Design: ' + __doc__.split('\n\n')[1].replace('\n', ' '), design_speed(),
            'python -m benchmarks.bench_design --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
