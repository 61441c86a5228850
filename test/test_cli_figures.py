# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The ``figures`` command: the model-vs-paper table, JSON, and one-line errors with exit 2."""

import json

import pytest

from shaker_twin.cli.figures import main


def test_prints_the_model_beside_the_paper(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert '38 of 38 figures within' in out
    assert 'lower (B)' in out and 'upper (Q)' in out
    assert 'throw number' in out
    assert '!' not in out.split('quantity', 1)[1].split('38 of 38', 1)[0]


def test_other_frequency_prints_figures_without_the_paper(capsys, tmp_path):
    report = tmp_path / 'f.json'
    assert main(['--frequency', '13', '--json', str(report)]) == 0
    out = capsys.readouterr().out
    assert 'Against the paper' not in out and 'crank at 13 Hz' in out
    data = json.loads(report.read_text())
    assert data['frequency_hz'] == 13.0
    assert data['trays']['upper']['peak_acceleration_g'][0] == pytest.approx(2.89 * 1.69, 0.01)


def test_unassemblable_geometry_is_one_line_and_exit_2(capsys, tmp_path):
    path = tmp_path / 'bad.yaml'
    path.write_text('/**:\n  ros__parameters:\n    geometry:\n      l_ab: 0.1\n')
    assert main(['--params-file', str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('figures: error: ') and err.count('\n') == 1
    assert 'geometry.l_ab' in err and 'Traceback' not in err


def test_bad_frequency_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as caught:
        main(['--frequency', 'nan'])
    assert caught.value.code == 2
    assert 'argument --frequency: must be a number above 0' in capsys.readouterr().err
