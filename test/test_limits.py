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
                                                 OK, RunUp, STALE, TrayRule,
                                                 twin_bands_from_parameters, TwinRule, WARN)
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


def test_a_clock_that_leaps_ahead_of_arriving_data_is_no_silence():
    # a live node checks every 50 ms; between two checks its clock (a replay catching up, a
    # wall clock stepped forward) went 0.6 s ahead while samples kept coming in real time
    rule, _ = _run(10.0, 'upper', rate=100.0)
    rule.heard(100.0)
    rule.add(rule.last_stamp + 0.01, 1.0, 9.0, received=rule.last_received)
    rule.heard(100.05)
    now = rule.last_received + 0.6
    assert rule.verdict(now, 0.1, 0.5, steady_now=100.05).level != STALE
    # silence on both clocks is stale; without the steady clock (offline) the stamps decide
    rule.heard(100.6)
    assert rule.verdict(now, 0.1, 0.5, steady_now=100.6).message == 'no data for 0.6 s'
    assert rule.verdict(now, 0.1, 0.5).level == STALE
    # a paused clock (a paused replay) is no silence either, however long the steady one runs
    assert rule.verdict(rule.last_received + 0.1, 0.1, 0.5, steady_now=200.0).level != STALE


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


def test_a_level_held_by_the_hysteresis_says_so_and_not_a_negative_excess():
    # the upper tray's throw number: WARN below 1 (a minimum), left above 1 + 0.05
    rule = TrayRule('upper', BANDS['upper'], hysteresis=0.05)
    rule.add(-0.5, 0.0, -0.9 * 9.80665)      # a full window of data: minima are judged
    rule.add(0.0, 0.0, -0.9 * 9.80665)
    assert rule.verdict(0.0, 0.5, 1.0).level == WARN
    rule.add(1.0, 0.0, -1.03 * 9.80665)       # back inside, but by less than the hysteresis
    verdict = rule.verdict(1.0, 0.5, 1.0)
    assert verdict.level == WARN
    assert verdict.message == ('throw number 1.03 not yet 0.05 above the warn limit 1.00 '
                               '(hysteresis)')
    rule.add(2.0, 0.0, -1.06 * 9.80665)
    assert rule.verdict(2.0, 0.5, 1.0).level == OK


def _hz(frequency: float) -> float:
    return 2.0 * math.pi * frequency


def test_a_commanded_run_up_is_a_state_until_the_crank_is_there_for_a_window():
    run_up = RunUp()
    run_up.command(_hz(10.0))
    assert run_up.state(0.125) == 'the drive is commanded to 10 Hz; its speed not heard yet'
    run_up = RunUp()
    run_up.speed(0.0, 0.0)
    run_up.speed(0.2, 0.0)
    assert run_up.state(0.125) is None                # no command known: judged as ever
    run_up.command(_hz(10.0))
    run_up.speed(0.5, _hz(4.2))
    assert run_up.state(0.125) == 'running up, 4.2 of 10 Hz'
    run_up.speed(0.9, _hz(9.7))
    run_up.speed(0.95, _hz(9.9))                       # within 2 %: there, but the window
    assert run_up.state(0.125) == 'at the commanded 10 Hz, settling'   # still holds the ramp
    run_up.speed(1.0, _hz(10.0))
    assert run_up.state(0.125) == 'at the commanded 10 Hz, settling'
    run_up.speed(1.03, _hz(10.0))
    assert run_up.state(0.125) is None                 # a whole window at speed: judged
    run_up.command(_hz(5.0))
    run_up.speed(1.2, _hz(9.0))
    assert run_up.state(0.125) == 'running down, 9.0 of 5 Hz'
    run_up.command(0.0)
    run_up.speed(1.3, _hz(3.2))
    assert run_up.state(0.125) == 'stopping, 3.2 Hz'
    run_up.speed(1.4, 0.0)
    assert run_up.state(0.125) == 'at rest, as commanded'
    run_up.speed(0.2, _hz(1.0))                        # time went back: starts over
    assert run_up.state(0.125) == 'stopping, 1.0 Hz'


def test_a_run_up_ignores_non_finite_speeds_and_commands():
    run_up = RunUp()
    run_up.command(_hz(10.0))
    run_up.command(math.nan)
    assert run_up.target == _hz(10.0)
    run_up.speed(0.0, _hz(10.0))
    run_up.speed(0.01, math.inf)
    run_up.speed(1.0, _hz(10.0))
    assert run_up.state(0.125) is None


def test_without_a_command_a_changing_speed_is_a_run_up_and_a_steady_one_is_judged():
    run_up = RunUp()
    run_up.speed(0.0, _hz(0.1))
    assert run_up.state(0.125) == 'the crank heard for 0.00 s, at 0.1 Hz'
    run_up = RunUp()
    for step in range(101):                 # 0 to 10 Hz in 1 s, 10 ms apart
        run_up.speed(step * 0.01, _hz(step * 0.1))
    assert run_up.state(0.125) == 'running up, 10.0 Hz'
    for step in range(1, 20):
        run_up.speed(1.0 + step * 0.01, _hz(10.0))
    assert run_up.state(0.125) is None
    run_up.speed(1.3, _hz(9.0))
    assert run_up.state(0.125) == 'running down, 9.0 Hz'
    run_up.command(_hz(10.0))                # the command heard late: it becomes the reference
    assert run_up.state(0.125) == 'running up, 9.0 of 10 Hz'


def test_trays_moving_before_the_crank_is_heard_wait_a_grace_then_are_judged():
    run_up = RunUp()
    assert run_up.state(0.125, now=10.0) is None        # nothing moves: nothing to say
    run_up.heard_motion(10.0)
    assert run_up.state(0.125, now=12.0) == "the crank's speed not heard yet"
    assert run_up.state(0.125, now=15.5) is None        # beyond the grace: judged as ever


def _twin_rule():
    return TwinRule(*twin_bands_from_parameters(values_from(LIMIT_PARAMETERS, {})))


def test_the_twin_keeping_up_is_ok_and_says_how_far_behind_the_trays_are():
    rule = _twin_rule()
    # nothing judged before the crank and a tray are heard
    assert not rule.check(0.0, 100.0, 0.05, None, [])
    assert not rule.check(0.05, 100.05, 0.05, 1.0, [])
    for index in range(40):
        now = 0.1 + 0.05 * index
        assert rule.check(now, 100.1 + 0.05 * index, 0.05, now, [now - 0.003, now - 0.002])
    verdict = rule.verdict(now, 1.0, 0.5)
    assert verdict.level == OK and verdict.message == 'keeping up: the trays 3 ms behind the crank'
    assert verdict.values['trays_behind_s'] == pytest.approx(0.003)
    assert verdict.values['check_late_s'] == pytest.approx(0.0, abs=1e-9)


def test_trays_trailing_the_crank_are_the_twin_behind_with_hysteresis_and_never_stale():
    rule = _twin_rule()
    trays = 0.0
    levels, lags = [], []
    # the kinematics stops for 1.2 s: its trays trail the crank by up to 1.2 s, then catch up
    for index in range(120):
        crank = 0.05 * (index + 1)
        trays = crank if index < 20 or index >= 44 else trays
        lags.append(crank - trays)
        rule.check(crank, 100.0 + crank, 0.05, crank, [trays, crank])
        verdict = rule.verdict(crank, 1.0, 0.5)
        levels.append(verdict.level)
        if index == 43:
            assert verdict.level == WARN, verdict
            assert verdict.message.startswith("behind: the trays' accelerations behind the "
                                              'crank by 1.20 s above the warn limit 0.50')
            assert verdict.message.endswith('judged on what has arrived')
    assert STALE not in levels and ERROR not in levels
    first_warn = levels.index(WARN)
    assert first_warn == next(index for index, lag in enumerate(lags) if lag > 0.5)
    # the worst lag of the last second: WARN until it has left the window, then OK
    assert levels[first_warn:62] == [WARN] * (62 - first_warn)
    assert levels[66:] == [OK] * (120 - 66)


def test_late_checks_are_the_monitor_behind_and_time_going_back_is_no_lag():
    rule = _twin_rule()
    rule.check(1.0, 10.0, 0.05, 1.0, [1.0])
    rule.check(1.05, 10.85, 0.05, 1.05, [1.05])          # 0.8 s later than due
    verdict = rule.verdict(1.05, 1.0, 0.5)
    assert verdict.level == WARN and "the monitor's checks late by 0.80 s" in verdict.message
    assert verdict.values['check_late_s'] == pytest.approx(0.8)
    # a looping replay: the crank goes back before the trays have; no lag, the windows restart
    rule.check(0.01, 10.9, 0.05, 0.01, [1.05])
    verdict = rule.verdict(0.01, 1.0, 0.5)
    assert verdict.values['trays_behind_s'] == 0.0
    assert verdict.values['check_late_s'] == pytest.approx(0.0, abs=1e-9)


def test_a_window_not_full_yet_judges_the_maxima_only():
    # after the start, or after time went back (a stepped clock, a looping replay), a window
    # holds less than a cycle: its throw number is short of the truth, not of its minimum
    rule = TrayRule('upper', BANDS['upper'])
    times = np.arange(0.0, 0.2, 0.001)
    rule.add(100.0, 0.0, -1.2 * 9.80665)
    for time in times:
        rule.add(time, 0.0, -0.2 * 9.80665)               # restarted: time went back
    assert rule.verdict(times[-1], 0.5, 1.0).level == OK
    rule.add(0.2, 0.0, 7.0 * 9.80665)                     # a maximum tells at once
    assert rule.verdict(0.2, 0.5, 1.0).level == ERROR
    for time in np.arange(0.201, 0.8, 0.001):
        rule.add(time, 0.0, -0.2 * 9.80665)
    verdict = rule.verdict(0.799, 0.5, 1.0)               # full again: the minimum is judged
    assert verdict.level == WARN and 'throw number 0.20 below the warn limit' in verdict.message


def test_a_hole_in_the_stamps_leaves_a_window_not_full():
    # a wall clock stepped forward by 5 s (or a stream paused and resumed): what came since is
    # less than a cycle, and judged by its maxima until it is a window long
    rule, verdict = _run(10.0, 'upper')
    assert verdict.level == OK
    times = 5.5 + np.arange(0.0, 0.03, 0.001)
    for time in times:
        rule.add(time, 0.0, -0.2 * 9.80665)                # a throw number 0.2, briefly
    assert rule.verdict(times[-1], 0.5, 1.0).level == OK
    for time in np.arange(5.53, 6.1, 0.001):
        rule.add(time, 0.0, -0.2 * 9.80665)
    verdict = rule.verdict(6.099, 0.5, 1.0)               # a window since the hole: judged
    assert verdict.level == WARN and 'throw number 0.20 below the warn limit' in verdict.message


def test_a_slow_stream_is_no_stream_of_holes():
    # samples 0.2 s apart, steadily: their spacing, not a hole; the window fills
    rule = TrayRule('upper', BANDS['upper'])
    for time in np.arange(0.0, 2.0, 0.2):
        rule.add(time, 0.0, -0.2 * 9.80665)
    assert rule.verdict(1.8, 0.5, 1.0).level == WARN


def _with_trough_lost(note_lost: bool):
    # the upper tray at 10 Hz (throw number 1.19, band minimum 1.0), its trough's 30 ms lost on
    # the way, as a best-effort link drops them on a saturated machine
    linkage = Linkage(Geometry.paper())
    times = np.arange(0, 600) / 1000.0
    omega = 2 * math.pi * 10.0
    acceleration = linkage.solve(omega * times, omega).tray('upper').acceleration
    rule = TrayRule('upper', BANDS['upper'])
    # the deepest point of the last cycle: where the throw number peaks (z most negative)
    trough = 500 + int(np.argmin(acceleration[500:, 1]))
    lost = range(trough - 15, trough + 15)
    for index, (time, (ax, az)) in enumerate(zip(times, acceleration)):
        if index in lost:
            continue
        if note_lost and index == lost.stop:
            rule.note_lost(len(lost))
        rule.add(time, ax, az)
    return rule, rule.verdict(times[-1], cycle_window(omega, 1.0), 0.5), times[-1]


def test_samples_lost_on_the_way_leave_the_window_judged_by_its_maxima():
    rule, verdict, _ = _with_trough_lost(note_lost=False)
    # unknown to the rule, the gap reads as a throw number short of its minimum: a false alarm
    assert verdict.level == WARN and 'throw number' in verdict.message
    rule, verdict, end = _with_trough_lost(note_lost=True)
    assert verdict.level == OK and rule.lost == 30
    # a level above its band still tells at once, loss or not
    rule.add(end + 0.001, 0.0, 7.0 * 9.80665)
    assert rule.verdict(end + 0.001, 0.125, 0.5).level == ERROR
