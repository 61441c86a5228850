# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The ``sweep`` command: table, window, JSON equal to the model, PNG, and one-line errors."""

import json

import pytest

from shaker_twin.cli.sweep import main
from shaker_twin.model.sweep import frequency_grid, sweep
from shaker_twin.parameters.machine import sweep_model


def test_table_window_json_and_plot(capsys, tmp_path):
    report, plot = tmp_path / 'sweep.json', tmp_path / 'plots' / 'sweep.png'
    assert main(['--json', str(report), '--plot', str(plot)]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    rows = [line for line in lines if line[:8].strip().replace('.', '').isdigit()]
    assert len(rows) == 65 and rows[0].startswith('    4.00') and rows[-1].startswith('   20.00')
    assert 'recommended window: 9.25 to 11.75 Hz' in out
    assert sum(row.endswith('OK *') for row in rows) == 11
    data = json.loads(report.read_text())
    expected = sweep(sweep_model(None), frequency_grid(4.0, 20.0, 0.25)).as_dict()
    assert data['points'] == json.loads(json.dumps(expected['points']))
    assert data['recommended_window_hz'] == [9.25, 11.75]
    assert data['friction'] == 0.5 and data['tray_masses_kg']['upper'] == 2.0
    assert plot.read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'


def test_friction_and_range_options(capsys, tmp_path):
    report = tmp_path / 's.json'
    assert main(['--from', '10', '--to', '12', '--step', '1', '--friction', '0.2',
                 '--json', str(report)]) == 0
    data = json.loads(report.read_text())
    assert [p['frequency_hz'] for p in data['points']] == [10.0, 11.0, 12.0]
    assert data['friction'] == 0.2
    assert 'friction 0.2' in capsys.readouterr().out


def test_the_params_file_sets_masses_decks_and_bands(tmp_path, capsys):
    path = tmp_path / 'rig.yaml'
    path.write_text('/**:\n  ros__parameters:\n    trays:\n      upper: {mass: 3.5, '
                    'deck_angle: 0.05}\n    material: {friction: 0.8}\n'
                    'monitor:\n  ros__parameters:\n    limits:\n      drive:\n'
                    '        crank_torque: {warn_max: 0.3}\n')
    model = sweep_model(path)
    assert model.drive.masses.tray_mass('upper') == 3.5
    assert model.deck_angles['upper'] == 0.05 and model.friction == 0.8
    assert model.drive_bands['crank_torque'].warn_max == 0.3
    # a drive limit the 10 Hz point exceeds leaves no window
    assert main(['--params-file', str(path), '--from', '9', '--to', '12', '--step', '1']) == 0
    assert 'recommended window: none' in capsys.readouterr().out


@pytest.mark.parametrize('text, says', [
    ('/**:\n  ros__parameters:\n    trays:\n      lower: {mass: -2.0}\n',
     'trays.lower.mass = -2 is below the minimum of 0 kg'),
    ('/**:\n  ros__parameters:\n    material: {friction: high}\n',
     'material.friction must be a number'),
    ('/**:\n  ros__parameters:\n    geometry:\n      l_ab: 0.1\n', 'geometry.l_ab'),
])
def test_unusable_parameters_are_one_line_naming_file_and_key(tmp_path, capsys, text, says):
    path = tmp_path / 'bad.yaml'
    path.write_text(text)
    assert main(['--params-file', str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('sweep: error: ') and err.count('\n') == 1
    assert str(path) in err and says in err


@pytest.mark.parametrize('argv, says', [
    (['--from', '0'], 'argument --from: must be a number above 0'),
    (['--from', '12', '--to', '4'], 'is below --from'),
    (['--step', '-1'], 'argument --step: must be a number above 0'),
    (['--friction', '-0.1'], 'argument --friction: must be a number at least 0'),
])
def test_bad_options_are_usage_errors(capsys, argv, says):
    with pytest.raises(SystemExit) as caught:
        main(argv)
    assert caught.value.code == 2
    assert says in capsys.readouterr().err


def test_a_plot_file_that_is_no_png_is_refused(capsys, tmp_path):
    with pytest.raises(SystemExit) as caught:   # before any work
        main(['--from', '10', '--to', '10', '--plot', str(tmp_path / 'x.pdf')])
    assert caught.value.code == 2
    assert 'argument --plot: writes a PNG' in capsys.readouterr().err
