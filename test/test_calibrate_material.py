# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``calibrate_material``: the material's coefficients from a sieve analysis, or DEM runs.

A hidden material's coefficients come back from a synthetic sieve analysis (made by the model,
with noise) within 3 standard errors; a coefficient the data cannot determine is held and
named; a fit that still misses exits 1 and writes nothing but its report; bad files are one
line naming the file, the run and the field, exit 2, and nothing written.
"""

from dataclasses import replace
import json
from pathlib import Path
import subprocess
import sys

import numpy as np
import pytest
import yaml

from shaker_twin.cli.calibrate_material import main
from shaker_twin.model.fitting import fit_errors
from shaker_twin.model.material.calibration import (_split_residuals, CalibrationInputError,
                                                    CENSORED_FLOOR, MaterialCalibration,
                                                    read_dem_results, read_sieve,
                                                    synthetic_sieve_analysis)
from shaker_twin.parameters.machine import material_model

#: The operating points of the synthetic runs: three frequencies, two feeds.
POINTS = [(8.0, 0.02), (10.0, 0.02), (12.0, 0.02), (10.0, 0.08), (12.0, 0.08)]
HIDDEN = {'rolling_friction': 0.05, 'restitution': 0.25}


@pytest.fixture(scope='module')
def granulate():
    """A rounded granulate (friction 0.35) on the package's decks."""
    return material_model(None, overrides={'material.friction': 0.35})


def _start_file(tmp_path, **values):
    path = tmp_path / 'start.yaml'
    lines = ['/**:', '  ros__parameters:', '    material.friction: 0.35']
    lines += [f'    material.{name}: {value}' for name, value in values.items()]
    path.write_text('\n'.join(lines) + '\n')
    return path


def _sieve_file(tmp_path, data, name='sieve.yaml'):
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, default_flow_style=None, sort_keys=False))
    return path


def _synthetic(granulate, noise=0.005, speed_noise=0.03, seed=3, **hidden):
    model = granulate.with_material(replace(granulate.material, **(hidden or HIDDEN)))
    return synthetic_sieve_analysis(model, POINTS, noise=noise, speed_noise=speed_noise,
                                    seed=seed)


@pytest.mark.parametrize('hidden, fitted, start, seed', [
    # a stone-like material that bounces and never rolls: its bounce and its friction (two
    # scatters: the one that put the friction 5 errors off while a zero was a plain reading)
    ({'rolling_friction': 1.0, 'restitution': 0.25}, ('restitution', 'friction'),
     {'restitution': 0.1, 'friction': 0.5}, 3),
    ({'rolling_friction': 1.0, 'restitution': 0.25}, ('restitution', 'friction'),
     {'restitution': 0.1, 'friction': 0.5}, 0),
    # a pellet-like one that rolls: its rolling resistance (the products of a material that
    # rolls into the openings hardly depend on its bounce: the fit says so and holds it)
    (HIDDEN, ('rolling_friction', 'restitution'), {'rolling_friction': 0.2, 'restitution': 0.1},
     3),
])
def test_a_hidden_material_is_recovered_within_three_standard_errors(granulate, hidden, fitted,
                                                                     start, seed):
    truth = {'friction': 0.35, **hidden}
    data = _synthetic(granulate, seed=seed, **hidden)
    runs = read_sieve(data, 'synthetic', granulate.material.sizes,
                      granulate.material.mass_fractions)
    first = granulate.with_material(replace(granulate.material, **{**hidden, **start}))
    fit = MaterialCalibration(first, [f'material.{name}' for name in fitted],
                              sieve=runs, noise=data['noise']).fit()
    assert fit.converged and not fit.misses
    recovered = [c for c in fit.coefficients if not c.held]
    assert recovered and recovered[0].name == f'material.{fitted[0]}'
    for coefficient in recovered:
        value = truth[coefficient.name.split('.', 1)[1]]
        assert abs(coefficient.fitted - value) <= 3.0 * coefficient.std_error, coefficient
        # and the error is an error, not a width of the whole range
        assert coefficient.std_error < 0.25
    for coefficient in fit.coefficients:
        if coefficient.held:
            assert 'the data do not depend on it' in coefficient.why, coefficient
    assert fit.residual_after < fit.residual_before
    assert fit.residual_after == pytest.approx(1.0, abs=0.5)   # the noise, in its own units


def test_a_product_weighed_as_none_of_a_class_is_a_reading_of_at_most_zero():
    noise = 0.01
    predicted = np.array([0.0, 0.005, 0.02, 0.05, 0.3])
    weighed_zero = _split_residuals(predicted.copy(), np.zeros(5), noise)
    # a prediction of none fits a zero as well as a share can: the censored floor
    assert weighed_zero[0] ** 2 == pytest.approx(CENSORED_FLOOR)
    # above it the miss grows with the prediction, towards the plain residual's size
    assert np.all(np.diff(weighed_zero) > 0.0)
    assert weighed_zero[-1] == pytest.approx(predicted[-1] / noise, rel=0.1)
    # a share weighed above zero is an ordinary reading
    plain = _split_residuals(predicted.copy(), np.full(5, 0.01), noise)
    assert plain == pytest.approx((predicted - 0.01) / noise)


def test_errors_of_rows_that_scatter_differently_are_those_the_fit_shows():
    """The sandwich covariance against a Monte Carlo of a unit-weighted straight-line fit."""
    rng = np.random.default_rng(5)
    x = np.linspace(0.0, 1.0, 60)
    jacobian = np.column_stack([np.ones_like(x), x])
    scatter = np.where(np.arange(60) < 45, 1.0, 0.2)    # 45 splits and 15 quieter speeds
    estimates = []
    for _ in range(4000):
        y = scatter * rng.standard_normal(60)
        estimates.append(np.linalg.lstsq(jacobian, y, rcond=None)[0])
    shown = np.std(estimates, axis=0)
    residuals = scatter * rng.standard_normal(60)
    sandwich = fit_errors(jacobian, residuals, scatter ** 2).std_error
    pooled = fit_errors(jacobian, np.sqrt(np.mean(scatter ** 2)) * np.ones(60)).std_error
    assert sandwich == pytest.approx(shown, rel=0.05)
    # the pooled variance would misstate the slope's error by more than that
    assert abs(pooled[1] / shown[1] - 1.0) > 0.1


def test_the_command_writes_a_parameters_file_the_model_takes_and_the_report(tmp_path,
                                                                             granulate):
    sieve = _sieve_file(tmp_path, _synthetic(granulate))
    start = _start_file(tmp_path, rolling_friction=0.2, restitution=0.1)
    fitted, report = tmp_path / 'fitted.yaml', tmp_path / 'fit.json'
    assert main([str(sieve), '--params-file', str(start), '-o', str(fitted),
                 '--report', str(report)]) == 0
    result = json.loads(report.read_text())
    entry = result['coefficients']['material.rolling_friction']
    assert set(entry) == {'start', 'fitted', 'std_error', 'held'}
    assert entry['start'] == 0.2 and not entry['held']
    assert result['residual_after'] < result['residual_before'] and result['pass']
    assert len(result['runs']) == len(POINTS)
    # what the command wrote is what the model is then built from
    model = material_model(fitted)
    assert model.material.rolling_friction == pytest.approx(entry['fitted'])
    assert model.material.friction == 0.35
    completed = subprocess.run([sys.executable, '-m', 'shaker_twin.cli.screening',
                                '--params-file', str(fitted), '--frequency', '10', '--json'],
                               capture_output=True, text=True, timeout=300)
    assert completed.returncode == 0, completed.stderr
    assert json.loads(completed.stdout)['operating_points'][0]['trays']['upper']['conveyed']


def test_a_coefficient_the_products_do_not_show_is_held_and_named(tmp_path, granulate):
    # the package's long decks pass every undersize particle whatever the hops, so the
    # products alone (no bed speeds) hardly depend on the bounce: it is held, not fitted to
    # noise, and the fit still holds (the data were made by this very material). The rolling
    # shows: a particle that rolls is guided into the openings it fits
    model = granulate.with_material(replace(granulate.material, rolling_friction=0.3,
                                            restitution=0.0))
    data = synthetic_sieve_analysis(model, POINTS, noise=0.02, seed=1)
    runs = read_sieve(data, 'synthetic', granulate.material.sizes,
                      granulate.material.mass_fractions)
    fit = MaterialCalibration(model, ['material.rolling_friction', 'material.restitution'],
                              sieve=runs, noise=0.02).fit()
    held = {c.name: c for c in fit.coefficients if c.held}
    assert set(held) == {'material.restitution'}
    assert held['material.restitution'].fitted == 0.0
    assert 'the data do not depend on it' in held['material.restitution'].why
    assert held['material.restitution'].as_dict()['std_error'] is None
    assert not fit.misses


def test_a_fit_that_still_misses_exits_1_and_writes_only_its_report(tmp_path, granulate):
    data = _synthetic(granulate)
    # the fines reported in the upper product and the oversize in the lower: no rolling or
    # bounce makes a screen do that
    for run in data['runs']:
        products = run['products_kg']
        products['upper'], products['lower'] = products['lower'], products['upper']
    sieve = _sieve_file(tmp_path, data)
    fitted, report = tmp_path / 'fitted.yaml', tmp_path / 'fit.json'
    assert main([str(sieve), '--params-file', str(_start_file(tmp_path)), '-o', str(fitted),
                 '--report', str(report)]) == 1
    assert not fitted.exists()
    assert json.loads(report.read_text())['pass'] is False


def test_dem_conveying_runs_are_fitted_too(tmp_path, granulate):
    # DEM results as benchmarks/dem writes them (made here by the model itself, so the fit
    # must land on the material that made them)
    model = granulate.with_material(replace(granulate.material, rolling_friction=0.1))
    results, cases = tmp_path / 'results', tmp_path / 'cases'
    results.mkdir()
    cases.mkdir()
    for layers in (1, 4):
        for frequency in (8.0, 12.0):
            layer, bed = model.conveying([frequency]), model.conveying([frequency], bed=True)
            for tray in ('lower', 'intermediate', 'upper'):
                name = f'conveying-{tray}-{frequency:g}hz-pellets-{layers}layer'
                # four layers without a measured depth: a layer is a quarter of the bed
                speed = float(layer[tray].blend(bed[tray], 1.0 / layers).speed[0])
                (results / f'{name}.json').write_text(json.dumps(
                    {'case': name, 'block_speeds_m_s': [speed * 0.99, speed * 1.01] * 2}))
                (cases / f'{name}.json').write_text(json.dumps(
                    {'name': name, 'frequency_hz': frequency,
                     'material': {'friction': 0.35, 'restitution': 0.0,
                                  'rolling_friction': 0.1}}))
    fitted = tmp_path / 'fitted.yaml'
    assert main(['--dem', str(results), '--params-file', str(_start_file(tmp_path)),
                 '--fit', 'material.rolling_friction', '-o', str(fitted)]) == 0
    assert material_model(fitted).material.rolling_friction == pytest.approx(0.1, abs=0.02)


def _one_run(granulate, **changes):
    data = _synthetic(granulate, speed_noise=None)
    data['runs'] = data['runs'][:1]
    data['runs'][0].update(changes)
    return data


@pytest.mark.parametrize('change, expected', [
    (lambda data: data.update(sizes_m=data['sizes_m'][:-1]),
     'sieve.yaml: sizes_m: the classes must equal material.sizes of the parameters file'),
    (lambda data: data['runs'][0].pop('frequency_hz'), 'sieve.yaml: run 1: frequency_hz: missing'),
    (lambda data: data['runs'][0]['products_kg']['upper'].__setitem__(3, -0.1),
     'sieve.yaml: run 1: products_kg.upper[3]: -0.1 must be at least 0'),
    (lambda data: data['runs'][0].update(duration_s=60.0),
     'sieve.yaml: run 1: products_kg: the products hold'),
    (lambda data: data['runs'][0]['products_kg'].pop('lower'),
     'sieve.yaml: run 1: products_kg: must give upper, intermediate and lower'),
    (lambda data: data['runs'][0]['products_kg'].update(upper=[1.0, 2.0]),
     'sieve.yaml: run 1: products_kg.upper: 2 values for 12 size classes'),
    (lambda data: data['runs'][0].update(frequency_hz='ten'),
     "sieve.yaml: run 1: frequency_hz: must be a number, not 'ten'"),
    (lambda data: data['runs'][0].update(feed_mass_fractions=[0.5] * 12),
     'sieve.yaml: run 1: feed_mass_fractions: sum to 6, not 1'),
    (lambda data: data['runs'][0].update(speed_m_s=1.0), "run 1: unknown field 'speed_m_s'"),
    (lambda data: data.update(runs=[]), 'sieve.yaml: runs: missing or empty'),
])
def test_a_bad_sieve_file_is_one_line_naming_the_run_and_field(tmp_path, capsys, granulate,
                                                               change, expected):
    data = _one_run(granulate)
    change(data)
    sieve = _sieve_file(tmp_path, data)
    fitted = tmp_path / 'fitted.yaml'
    assert main([str(sieve), '--params-file', str(_start_file(tmp_path)),
                 '-o', str(fitted)]) == 2
    error = capsys.readouterr().err.strip()
    assert error.startswith('calibrate_material: error: ') and '\n' not in error
    assert expected in error
    assert str(sieve) in error
    assert not fitted.exists()


def test_a_dem_folder_of_another_format_is_refused(tmp_path, capsys):
    results = tmp_path / 'results'
    results.mkdir()
    (results / 'run.json').write_text(json.dumps({'speed': 0.2}))
    assert main(['--dem', str(results), '-o', str(tmp_path / 'out.yaml')]) == 2
    error = capsys.readouterr().err
    assert 'run.json: case: missing (not a result benchmarks/dem writes)' in error
    (results / 'run.json').write_text(json.dumps({'case': 'conveying-upper-10hz-x-1layer'}))
    assert main(['--dem', str(results), '-o', str(tmp_path / 'out.yaml')]) == 2
    assert 'block_speeds_m_s: missing' in capsys.readouterr().err


def test_no_data_and_both_kinds_of_data_are_refused(tmp_path, capsys):
    assert main(['-o', str(tmp_path / 'out.yaml')]) == 2
    assert 'give a sieve file or --dem RESULTS, one of them' in capsys.readouterr().err
    (tmp_path / 'broken.yaml').write_text('runs: [\n')
    assert main([str(tmp_path / 'broken.yaml'), '-o', str(tmp_path / 'out.yaml')]) == 2
    assert 'broken.yaml: not YAML' in capsys.readouterr().err


def test_the_sieve_reader_takes_a_runs_own_feed(granulate):
    data = _one_run(granulate)
    fractions = np.full(12, 1.0 / 12.0)
    data['runs'][0]['feed_mass_fractions'] = fractions.tolist()
    run = read_sieve(data, 'x', granulate.material.sizes, granulate.material.mass_fractions)[0]
    assert run.feed_mass_fractions == pytest.approx(fractions)
    with pytest.raises(CalibrationInputError, match='x: run 1: bed_speed_m_s'):
        data['runs'][0]['bed_speed_m_s'] = {'top': 0.1}
        read_sieve(data, 'x', granulate.material.sizes, granulate.material.mass_fractions)


def test_a_stored_dem_bed_is_blended_by_a_layers_share_of_its_measured_depth():
    # benchmarks/dem's results give each run's bed depth and sphere size: a four-layer bed is
    # weighed by 4 mm over its depth, as the flow model weighs a layer against a bed
    folder = Path(__file__).resolve().parents[1] / 'benchmarks' / 'dem' / 'results'
    runs = read_dem_results(folder, only='pellets')
    beds = [run for run in runs if run.layers == 4]
    assert beds and all(run.layer_share == 1.0 for run in runs if run.layers == 1)
    for run in beds:
        depth = np.mean(json.loads((folder / f'{run.name}.json').read_text())['block_depths_m'])
        assert run.layer_share == pytest.approx(0.004 / depth)
        assert 0.15 < run.layer_share < 0.35
