# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The monitor's rules: the default bands at the issue's operating points, hysteresis, STALE."""

import math
import re

import numpy as np
import pytest

from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import (Band, bands_from_parameters, CYCLE_MARGIN,
                                                 cycle_window, DriveRule, ERROR, LIMIT_PARAMETERS,
                                                 OK, STALE, TrayRule, WARN)
from shaker_twin.model.schema import values_from

BANDS = bands_from_parameters(values_from(LIMIT_PARAMETERS, {}))


def _run(frequency, tray, seconds=0.5, rate=1000.0, rule=None, start=0.0):
    linkage = Linkage(Geometry.paper())
    times = start + np.arange(int(seconds * rate)) / rate
    omega = 2 * math.pi * frequency
    motion = linkage.solve(omega * times, omega).tray(tray)
    rule = rule or TrayRule(tray, BANDS[tray])
    for time, (ax, az) in zip(times, motion.acceleration):
        rule.add(time, ax, az)
    return rule, rule.verdict(times[-1], cycle_window(omega, 1.0), 0.5)


@pytest.mark.parametrize('frequency, upper_level', [(6.0, WARN), (10.0, OK), (13.0, WARN),
                                                    (15.0, ERROR)])
def test_default_bands_at_the_issues_operating_points(frequency, upper_level):
    assert _run(frequency, 'upper')[1].level == upper_level
    for tray in ('lower', 'intermediate'):
        assert _run(frequency, tray)[1].level == OK


def test_messages_say_which_limit_and_by_how_much():
    assert _run(6.0, 'upper')[1].message == \
        'throw number 0.43 below the warn limit 1.00 by 0.57'
    # sampled at 1 kHz, the peaks fall a little short of the model's 4.886 g and 2.325 g
    assert re.fullmatch(r'horizontal 4\.8\d g above the warn limit 4\.00 by 0\.8\d; '
                        r'vertical 2\.3\d g above the warn limit 2\.00 by 0\.3\d',
                        _run(13.0, 'upper')[1].message)
    assert 'above the error limit 6.00' in _run(15.0, 'upper')[1].message


def test_peaks_are_the_models_at_10_hz():
    verdict = _run(10.0, 'upper')[1]
    assert verdict.values['horizontal_g'] == pytest.approx(2.891, abs=1e-3)
    assert verdict.values['vertical_g'] == pytest.approx(1.376, abs=1e-3)
    assert verdict.values['throw_number'] == pytest.approx(1.194, abs=1e-3)


def test_hysteresis_holds_a_level_until_the_value_is_back_inside():
    rule = TrayRule('t', {'horizontal_g': Band(warn_max=1.0)}, hysteresis=0.05)
    g0 = 9.80665
    levels = []
    for step, value in enumerate([1.01, 0.99, 1.01, 0.97, 0.96, 0.94, 0.99, 1.02]):
        rule.add(float(step), value * g0, 0.0)
        levels.append(rule.verdict(float(step), 0.5, 10.0).level)
    assert levels == [WARN, WARN, WARN, WARN, WARN, OK, OK, WARN]


def test_stale_without_data_and_judged_afresh_after():
    rule, verdict = _run(15.0, 'upper')
    assert verdict.level == ERROR
    assert rule.verdict(rule.last_received + 0.6, 0.1, 0.5).level == STALE
    _, verdict = _run(10.0, 'upper', rule=rule, start=10.0)
    assert verdict.level == OK


def test_no_data_yet_is_stale():
    verdict = TrayRule('upper', BANDS['upper']).verdict(0.0, 0.1, 0.5)
    assert (verdict.level, verdict.message) == (STALE, 'no data yet')


def test_window_is_a_cycle_with_margin_or_the_fallback():
    assert cycle_window(2 * math.pi * 10, 1.0) == pytest.approx(CYCLE_MARGIN * 0.1)
    assert cycle_window(0.5, 1.0) == 1.0
    assert cycle_window(None, 0.7) == 0.7
    assert cycle_window(0.0, 0.7) == 0.7


def test_non_finite_samples_are_refused_and_time_going_back_starts_over():
    rule = TrayRule('upper', BANDS['upper'])
    assert not rule.add(0.0, math.nan, 0.0)
    assert rule.samples == 0
    _run(15.0, 'upper', rule=rule, start=100.0)
    _, verdict = _run(10.0, 'upper', rule=rule, start=0.0)   # a replay restarted
    assert verdict.level == OK


def test_every_tray_has_bands():
    assert set(BANDS) == set(TRAYS)


def test_the_vibration_line_is_the_principal_axis_of_the_accelerations():
    rule, _ = _run(10.0, 'upper')
    window = cycle_window(2 * math.pi * 10.0, 1.0)
    # over the 1.25 cycles of the window: within 0.1 deg of the path slope (24.02)
    assert math.degrees(rule.vibration_angle(window)) == pytest.approx(24.02, abs=0.1)
    inclined, _ = _run(10.0, 'upper', rule=TrayRule('upper', BANDS['upper'], deck_angle=0.1))
    assert inclined.vibration_angle(window) == pytest.approx(rule.vibration_angle(window) - 0.1)
    assert TrayRule('upper', BANDS['upper']).vibration_angle(window) is None


def test_the_drive_rule_judges_peak_torque_and_power():
    rule = DriveRule({'crank_torque': Band(warn_max=1.0, error_max=2.0),
                      'drive_power': Band(warn_max=100.0)},
                     {'crank_torque': 0.1, 'drive_power': 1.0})
    omega = 2 * math.pi * 10
    levels = []
    for step, torque in enumerate([0.5, -1.5, 0.95, 0.85, -2.5]):
        assert rule.add(step * 1.0, torque, omega)
        levels.append(rule.verdict(step * 1.0, 0.5, 10.0))
    assert [v.level for v in levels] == [OK, WARN, WARN, OK, ERROR]
    assert levels[1].values == {'crank_torque': 1.5, 'drive_power': pytest.approx(1.5 * omega)}
    assert levels[1].message.startswith('peak crank torque 1.50 N m above the warn limit 1.00')
    assert 'peak drive power 94.25 W' not in levels[1].message  # under its own limit
    assert not rule.add(9.0, math.nan, omega)


def test_accelerations_near_the_float_limit_give_no_angle_and_no_error():
    rule = TrayRule('upper', BANDS['upper'])
    for step, value in enumerate((1.7e308, -1.7e308, 1e308, 0.0)):
        assert rule.add(step * 1e-3, value, value)
    assert rule.vibration_angle(1.0) is None
    assert not rule.add(1.0, 1.7e308, 1.7e308 * 0 + math.inf)
