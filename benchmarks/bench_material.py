# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the material model's speed, its speed against DEM, and the material node's CPU.

1. The model (the default set-up: 3 trays, 12 classes; and 20 classes): one full prediction
   at one frequency (the point mass on each tray's motion, the steady cascade, each screen's
   capacity); the cascade alone on a known conveying (what the live node and a design loop
   evaluate); a 100-frequency ``screening``; each beside a fixed pure-Python reference
   workload timed in the same run; the same for a material that rolls and bounces (a layer's
   and a bed's conveying, blended by depth). Goals: one prediction <= 10 ms, 100 frequencies
   <= 1 s.
2. ``calibrate_material``'s fit of two hidden materials (a stone-like one's restitution and
   friction; a pellet-like one's rolling friction and restitution) from a
   synthetic sieve analysis (five runs, the model's products with noise, and each tray's bed
   speed): its time, and whether each coefficient came back within 3 standard errors (or was
   held, named as one the data do not depend on). Goal: <= 10 s.
3. Against DEM (``benchmarks/dem/results``): each run's wall time beside the model's for the
   same case, on this machine. Goal: the model >= 10^4 times faster.
4. The material node beside the twin at 1 kHz (crank_driver, kinematics, monitor), in one run:
   the twin's processes' CPU without it and with it, and the node's own, over 10 s once its
   conveying table is built. Goal: it adds <= 5 % of one core.

    python -m benchmarks.bench_material [--update BENCHMARKS.md]
"""

import json
import os
from pathlib import Path
import statistics
import subprocess
import sys
import tempfile
import time

import numpy as np
import psutil

from benchmarks.report import (benchmark_parser, best_of, publish, reference_workload,
                               stop_processes)
from shaker_twin.model.material.prediction import MaterialModel
from shaker_twin.model.material.properties import decks_from_parameters, material_from_parameters
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage

SECTION = 'material'
CPU_SECONDS = 10.0
DEM_RESULTS = Path(__file__).resolve().parent / 'dem' / 'results'


def _model(classes: int, **material) -> MaterialModel:
    sizes = tuple(np.geomspace(0.0005, 0.01, classes))
    fractions = np.full(classes, 1.0 / classes)
    fractions[-1] = 1.0 - fractions[:-1].sum()
    return MaterialModel(Linkage(Geometry.paper()), {}, material_from_parameters(
        {'material.sizes': sizes, 'material.mass_fractions': tuple(fractions), **material}),
        decks_from_parameters({}))


#: The rolling, bouncing material of the rows that say so, and the hidden one of the fit.
ROLLING = {'material.friction': 0.35, 'material.rolling_friction': 0.05,
           'material.restitution': 0.25}


def model_speed() -> list[str]:
    """Time the model; return the table's lines."""
    reference = reference_workload()
    rows = []
    _model(3).conveying([10.0])   # the point mass's compiled kernel, loaded once
    for label, classes, material in (('default', 12, {}), ('default', 20, {}),
                                     ('rolls and bounces', 12, ROLLING)):
        model = _model(classes, **material)
        full = best_of(lambda: model.operating_points(model.predict([10.0], 0.02)), 3)
        conveying = model.conveying([10.0])
        cascade = best_of(lambda: model.flow.steady(np.array([0.02]), conveying), 10)
        frequencies = np.linspace(3.0, 15.0, 100)
        hundred = best_of(lambda: model.operating_points(model.predict(frequencies, 0.02)), 2)
        rows.append((label, classes, full, cascade, hundred))
    lines = ['| material | classes | one prediction [ms] | the cascade alone [ms] | '
             '100 frequencies [s] | / reference (one, cascade, 100) |',
             '| --- | ---: | ---: | ---: | ---: | ---: |']
    for label, classes, full, cascade, hundred in rows:
        lines.append(f'| {label} | {classes} | {full * 1e3:.0f} | {cascade * 1e3:.1f} | '
                     f'{hundred:.2f} | {full / reference:.1f}, {cascade / reference:.2f}, '
                     f'{hundred / reference:.1f} |')
    full12, cascade12, hundred12 = rows[0][2:]
    lines += ['', f'Reference workload (a fixed pure-Python loop): {reference * 1e3:.1f} ms.',
              f'One prediction <= 10 ms: {"met" if full12 <= 0.01 else "NOT met"} '
              f'({full12 * 1e3:.0f} ms with each screen capacity, 29 cascades; the '
              f'cascade on a known conveying, {cascade12 * 1e3:.1f} ms, '
              f'{"meets" if cascade12 <= 0.01 else "does NOT meet"} it). 100 frequencies <= 1 s: '
              f'{"met" if hundred12 <= 1.0 else "NOT met"} ({hundred12:.2f} s).']
    return lines


#: The hidden materials of the fit: what is fitted, the truth, and the start.
CALIBRATION_CASES = (
    ('stone-like, bounces, never rolls', ('material.restitution', 'material.friction'),
     {'material.friction': 0.35, 'material.rolling_friction': 1.0, 'material.restitution': 0.25},
     {'material.restitution': 0.1, 'material.friction': 0.5}),
    ('pellet-like, rolls and bounces', ('material.rolling_friction', 'material.restitution'),
     ROLLING, {'material.rolling_friction': 0.2, 'material.restitution': 0.1}),
)


def calibration_speed() -> list[str]:
    """Time calibrate_material's fit of hidden materials from synthetic sieve analyses."""
    from dataclasses import replace
    from shaker_twin.model.material.calibration import (MaterialCalibration, read_sieve,
                                                        synthetic_sieve_analysis)
    reference = reference_workload()
    points = [(8.0, 0.02), (10.0, 0.02), (12.0, 0.02), (10.0, 0.08), (12.0, 0.08)]
    lines = ['| material | coefficient | hidden | start | fitted | standard error | '
             'within 3 SE |', '| --- | --- | ---: | ---: | ---: | ---: | --- |']
    met, notes = True, []
    for label, names, truth, start_values in CALIBRATION_CASES:
        hidden = _model(12, **truth)
        data = synthetic_sieve_analysis(hidden, points, noise=0.005, speed_noise=0.03, seed=3)
        runs = read_sieve(data, 'synthetic', hidden.material.sizes,
                          hidden.material.mass_fractions)
        start = hidden.with_material(replace(hidden.material, **{
            name.split('.', 1)[1]: value for name, value in start_values.items()}))
        started = time.perf_counter()
        fit = MaterialCalibration(start, list(names), sieve=runs, noise=0.005).fit()
        seconds = time.perf_counter() - started
        recovered = 0
        for coefficient in fit.coefficients:
            error = coefficient.std_error
            inside = error is not None and abs(coefficient.fitted - truth[coefficient.name]) \
                <= 3 * error
            recovered += inside
            # a coefficient held because the data do not depend on it is the fit's right
            # answer (nothing in the data to recover); any other miss fails the goal
            met &= inside or (coefficient.held and 'do not depend' in coefficient.why)
            verdict = 'yes' if inside else f'held: {coefficient.why}' if coefficient.held \
                else 'NO'
            lines.append(f'| {label} | `{coefficient.name}` | {truth[coefficient.name]:g} | '
                         f'{coefficient.start:g} | {coefficient.fitted:.4f} | '
                         + ('held' if error is None else f'{error:.4f}') + f' | {verdict} |')
        met &= seconds <= 10.0 and recovered > 0
        notes.append(f'{label}: {seconds:.2f} s (fit / reference {seconds / reference:.0f}), '
                     f'residual {fit.residual_before:.2f} -> {fit.residual_after:.2f} times the '
                     'noise')
    lines += ['', f'The fits (reference workload {reference * 1e3:.1f} ms): '
              + '; '.join(notes) + '. Goal <= 10 s and every coefficient the data show within '
              f'3 standard errors: {"met" if met else "NOT met"}.']
    return lines


def dem_speed() -> list[str]:
    """Return DEM's cost beside the model's for the same cases."""
    model = _model(5)
    conveying_time = best_of(lambda: model.conveying([10.0]), 3)
    conveying = model.conveying([10.0])
    cascade_time = best_of(lambda: model.flow.steady(np.array([0.02]), conveying), 10)
    runs = [json.loads(path.read_text()) for path in sorted(DEM_RESULTS.glob('*.json'))
            if path.name.startswith(('conveying-', 'screening-'))]
    runs = [run for run in runs if 'wall_s' in run]
    if not runs:
        return ['No DEM results (run python -m benchmarks.dem.run first).']
    walls = [run['wall_s'] for run in runs]
    per_second = [run['wall_s'] / run['simulated_s'] for run in runs]
    fresh = min(walls) / (conveying_time + cascade_time)
    tabled = min(walls) / cascade_time
    return [f'{len(runs)} DEM runs (170-550 spheres, 3.3-5 s simulated each): '
            f'{min(walls):.0f} to {max(walls):.0f} s of wall time (median '
            f'{statistics.median(walls):.0f} s), {min(per_second):.0f} to '
            f'{max(per_second):.0f} s per simulated second.',
            f'The model for one such case: {conveying_time * 1e3:.1f} ms with a fresh point-mass '
            'run, '
            f"{cascade_time * 1e3:.1f} ms on a known conveying (the live node's table).",
            f'Ratio DEM / model against the cheapest DEM run: {fresh:.0f}x with a fresh point '
            f'mass, {tabled:.0f}x on a known conveying; goal 10^4x: '
            f'{_verdict(fresh, tabled)}. A DEM of a whole deck (0.6 x 0.2 m, 30 s of '
            'residence) would be about 10^2 times each of these patches.']


def _verdict(fresh: float, tabled: float) -> str:
    if fresh >= 1e4:
        return 'met'
    return 'met only on a known conveying' if tabled >= 1e4 else 'NOT met'


def _start(names: list[str], folder: str) -> list[subprocess.Popen]:
    processes = []
    for name in names:
        log = open(os.path.join(folder, f'{name}.log'), 'w')
        arguments = ['--ros-args', '-p', 'ramp_time_s:=0.5'] if name == 'crank_driver' else []
        processes.append(subprocess.Popen([sys.executable, '-m', f'shaker_twin.nodes.{name}',
                                           *arguments], stdout=log, stderr=subprocess.STDOUT,
                                          start_new_session=True))
        log.close()
    return processes


def _cpu(names: list[str], folder: str) -> dict[str, float]:
    processes = _start(names, folder)
    try:
        time.sleep(15.0)     # started, connected, the ramp done, the material's table built
        handles = {name: psutil.Process(p.pid) for name, p in zip(names, processes)}
        before = {name: sum(h.cpu_times()[:2]) for name, h in handles.items()}
        time.sleep(CPU_SECONDS)
        return {name: (sum(h.cpu_times()[:2]) - before[name]) / CPU_SECONDS
                for name, h in handles.items()}
    finally:
        stop_processes(processes)


def node_cpu() -> list[str]:
    """Measure the material node's CPU beside the twin; return the lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', '92')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    twin = ['crank_driver', 'kinematics', 'monitor']
    with tempfile.TemporaryDirectory() as folder:
        reference = reference_workload()
        alone, beside = [], []
        for _ in range(2):      # interleaved: the machine's load drifts
            alone.append(_cpu(twin, folder))
            beside.append(_cpu([*twin, 'material'], folder))
    twin_alone = statistics.mean(sum(run.values()) for run in alone)
    twin_beside = statistics.mean(sum(run[n] for n in twin) for run in beside)
    material = statistics.mean(run['material'] for run in beside)
    return ["| run | the twin's processes [% of a core] | the material node [% of a core] |",
            '| --- | ---: | ---: |',
            f'| twin alone | {100 * twin_alone:.1f} | - |',
            f'| twin and material | {100 * twin_beside:.1f} | {100 * material:.1f} |', '',
            f'(Means of two runs of {CPU_SECONDS:g} s each, interleaved; reference workload '
            f'{reference * 1e3:.1f} ms; the material / reference: {material / reference:.2f}.)',
            f'The material node adds {100 * material:.1f} % of one core: goal <= 5 %, '
            f'{"met" if material <= 0.05 else "NOT met"}.']


def main() -> None:
    """Run the benchmark."""
    args = benchmark_parser(__doc__).parse_args()
    lines = [*model_speed(), '', *calibration_speed(), '', *dem_speed(), '', *node_cpu()]
    publish(SECTION, 'The material: ' + __doc__.split('\n\n')[1].replace('\n', ' '), lines,
            'python -m benchmarks.bench_material --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
