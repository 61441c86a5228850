# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``design``: targets met on other geometries, what cannot be met, constraints that bind, the
written file run by bringup and screening, a maximization against a brute-force grid, and
every bad input refused in one line."""

import json
import re
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from shaker_twin.cli.design import main as design
from shaker_twin.model.design.figures import evaluate, FIGURES
from shaker_twin.model.design.search import (Constraint, DesignProblem, FreeParameter, grid,
                                             pareto_front, Scorer)
from shaker_twin.parameters.files import default_params_file
from shaker_twin.parameters.machine import machine_parameters


def _machine_file(tmp_path, **geometry) -> str:
    """A copy of the package's parameters file with other geometry values."""
    document = yaml.safe_load(default_params_file().read_text())
    document['/**']['ros__parameters']['geometry'].update(geometry)
    path = tmp_path / 'machine.yaml'
    path.write_text(yaml.safe_dump(document))
    return str(path)


def _figures_of(params_file, *names) -> dict:
    """The model's figures at the machine a parameters file describes."""
    found = evaluate([machine_parameters(params_file)], list(names))
    return found.candidate(0)


def _run(capsys, *argv):
    code = design(list(argv))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize('geometry, free, targets, tied', [
    # a longer crank than the paper's; two targets, two free parameters: the crank's speed and
    # the rocker arm that drives the intermediate tray
    ({'l_oa': 0.003}, ['geometry.l_kf=0.05:0.15', 'frequency_hz=5:15'],
     {'upper.peak_g_x': 3.2, 'intermediate.peak_g_z': 0.6}, set()),
    # a longer connecting rod; the rocker arm CF, which B's virtual pivot radius follows
    ({'l_ab': 0.27}, ['geometry.l_cf=0.05:0.12'], {'lower.peak_g_x': 0.72},
     {'geometry.l_bb1'}),
])
def test_kinematic_targets_are_met_to_0_1_percent_at_the_written_parameters(
        capsys, tmp_path, geometry, free, targets, tied):
    machine = _machine_file(tmp_path, **geometry)
    output = tmp_path / 'designed.yaml'
    code, out, err = _run(capsys, '--params-file', machine,
                          *(argument for text in free for argument in ('--free', text)),
                          *(argument for name, value in targets.items()
                            for argument in ('--target', f'{name}={value}')),
                          '-o', str(output))
    assert code == 0, out + err
    assert f'wrote {output}' in out
    achieved = _figures_of(output, *targets)
    for name, value in targets.items():
        assert abs(achieved[name] - value) <= 1e-3 * value, (name, achieved[name])
        assert re.search(rf'^{re.escape(name)} .* met \(', out, flags=re.MULTILINE), out
    written = machine_parameters(output)
    nominal = machine_parameters(machine)
    changed = {name for name in written if written[name] != nominal[name]}
    assert changed == {text.split('=')[0] for text in free} | tied
    if tied:
        assert written['geometry.l_bb1'] == written['geometry.l_cf']
        assert 'geometry.l_bb1' in out and '(follows the free geometry)' in out
    # every node's section that reads a parameter has the same value
    document = yaml.safe_load(output.read_text())
    for node in ('kinematics', 'rig', 'material'):
        section = document[node]['ros__parameters']
        for name in ('geometry.l_kf', 'geometry.l_cf', 'geometry.l_bb1', 'geometry.l_oa'):
            assert section[name] == written[name]


def test_an_unreachable_target_exits_1_with_the_nearest_value_and_the_bound_that_binds(
        capsys, tmp_path):
    output = tmp_path / 'never.yaml'
    code, out, err = _run(capsys, '--free', 'geometry.l_oa=0.001:0.004', '--target',
                          'upper.peak_g_x=20', '-o', str(output))
    assert code == 1
    assert not output.exists()
    line = err.strip()
    assert '\n' not in line and 'cannot reach upper.peak_g_x = 20 (nearest 5.8' in line, err
    assert 'geometry.l_oa at its upper bound 0.004' in line and 'not written' in line
    assert re.search(r'^upper.peak_g_x .* NOT met', out, flags=re.MULTILINE), out


def test_a_binding_constraint_is_held_and_said(capsys, tmp_path):
    # the most horizontal g the upper tray gets from the crank's speed with 30 W at the crank
    output = tmp_path / 'power.yaml'
    code, out, err = _run(capsys, '--free', 'frequency_hz=5:20', '--maximize', 'upper.peak_g_x',
                          '--constraint', 'drive.peak_power_w<=30', '--json', '-o', str(output))
    assert code == 0, err
    report = json.loads(out)
    assert report['success'] and report['output'] == str(output)
    power = report['figures']['drive.peak_power_w']
    assert 29.85 <= power <= 30.0
    assert report['constraints'] == [{'constraint': 'drive.peak_power_w <= 30',
                                      'achieved': power, 'holds': True, 'binds': True}]
    assert report['binding'] == ['drive.peak_power_w <= 30']
    # no frequency on a fine grid does better within the constraint
    frequencies = np.linspace(5.0, 20.0, 301)
    base = machine_parameters(None)
    found = evaluate([dict(base, frequency_hz=f) for f in frequencies],
                     ['upper.peak_g_x', 'drive.peak_power_w'])
    allowed = found.values['drive.peak_power_w'] <= 30.0
    assert report['figures']['upper.peak_g_x'] >= found.values['upper.peak_g_x'][allowed].max()


def test_constraints_that_cannot_all_hold_exit_1_and_say_which_break(capsys, tmp_path):
    output = tmp_path / 'no.yaml'
    code, out, err = _run(capsys, '--free', 'frequency_hz=5:20', '--maximize', 'upper.peak_g_x',
                          '--constraint', 'drive.peak_power_w<=5', '--constraint',
                          'upper.peak_g_x>=3', '-o', str(output))
    assert code == 1 and not output.exists()
    assert 'the constraints cannot all hold' in err and 'broken at best' in err, err
    assert err.count('\n') == 1


def test_non_assembling_candidates_are_passed_over_without_a_traceback(capsys, tmp_path):
    # most of this range does not close the crank loop; the design stays where it does
    output = tmp_path / 'long.yaml'
    code, out, err = _run(capsys, '--free', 'geometry.l_oa=0.001:0.5', '--target',
                          'upper.peak_g_x=3', '-o', str(output))
    assert code == 0, out + err
    assert abs(_figures_of(output, 'upper.peak_g_x')['upper.peak_g_x'] - 3.0) <= 3e-3


def test_a_maximized_material_figure_is_at_least_the_best_of_a_fine_grid():
    base = machine_parameters(None)
    problem = DesignProblem(base, [FreeParameter('frequency_hz', 8.0, 13.0)],
                            objective='products.lower.rate_kg_s')
    from shaker_twin.model.design.search import solve
    result = solve(problem)
    assert result.success
    values, found = grid(problem, [101])
    best = np.nanmax(found.values['products.lower.rate_kg_s'])
    assert result.figures['products.lower.rate_kg_s'] >= best
    # and the written design's figure is the model's at its parameters
    again = evaluate([dict(base, **result.free_values)], ['products.lower.rate_kg_s'])
    assert again.values['products.lower.rate_kg_s'][0] == \
        result.figures['products.lower.rate_kg_s']


def test_the_pareto_front_is_non_dominated_and_drawn(capsys, tmp_path):
    pytest.importorskip('matplotlib')
    code, out, err = _run(capsys, '--free', 'frequency_hz=5:15', '--free',
                          'trays.upper.deck_angle=-0.2:0.2', '--pareto',
                          'upper.throw_number,min:drive.peak_power_w', '--samples', '64',
                          '--json', '--plot', str(tmp_path))
    assert code == 0, err
    report = json.loads(out)
    front = np.array([point['figures'] for point in report['front']])
    assert len(front) >= 3 and report['sampled'] == 64
    for a, b in front:   # no front point beats another in both (larger throw, less power)
        assert not np.any((front[:, 0] >= a) & (front[:, 1] <= b)
                          & ((front[:, 0] > a) | (front[:, 1] < b)))
    assert (tmp_path / 'pareto.png').stat().st_size > 10_000


def test_the_pareto_front_keeps_to_the_constraints():
    base = machine_parameters(None)
    problem = DesignProblem(base, [FreeParameter('frequency_hz', 5.0, 15.0)],
                            objective='upper.peak_g_x',
                            constraints=[Constraint('drive.peak_power_w', 20.0, True)])
    front = pareto_front(problem, ('upper.peak_g_x', 'drive.peak_power_w'), (True, False), 32)
    assert len(front.values) and np.all(front.values[:, 1] <= 20.0)
    assert np.all(front.free_values[:, 0] <= 10.0)


def test_every_candidate_gets_one_score_with_the_feasible_ahead():
    base = machine_parameters(None)
    problem = DesignProblem(base, [FreeParameter('geometry.l_oa', 0.001, 0.5)],
                            targets={'upper.peak_g_x': 3.0},
                            constraints=[Constraint('drive.peak_power_w', 60.0, True)])
    scorer = Scorer(problem)
    scores = scorer.scores(np.array([[0.0], [0.02], [0.9]]))
    # l_oa 1 mm: feasible; 11 mm: assembles, but takes more than 60 W; 0.45 m: does not assemble
    assert scores[0] < 1e9 <= scores[1] < 1e9 * (1 + 1e3) <= scores[2]
    assert np.all(np.isfinite(scores))


@pytest.mark.parametrize('argv, says', [
    (['--free', 'geometry.l_xx=0:1', '--target', 'upper.peak_g_x=2'],
     '--free geometry.l_xx: not a parameter that changes a design figure; free one of: '
     'frequency_hz, geometry.l_oa'),
    (['--free', 'geometry.l_oa=0.004:0.001', '--target', 'upper.peak_g_x=2'],
     'the lower bound 0.004 is not below the upper 0.001 (bounds reversed?)'),
    (['--free', 'frequency_hz=5:60', '--target', 'upper.peak_g_x=2'],
     "--free frequency_hz: 5:60 leaves the parameter's range 0 to 50 Hz"),
    (['--free', 'geometry.l_oa=0:0.003', '--target', 'upper.peak_g_x=2'],
     '--free geometry.l_oa: the range must lie above 0 m'),
    (['--free', 'frequency_hz=nan:12', '--target', 'upper.peak_g_x=2'],
     "--free frequency_hz: the lower bound must be a finite number, got 'nan'"),
    (['--free', 'frequency_hz=5:12', '--target', 'upper.peak_gx=2'],
     "--target: unknown figure 'upper.peak_gx'; known: lower.peak_g_x"),
    (['--free', 'frequency_hz=5:12', '--target', 'upper.peak_g_x=nan'],
     "--target upper.peak_g_x must be a finite number, got 'nan'"),
    (['--free', 'frequency_hz=5:12', '--maximize', 'upper.peak_g_x', '--constraint',
      'upper.peak_g_x<=2', '--constraint', 'upper.peak_g_x>=3'],
     'contradictory constraints: upper.peak_g_x >= 3 and <= 2'),
    (['--free', 'frequency_hz=5:12', '--target', 'upper.peak_g_x=4', '--constraint',
      'upper.peak_g_x<=3'], 'the target upper.peak_g_x = 4 breaks its own constraint'),
    (['--free', 'frequency_hz=5:12', '--maximize', 'upper.peak_g_x', '--constraint',
      'upper.peak_g_x<3'],
     "a constraint is FIGURE<=VALUE or FIGURE>=VALUE, got 'upper.peak_g_x<3'"),
    (['--free', 'frequency_hz=5:12', '--maximize', 'upper.peak_g_x', '--constraint',
      'drive.peak_power_w<=inf'], "the bound of 'drive.peak_power_w<=inf' must be a finite"),
    (['--free', 'frequency_hz=5:12', '--maximize', 'upper.nothing'],
     "unknown figure 'upper.nothing'; known:"),
    (['--free', 'frequency_hz=5:12', '--free', 'frequency_hz=6:7', '--maximize',
      'upper.peak_g_x'], '--free names a parameter twice: frequency_hz'),
    (['--target', 'upper.peak_g_x=2'], 'nothing is free'),
    (['--free', 'frequency_hz=5:12'], 'say what to design for'),
    (['--free', 'frequency_hz', '--target', 'upper.peak_g_x=2'],
     "--free is NAME=VALUE, got 'frequency_hz'"),
    (['--free', 'frequency_hz=5:12', '--pareto', 'upper.peak_g_x'],
     "--pareto takes two figures, A,B, got 'upper.peak_g_x'"),
])
def test_bad_input_is_one_line_and_exit_2(capsys, tmp_path, argv, says):
    output = tmp_path / 'bad.yaml'
    arguments = argv if '--pareto' in argv else [*argv, '-o', str(output)]
    code, out, err = _run(capsys, *arguments)
    assert code == 2, out + err
    assert err.startswith('design: error: ') and err.count('\n') == 1 and says in err, err
    assert not output.exists()


def test_target_and_objective_together_are_refused(capsys, tmp_path):
    with pytest.raises(SystemExit) as stopped:
        design(['--free', 'frequency_hz=5:12', '--target', 'upper.peak_g_x=2', '--maximize',
                'upper.peak_g_x', '-o', str(tmp_path / 'x.yaml')])
    assert stopped.value.code == 2
    assert 'not allowed with argument' in capsys.readouterr().err


def test_every_figure_is_documented():
    from pathlib import Path
    text = (Path(__file__).resolve().parents[1] / 'docs' / 'design.md').read_text()
    for name in FIGURES:
        pattern = name.replace('upper', '<tray>').replace('intermediate', '<tray>') \
            .replace('lower', '<tray>')
        assert f'`{pattern}`' in text, name


@pytest.mark.ros_graph
def test_the_written_file_runs_in_screening_and_bringup(capsys, tmp_path, processes):
    output = tmp_path / 'designed.yaml'
    code, out, err = _run(capsys, '--free', 'geometry.l_oa=0.001:0.004', '--target',
                          'upper.peak_g_x=2.5', '-o', str(output))
    assert code == 0, err
    screened = subprocess.run([sys.executable, '-m', 'shaker_twin.cli.screening',
                               '--params-file', str(output), '--json'],
                              capture_output=True, text=True, timeout=120)
    assert screened.returncode == 0, screened.stderr
    assert json.loads(screened.stdout)['operating_points'][0]['frequency_hz'] == 10.0
    processes.command('bringup', sys.executable, '-m', 'shaker_twin.cli.bringup',
                      '--params-file', str(output), '--duration', '8')
    deadline = time.monotonic() + 90.0
    while processes.started['bringup'].poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    report = processes.output('bringup')
    assert processes.started['bringup'].returncode == 0, report
    # the twin's closing report: the model and the monitor's measure of the upper tray at the
    # designed g-level
    closing = report[report.rindex('measured by the monitor'):].splitlines()
    row = next(line.split() for line in closing if line.startswith('upper '))
    assert row[4] == '2.500' and abs(float(row[1]) - 2.5) < 0.05, report
