# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The monitor's rig watching, without a graph: a batch of accelerometer messages judged."""

import numpy as np
import pytest

from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import bands_from_parameters
from shaker_twin.model.monitoring.rig_watch import (NON_FINITE, NOT_NEWER, RigWatch,
                                                    SAMPLES_MISSING, SPEED_CHANGED, WRONG_FRAME,
                                                    ZERO_QUATERNION)
from shaker_twin.model.schema import values_from
from shaker_twin.parameters.registry import NODE_PARAMETERS


def _watch():
    values = values_from(NODE_PARAMETERS['monitor'], {})
    bands = bands_from_parameters(values)
    return RigWatch('upper', bands['upper'], 0.0, 0.05, values, (0.0, 0.0, 0.0, 1.0))


def test_a_batch_is_judged_message_by_message_in_order():
    watch = _watch()
    second = 1_000_000_000
    stamps = np.array([5, 6, 6, 7, 8, 9, 2, 3], np.int64) * second // 10 + 100 * second
    stamps[6:] -= 50 * second                        # the clock restarted: a looping replay
    frame_ok = np.array([True, True, True, False, True, True, True, True])
    orientation = np.tile([0.0, 0.0, 0.0, 1.0], (8, 1))
    orientation[4] = 0.0                               # a quaternion of length 0
    force = np.tile([0.0, 0.0, 9.80665], (8, 1))
    force[5, 0] = np.nan
    accepted, acceleration = watch.add_imus(stamps, frame_ok, orientation,
                                            np.zeros(8, bool), force, 1.0)
    # 0, 1 taken; 2 repeats 1's stamp; 3 names another frame; 4 has no orientation; 5 is NaN;
    # 6 restarts the stream, 7 follows it
    assert accepted.tolist() == [0, 1, 6, 7]
    np.testing.assert_allclose(acceleration, 0.0, atol=1e-12)     # at rest: gravity removed
    assert watch.received == 8
    assert dict(watch.dropped) == {NOT_NEWER: 1, WRONG_FRAME: 1, ZERO_QUATERNION: 1,
                                   NON_FINITE: 1}
    # the measured peaks follow the restarted clock
    assert watch.measured.last_stamp == stamps[7] * 1e-9


def test_an_unknown_orientation_uses_the_mounting():
    values = values_from(NODE_PARAMETERS['monitor'], {})
    # mounted turned half a turn about x: the sensor's z points down
    watch = RigWatch(TRAYS[2], bands_from_parameters(values)['upper'], 0.0, 0.05, values,
                     (1.0, 0.0, 0.0, 0.0))
    accepted, acceleration = watch.add_imus(
        np.array([10], np.int64), np.array([True]), np.zeros((1, 4)), np.array([True]),
        np.array([[0.0, 0.0, -9.80665]]), 1.0)
    assert accepted.tolist() == [0] and watch.orientation_from == 'mounting'
    np.testing.assert_allclose(acceleration, 0.0, atol=1e-12)


def _at_rest(watch, count, start_s, now):
    # an accelerometer at rest: throw number 0, far below the upper tray's minimum
    stamps = (np.arange(count, dtype=np.int64) + int(start_s * 1000)) * 1_000_000
    watch.add_imus(stamps, np.ones(count, bool), np.tile([0.0, 0.0, 0.0, 1.0], (count, 1)),
                   np.zeros(count, bool), np.tile([0.0, 0.0, 9.80665], (count, 1)), now)


def test_messages_the_monitor_never_took_are_said_and_not_judged_as_the_rigs():
    from shaker_twin.model.monitoring.limits import OK, WARN
    # all taken: a rig at rest on the upper tray is a WARN (throw number below its minimum)
    watch = _watch()
    _at_rest(watch, 200, 0.0, 1.0)
    watch.note_losses(200, 0, 1.0)
    verdict = watch.verdict(1.0, 0.15, 0.5)
    assert verdict.level == WARN and 'throw number' in verdict.message
    assert verdict.values['not_taken'] == 0
    # 300 sent, 100 never taken (the monitor behind): said; its troughs not judged, as a hole
    # in the data may be one; the rate counts what the rig sent
    watch = _watch()
    _at_rest(watch, 200, 0.0, 1.0)
    watch.note_losses(200, 100, 1.0)
    verdict = watch.verdict(1.0, 0.15, 0.5)
    assert verdict.level == OK, verdict
    assert '33% of the accelerometer messages of the last 1 s were sent but not taken' in \
        verdict.message and verdict.values['not_taken'] == 100
    _at_rest(watch, 300, 0.2, 1.6)
    watch.note_losses(300, 0, 1.6)
    assert watch.rate() == pytest.approx(1000.0)
    # a second later without more losses: judged in full again
    _at_rest(watch, 300, 0.5, 2.7)
    watch.note_losses(300, 0, 2.7)
    assert watch.verdict(2.7, 0.15, 0.5).level == WARN


def test_the_rate_is_the_stamps_not_the_arrivals():
    # a starved rig or monitor: a second's messages in one batch, then none for a while
    watch = _watch()
    _at_rest(watch, 1000, 0.0, 100.0)
    assert watch.rate() == pytest.approx(1000.0)
    assert watch.rate() is None                       # nothing new: nothing said
    _at_rest(watch, 10, 1.0, 103.0)
    assert watch.rate() is None                       # too few to say
    _at_rest(watch, 2000, 1.01, 103.0)                # two seconds at once, after a pause
    assert watch.rate() == pytest.approx(1000.0)
    # a looping replay: the clock back 4 s, the rate the same on both sides of the jump
    for step in range(1, 10):
        _at_rest(watch, 500, 0.5 * step, 97.0 + 0.5 * step)
        assert watch.rate() == pytest.approx(1000.0), step


def test_a_sensor_at_another_rate_is_said():
    from shaker_twin.model.monitoring.limits import WARN
    watch = _watch()
    stamps = np.arange(200, dtype=np.int64) * 2_500_000          # 400 Hz
    watch.add_imus(stamps, np.ones(200, bool), np.tile([0.0, 0.0, 0.0, 1.0], (200, 1)),
                   np.zeros(200, bool), np.tile([0.0, 0.0, 9.80665], (200, 1)), 1.0)
    verdict = watch.verdict(1.0, 0.15, 0.5, minima=False)
    assert verdict.level == WARN and '400 messages a second, expected 1000' in verdict.message
    # one in five lost on the way: the sensor's rate still (the losses are said apart)
    watch = _watch()
    stamps = np.array([index for index in range(500) if index % 5], np.int64) * 1_000_000
    watch.add_imus(stamps, np.ones(len(stamps), bool),
                   np.tile([0.0, 0.0, 0.0, 1.0], (len(stamps), 1)), np.zeros(len(stamps), bool),
                   np.tile([0.0, 0.0, 9.80665], (len(stamps), 1)), 1.0)
    assert watch.rate() == pytest.approx(1000.0)


def _feed(watch, times, angles, speed, gain=1.0):
    """Give the twin and the rig the tray motion at ``times`` [s] (the rig's ``gain`` times)."""
    stamps = (np.asarray(times) * 1e9).astype(np.int64)
    x, z = 30.0 * np.cos(angles), 15.0 * np.sin(angles)
    for stamp, ax, az in zip(stamps.tolist(), x.tolist(), z.tolist()):
        watch.add_twin(stamp, ax, az)
    count = len(stamps)
    force = np.column_stack([gain * x, np.zeros(count), gain * z + 9.80665])
    watch.add_imus(stamps, np.ones(count, bool), np.tile([0.0, 0.0, 0.0, 1.0], (count, 1)),
                   np.zeros(count, bool), force, float(times[-1]))
    watch.match(speed)


def test_cycles_of_a_run_up_are_not_compared_a_steady_crank_is():
    watch = _watch()
    # a ramp from 2 to 10 Hz in 2 s, fed in 10 ms batches at the speed of each batch
    acceleration = 2 * np.pi * 8.0 / 2.0
    for start in np.arange(0.0, 2.0, 0.01):
        times = start + np.arange(10) * 1e-3
        speed = 2 * np.pi * 2.0 + acceleration * times
        angles = 2 * np.pi * 2.0 * times + 0.5 * acceleration * times ** 2
        _feed(watch, times, angles, float(speed[-1]))
    assert watch.figures() == {}          # one frequency fits none of those cycles
    ramp_cycles = watch.cycles_refused[SPEED_CHANGED]
    assert ramp_cycles >= 5 and set(watch.cycles_refused) == {SPEED_CHANGED}
    verdict = watch.verdict(2.0, 0.2, 1.0)
    assert verdict.message == ('within limits; comparing with the twin; '
                               f'{ramp_cycles} cycles not compared ({SPEED_CHANGED}: '
                               f'{ramp_cycles})')
    # then steady at 10 Hz: compared, and the same motion matches
    omega, offset = 2 * np.pi * 10.0, 2 * np.pi * 2.0 * 2.0 + 0.5 * acceleration * 4.0
    for start in np.arange(2.0, 3.0, 0.01):
        times = start + np.arange(10) * 1e-3
        _feed(watch, times, offset + omega * (times - 2.0), omega)
    figures = watch.figures()
    assert figures['cycles'] == 4
    assert figures['amplitude_ratio_x'] == pytest.approx(1.0, abs=1e-6)
    assert figures['phase_lag_ms'] == pytest.approx(0.0, abs=1e-3)


def test_cycles_with_samples_missing_are_counted_and_said_until_one_is_compared():
    watch = _watch()
    omega = 2 * np.pi * 10.0
    # steady at 10 Hz, but every 10 ms batch loses its last 6 samples (a starved twin): no
    # cycle without a hole, so none compared, and the status says why it waits
    for start in np.arange(0.0, 1.0, 0.01):
        times = start + np.arange(4) * 1e-3
        _feed(watch, times, omega * times, omega)
    refused = watch.cycles_refused[SAMPLES_MISSING]
    assert refused >= 8 and watch.figures() == {}
    message = watch.verdict(1.0, 0.2, 1.0).message
    assert message.endswith(f'{refused} cycles not compared ({SAMPLES_MISSING}: {refused})')
    # whole batches again: compared, and the message no longer carries the old refusals
    for start in np.arange(1.0, 1.6, 0.01):
        times = start + np.arange(10) * 1e-3
        _feed(watch, times, omega * times, omega)
    assert watch.figures()['cycles'] == 4
    assert watch.verdict(1.6, 0.2, 1.0).message == 'within limits, matching the twin'
    # the run's count is kept (with the cycle across the change, which had its holes too)
    assert watch.cycles_refused[SAMPLES_MISSING] in (refused, refused + 1)
    # holes again after cycles were compared: the figures are kept, and once a window's
    # worth of cycles is left out in a row the message says so (and they judge no fault)
    for start in np.arange(1.6, 2.6, 0.01):
        times = start + np.arange(4) * 1e-3
        _feed(watch, times, omega * times, omega)
    assert watch.figures()['cycles'] == 4
    since = sum(watch._refused_since_compared.values())
    assert since >= watch.window_cycles
    assert watch.verdict(2.6, 0.2, 1.0).message == (
        f'within limits; the last {since} cycles not compared ({SAMPLES_MISSING}: {since})')


def test_a_comparison_that_cannot_judge_says_so_and_holds_no_fault():
    # a rig 8 % too strong: WARN once compared; then every cycle has a hole (a starved twin)
    # for over a window's worth: the status says the comparison is that old and is no fault
    # (a fault mended in the meantime would stay shown); compared again, the WARN is back
    watch = _watch()
    omega = 2 * np.pi * 10.0
    for start in np.arange(0.0, 0.8, 0.01):
        times = start + np.arange(10) * 1e-3
        _feed(watch, times, omega * times, omega, gain=1.08)
    compared = watch.verdict(0.8, 0.2, 1.0)
    assert compared.level == 1 and 'amplitude error' in compared.message
    for start in np.arange(0.8, 1.8, 0.01):
        times = start + np.arange(4) * 1e-3
        _feed(watch, times, omega * times, omega, gain=1.08)
    stale = watch.verdict(1.8, 0.2, 1.0)
    since = sum(watch._refused_since_compared.values())
    assert since >= watch.window_cycles
    assert stale.level == 0, stale
    assert stale.message == (f'within limits; the last {since} cycles not compared '
                             f'({SAMPLES_MISSING}: {since})')
    assert float(stale.values['amplitude_ratio_x']) == pytest.approx(1.08, abs=0.01)
    for start in np.arange(1.8, 2.4, 0.01):
        times = start + np.arange(10) * 1e-3
        _feed(watch, times, omega * times, omega, gain=1.08)
    assert watch.verdict(2.4, 0.2, 1.0).level == 1
