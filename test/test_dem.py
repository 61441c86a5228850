# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The material model against a real DEM engine (Yade), in a case small enough for the suite.

The full comparison is ``benchmarks/dem`` (docs/material.md, "Checked against DEM"); here one
layer of stone on the upper deck at 10 Hz, driven by the linkage's computed motion, conveys
at the model's speed within 10 %. Skipped, and said, where Yade is not installed.
"""

import json
import shutil
import subprocess

import pytest

from benchmarks.dem.cases import (blinding_cases, BLINDING_FINES, BLINDING_FINES_SIZES,
                                  conveying_case, MATERIALS, ROLLING_MATERIALS, SCREENS)
from benchmarks.dem.compare import conveying_rows, model_material
from benchmarks.dem.run import SCRIPT
from shaker_twin.model.material.flow import deck_conveying
from shaker_twin.model.material.prediction import tray_motions
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage

YADE = shutil.which('yade')


def _small_run(folder, tray: str, material) -> tuple[float, dict]:
    """Run one layer of 60 spheres on a small patch for 14 cycles; its speed and its result."""
    case = conveying_case(tray, 10.0, material, 1)
    case.update(settle_cycles=6, measure_cycles=8, blocks=2)
    case['deck'].update(cell_length=0.04, cell_width=0.03)
    case['particles']['counts'] = [60]
    (folder / 'case.json').write_text(json.dumps(case))
    completed = subprocess.run([YADE, '-n', '-x', str(SCRIPT), str(folder / 'case.json'),
                                str(folder / 'result.json')], capture_output=True, text=True,
                               timeout=600)
    assert completed.returncode == 0, completed.stdout[-2000:] + completed.stderr[-2000:]
    result = json.loads((folder / 'result.json').read_text())
    return sum(result['block_speeds_m_s']) / len(result['block_speeds_m_s']), result


@pytest.mark.slow
@pytest.mark.skipif(YADE is None, reason='yade is not installed (Debian: apt-get install yade); '
                    'the stored DEM results are checked without it')
def test_one_layer_conveys_in_yade_at_the_models_speed(tmp_path):
    stone = MATERIALS[0]
    dem, result = _small_run(tmp_path, 'upper', stone)
    model = deck_conveying(tray_motions(Linkage(Geometry.paper()), {}), [10.0],
                           stone.friction)['upper'].speed[0]
    assert dem == pytest.approx(model, rel=0.10)
    assert result['largest_sphere_speed_m_s'] < 2.0   # no contact exploded


def test_the_stored_dem_runs_with_rotation_blocked_convey_as_docs_material_md_says():
    # every stored run with rotation blocked (docs/material.md's table), one layer and a bed
    # four deep, the layer with its drop test's restitution: sliding (lower, intermediate)
    # within 10 %; thrown (upper) within 13 %, but for one layer of stone at a throw number of
    # 1.7 (12 Hz), whose spheres hop far higher than one bouncing sphere does (DEM's layer is
    # 6 mm deep there, 4 mm elsewhere) and convey faster than the model says
    rows = conveying_rows(tray_motions(Linkage(Geometry.paper()), {}), materials=MATERIALS)
    assert len(rows) == 36, 'the stored DEM results are not all there'
    for row in rows:
        ratio = row['model_speed_m_s'] / row['dem_speed_m_s']
        if row['tray'] != 'upper':
            assert abs(ratio - 1.0) <= 0.10, row
        elif row['layers'] == 1 and row['frequency_hz'] == 12.0 and row['material'] == 'stone':
            assert 0.5 <= ratio <= 1.0, row
        else:
            assert abs(ratio - 1.0) <= 0.13, row


@pytest.mark.slow
@pytest.mark.skipif(YADE is None, reason='yade is not installed (Debian: apt-get install yade); '
                    'the stored DEM results are checked without it')
def test_one_rolling_layer_conveys_in_yade_as_the_rolling_model_says(tmp_path):
    # rotation free, Hertz-Mindlin with an elastic-plastic rolling resistance (the gravel of
    # the rolling check) on the intermediate tray, which slides at 10 Hz: a rolling layer is
    # slower than a sliding one, and the model with rolling says by how much
    gravel = next(material for material in ROLLING_MATERIALS if material.name == 'gravel')
    dem, result = _small_run(tmp_path, 'intermediate', gravel)
    motions = tray_motions(Linkage(Geometry.paper()), {})
    coefficients = model_material(gravel)
    rolling = deck_conveying(motions, [10.0], coefficients['friction'],
                             rolling_friction=coefficients['rolling_friction'],
                             restitution=coefficients['restitution'])['intermediate'].speed[0]
    sliding = deck_conveying(motions, [10.0], gravel.friction)['intermediate'].speed[0]
    assert dem < 0.85 * sliding                    # it rolls: slower than a sliding layer
    assert dem == pytest.approx(rolling, rel=0.2)
    assert result['largest_sphere_speed_m_s'] < 2.0


@pytest.mark.slow
def test_the_packages_fitted_coefficients_are_what_the_stored_dem_runs_fit():
    # the layer's rolling hindrance and the screening kinetics are fitted to the training runs
    # (the held-out ones never seen); what the package holds must be what that fit gives
    from benchmarks.dem.compare import fit_layer_hindrance, kinetics_cost, KINETICS_GRID
    from shaker_twin.model.material import conveying as flow
    from shaker_twin.model.material.properties import MATERIAL_PARAMETERS
    motions = tray_motions(Linkage(Geometry.paper()), {})
    assert fit_layer_hindrance(motions) == flow.LAYER_ROLLING_HINDRANCE
    # the kinetics: the whole grid takes minutes (--fit), so here the package's point must be
    # on the grid and no neighbour of it along any axis may fit better
    defaults = {spec.name: spec.default for spec in MATERIAL_PARAMETERS}
    point = [defaults[f'material.{name}']
             for name in ('blinding', 'percolation_time', 'stratification')]
    best = kinetics_cost(motions, *point)
    for axis, values in enumerate(KINETICS_GRID):
        index = values.index(point[axis])
        for step in (-1, 1):
            if 0 <= index + step < len(values):
                neighbour = list(point)
                neighbour[axis] = values[index + step]
                assert kinetics_cost(motions, *neighbour) >= best, neighbour


def test_the_blinding_series_puts_a_layer_of_one_oversize_class_over_the_same_fines():
    # each run: the same fines, under nothing (the reference) or a layer (two) of one class
    # larger than the rod deck's gap, covering 0.8 of the cell; the deck's own motion per tray
    cases = blinding_cases(3.0)
    assert len({case['name'] for case in cases}) == len(cases) == 30
    gap = SCREENS['upper']['aperture']
    for case in cases:
        sizes, counts = case['particles']['sizes'], case['particles']['counts']
        assert sizes[:2] == list(BLINDING_FINES_SIZES) and counts[:2] == [BLINDING_FINES] * 2
        assert case['deck']['kind'] == 'slot' and case['deck']['aperture'] == gap
        assert case['measure_cycles'] == round(3.0 * case['frequency_hz'])
        if case['name'].endswith('-none'):
            assert len(sizes) == 2
            continue
        layers = float(case['name'].rsplit('-', 1)[1].removesuffix('layer'))
        oversize = sizes[2]
        assert oversize > gap
        area = case['deck']['cell_length'] * case['deck']['cell_width']
        covered = counts[2] * oversize ** 2 * 3 ** 0.5 / 2 / area
        assert covered == pytest.approx(0.8 * layers, rel=0.05)
    upper = next(case for case in cases if case['motion_tray'] == 'upper')
    lower = next(case for case in cases if case['motion_tray'] == 'intermediate'
                 and case['frequency_hz'] == upper['frequency_hz'])
    assert upper['deck_velocity'] != lower['deck_velocity']


def test_the_stored_blinding_runs_show_what_docs_material_md_says():
    # docs/material.md, "Blinding on a rod deck": in DEM a layer of oversize (1.15-1.85 times
    # the gap) helps the 3 mm fines through a rod deck (1.35-4.6x what they pass alone by 3 s;
    # on the upper tray at 12 Hz, which throws, the fines alone pass 0.94 and the oversize
    # neither helps nor blinds), while the model's blinding has it take their open area
    from benchmarks.dem.compare import blinding_rows
    rows = blinding_rows(tray_motions(Linkage(Geometry.paper()), {}))
    assert len(rows) == 30, 'the stored blinding results are not all there'
    assert all(row['split'] == 'held out' for row in rows)
    one_layer = [row for row in rows if row['oversize_m'] is not None and row['layers'] == 1]
    assert len(one_layer) == 18
    for row in one_layer:
        dem, alone = row['dem_passed']['3'][0], row['reference']['dem_passed']['3'][0]
        model, model_alone = row['model_passed']['3'][0], row['reference']['model_passed']['3'][0]
        if row['tray'] == 'upper' and row['frequency_hz'] == 12.0:
            assert 0.9 * alone <= dem, row
        else:
            assert 1.3 * alone <= dem, row
        assert model < model_alone, row
