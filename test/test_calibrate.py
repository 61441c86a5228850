# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""calibrate: the twin fitted to rigs built differently from the drawing, with honest errors."""

import json
import math

from hypothesis import given, HealthCheck, settings
from hypothesis import strategies as st
import numpy as np
import pytest
import yaml

from shaker_twin import topics
from shaker_twin.bags.cdr import imu_bytes, joint_state_bytes
from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.calibrate import main as calibrate
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.rig.calibration import (AccelerometerGram, harmonic_features,
                                               model_coefficients, shifted)
from shaker_twin.parameters.files import check_parameters_file

NOMINAL = Geometry.paper().as_parameters()
#: The issue's rig: crank radius +5 %, upper guide +2 %, intermediate arm -3 %, encoder 0.3 rad
ISSUE_TRUTH = {'geometry.l_oa': 1.05, 'geometry.l_lq': 1.02, 'geometry.l_kf': 0.97,
               'crank.angle_offset': 0.3}


def _true_rig(tmp_path, truth: dict, name: str = 'true.yaml'):
    """Write the parameters file of a rig built as ``truth`` says (factors on the lengths)."""
    values = {key: (NOMINAL[key] * factor if key.startswith('geometry.') else factor)
              for key, factor in truth.items()}
    path = tmp_path / name
    path.write_text(yaml.safe_dump({'kinematics': {'ros__parameters': values}}))
    return path, values


def _calibrate(tmp_path, bag, *options, name='fitted'):
    output, report = tmp_path / f'{name}.yaml', tmp_path / f'{name}.json'
    code = calibrate([str(bag), '-o', str(output), '--report', str(report), *options])
    return code, output, json.loads(report.read_text()) if report.exists() else None


def test_the_model_features_reproduce_the_exact_model():
    # the Fourier representation is the model to double precision, shifted or not
    linkage = Linkage(Geometry.paper())
    angle = np.linspace(0.0, 7.0, 400)
    speed = 62.8 + np.sin(angle)
    acceleration = 3.0 * np.cos(angle)
    features = harmonic_features(angle, speed, acceleration)
    for tray in ('lower', 'intermediate', 'upper'):
        coefficients, _ = shifted(model_coefficients(linkage)[tray], 0.4)
        exact = linkage.solve(angle + 0.4, speed, acceleration).tray(tray).acceleration
        np.testing.assert_allclose(features @ coefficients.T, exact, rtol=0, atol=1e-11)


def test_the_gram_gives_the_sum_of_squares_of_every_sample():
    rng = np.random.default_rng(1)
    angle, speed = rng.uniform(0, 50, 500), rng.uniform(60, 64, 500)
    epsilon = rng.uniform(-0.5, 0.5, 500)
    force = rng.normal(size=(500, 3))
    gram = AccelerometerGram(in_machine_frame=True)
    assert gram.add(angle, speed, epsilon, force, 1.0) == 500
    coefficients = rng.normal(size=(3, gram.gram.shape[0]))
    features = np.hstack([force, np.ones((500, 1)), harmonic_features(angle, speed, epsilon)])
    direct = np.sum((features @ coefficients.T) ** 2)
    compressed = np.sum((gram.factor() @ coefficients.T) ** 2)
    assert compressed == pytest.approx(direct, rel=1e-10)


def test_the_issues_rig_is_recovered_and_validate_then_passes(tmp_path):
    true_file, truth = _true_rig(tmp_path, ISSUE_TRUTH)
    bag = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '12', '--params-file', str(true_file),
                    '--noise', '0.3', '--counts', '4096', '--position-only', '--seed', '5']) == 0
    assert validate([str(bag)]) == 1                        # the drawing does not match
    code, fitted, report = _calibrate(tmp_path, bag, '--plots', str(tmp_path / 'plots'))
    assert code == 0, report
    for name, true in truth.items():
        entry = report['parameters'][name]
        assert abs(entry['fitted'] - true) < 3 * entry['std_error'], (name, entry, true)
        if name == 'crank.angle_offset':
            assert abs(entry['fitted'] - true) < 0.01
        else:
            assert abs(entry['fitted'] / true - 1) < 0.005
    assert report['rms_residual_after_mps2'] == pytest.approx(0.3, rel=0.05)
    assert report['rms_residual_before_mps2'] > 5 * report['rms_residual_after_mps2']
    assert sorted(p.name for p in (tmp_path / 'plots').iterdir()) == [
        'calibration_intermediate.png', 'calibration_lower.png', 'calibration_upper.png']
    # the file is a parameters file every node takes, and the fitted twin is the rig
    for node in ('kinematics', 'monitor', 'crank_driver'):
        check_parameters_file(fitted, node)
    # one machine: every node that reads the fitted geometry reads the fitted value
    for node in ('kinematics', 'rig', 'material'):
        values = check_parameters_file(fitted, node)
        for name in (name for name in truth if name.startswith('geometry.')):
            assert values[name] == report['parameters'][name]['fitted'], (node, name)
    assert validate([str(bag), '--params-file', str(fitted)]) == 0


@settings(max_examples=4, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2 ** 16), l_oa=st.floats(0.95, 1.05), l_lq=st.floats(0.98, 1.02),
       l_kf=st.floats(0.97, 1.03), offset=st.floats(-1.0, 1.0))
def test_the_default_fit_recovers_random_rigs_within_three_standard_errors(
        tmp_path_factory, seed, l_oa, l_lq, l_kf, offset):
    folder = tmp_path_factory.mktemp('rig')
    true_file, truth = _true_rig(folder, {'geometry.l_oa': l_oa, 'geometry.l_lq': l_lq,
                                          'geometry.l_kf': l_kf, 'crank.angle_offset': offset})
    bag = folder / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '8', '--params-file', str(true_file),
                    '--noise', '0.3', '--counts', '4096', '--seed', str(seed)]) == 0
    code, _, report = _calibrate(folder, bag)
    assert code == 0, report
    for name, true in truth.items():
        entry = report['parameters'][name]
        assert abs(entry['fitted'] - true) < 3 * entry['std_error'], (name, entry, true)
        limit = 0.01 if name == 'crank.angle_offset' else 0.005 * true
        assert abs(entry['fitted'] - true) < limit, (name, entry, true)


def test_a_noiseless_nominal_twin_gives_the_nominal_values_back(tmp_path):
    bag = tmp_path / 'nominal'
    assert rig_sim(['-o', str(bag), '--duration', '6', '--noise', '0', '--jitter-us', '0',
                    '--counts', str(2 ** 31), '--position-only']) == 0
    code, fitted, report = _calibrate(tmp_path, bag)
    assert code == 0, report
    for name, entry in report['parameters'].items():
        if name == 'crank.angle_offset':
            assert abs(entry['fitted']) < 1e-9, entry
        else:
            assert entry['fitted'] == pytest.approx(entry['nominal'], rel=1e-9), (name, entry)


def test_parameters_the_recording_cannot_separate_are_named_and_nothing_is_written(tmp_path):
    # the encoder offset and a lag common to every sensor shift the same phase: with a lag
    # fitted per sensor, only their sum is seen
    bag = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '6', '--seed', '2']) == 0
    code, fitted, report = _calibrate(tmp_path, bag, '--fit', 'imu.lower.lag_ms',
                                      'imu.intermediate.lag_ms', 'imu.upper.lag_ms')
    assert code == 1 and not fitted.exists()
    assert report['pass'] is False
    assert {'crank.angle_offset', 'imu.upper.lag_ms'} <= set(
        name for name, entry in report['parameters'].items() if entry['fitted'] is None)
    assert any('cannot tell apart' in problem for problem in report['problems'])


def test_a_lag_and_an_unknown_mounting_are_fitted(tmp_path):
    bag = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '8', '--seed', '4', '--lag-ms', 'upper=1.5',
                    '--mounting', 'upper=0,0,0.4', '--unknown-orientation']) == 0
    # the mounting unknown and not given: said, exit 2
    code, _, _ = _calibrate(tmp_path, bag)
    assert code == 2
    code, _, report = _calibrate(tmp_path, bag, '--mounting', 'lower=0,0,0',
                                 '--mounting', 'intermediate=0,0,0', '--fit',
                                 'imu.upper.lag_ms', 'imu.upper.mounting.yaw')
    assert code == 0, report
    assert report['parameters']['imu.upper.lag_ms']['fitted'] == pytest.approx(1.5, abs=0.05)
    assert report['parameters']['imu.upper.mounting.yaw']['fitted'] == pytest.approx(0.4,
                                                                                     abs=0.01)


def _ramping_bag(path):
    """A crank that keeps speeding up (epsilon = 5 % of omega^2): never steady for calibrate."""
    with BagWriter(path) as bag:
        bag.add_topic(f'/{topics.CRANK}', 'sensor_msgs/msg/JointState')
        bag.add_topic(f'/{topics.rig_imu("upper")}', 'sensor_msgs/msg/Imu')
        share, start = 0.05, 5.0
        for index in range(3000):
            t = index * 1e-3
            stamp = 1_000_000_000 + index * 1_000_000
            sec, nanosec = divmod(stamp, 1_000_000_000)
            angle = -math.log(1 - share * start * t) / share
            bag.write(f'/{topics.CRANK}', stamp, joint_state_bytes(
                sec, nanosec, 'crank', math.fmod(angle, 2 * math.pi),
                start / (1 - share * start * t)))
            bag.write(f'/{topics.rig_imu("upper")}', stamp,
                      imu_bytes(sec, nanosec, 'upper_imu', (0, 0, 0, 1), (0.0, 0.0, 9.8)))


@pytest.mark.parametrize('make, says', [
    (lambda bag: rig_sim(['-o', str(bag), '--duration', '2', '--twin-only']),
     'no accelerometer'),
    (lambda bag: rig_sim(['-o', str(bag), '--duration', '0.3']), 'steady crank cycles'),
    (lambda bag: rig_sim(['-o', str(bag), '--duration', '3', '--frequency', '0.2']),
     'never reached a steady speed'),
    (_ramping_bag, 'never reached a steady speed'),
])
def test_unusable_bags_are_one_line_and_exit_2(tmp_path, capsys, make, says):
    bag = tmp_path / 'bag'
    make(bag)
    capsys.readouterr()
    code = calibrate([str(bag), '-o', str(tmp_path / 'out.yaml')])
    err = capsys.readouterr().err
    assert code == 2 and says in err and err.count('\n') == 1, err
    assert not (tmp_path / 'out.yaml').exists()


def test_an_unknown_fit_name_is_refused_naming_it(tmp_path, capsys):
    bag = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '1']) == 0
    capsys.readouterr()
    assert calibrate([str(bag), '-o', str(tmp_path / 'o.yaml'), '--fit',
                      'geometry.l_xx']) == 2
    assert 'geometry.l_xx' in capsys.readouterr().err


def test_the_readmes_worked_example_runs_as_written(tmp_path, monkeypatch, capsys):
    # the README's rig_sim, calibrate and validate lines, run as they stand (from a folder of
    # their own, with the repository's examples/)
    import shlex
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    readme = (root / 'README.md').read_text()
    section = readme.split('## Beside a rig', 1)[1].split('\n## ', 1)[0]
    commands = [shlex.split(line) for line in section.splitlines()
                if line.startswith(('.venv/bin/rig_sim', '.venv/bin/calibrate',
                                    '.venv/bin/validate'))]
    assert [c[0] for c in commands] == ['.venv/bin/rig_sim', '.venv/bin/calibrate',
                                        '.venv/bin/validate']
    (tmp_path / 'examples').symlink_to(root / 'examples')
    monkeypatch.chdir(tmp_path)
    mains = {'rig_sim': rig_sim, 'calibrate': calibrate, 'validate': validate}
    codes = [mains[command[0].rsplit('/', 1)[1]](command[1:]) for command in commands]
    assert codes == [0, 0, 0], capsys.readouterr()
    report = json.loads((tmp_path / 'fit.json').read_text())
    assert report['parameters']['crank.angle_offset']['fitted'] == pytest.approx(0.3, abs=0.01)
