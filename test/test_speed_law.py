# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The drive profile: smooth ramps, linear sweeps, and an angle that is the speed's integral."""

import math

import numpy as np
import pytest

from shaker_twin.model.mechanism.speed_law import DriveProfile, MAX_FREQUENCY_HZ


def _integral(profile, start, stop, count=200_001):
    times = np.linspace(start, stop, count)
    speeds = np.array([profile.speed(t) for t in times])
    return np.trapezoid(speeds, times)


def test_ramp_from_rest_is_smooth_and_reaches_the_target():
    profile = DriveProfile()
    profile.ramp_to(0.0, 10.0, 2.0)
    times = np.linspace(0.0, 2.0, 2001)
    frequencies = np.array([profile.frequency(t) for t in times])
    assert frequencies[0] == 0.0 and frequencies[-1] == pytest.approx(10.0)
    assert np.all(np.diff(frequencies) >= 0.0)
    # half-cosine: the angular acceleration is zero at both ends, continuous, peak pi/2 * mean
    assert profile.angular_acceleration(0.0) == pytest.approx(0.0, abs=1e-12)
    assert profile.angular_acceleration(2.0) == pytest.approx(0.0, abs=1e-9)
    assert profile.angular_acceleration(1.0) == pytest.approx(2 * math.pi * 10 / 2 * math.pi / 2)
    assert profile.settled(2.0) and not profile.settled(1.99)


def test_angular_acceleration_is_the_derivative_of_speed():
    profile = DriveProfile()
    profile.ramp_to(0.0, 12.0, 1.5)
    for time in np.linspace(0.01, 1.49, 37):
        step = 1e-6
        numeric = (profile.speed(time + step) - profile.speed(time - step)) / (2 * step)
        assert profile.angular_acceleration(time) == pytest.approx(numeric, rel=1e-6)


def test_angle_is_the_exact_integral_of_speed_through_changes():
    profile = DriveProfile(start_angle=0.4)
    profile.ramp_to(0.0, 10.0, 2.0)
    angle_before = profile.angle(3.1)
    profile.ramp_to(3.1, 13.0, 0.5)           # a run-time change, mid-hold
    assert profile.angle(3.1) == pytest.approx(angle_before, abs=1e-12)   # continuous
    assert profile.speed(3.1) == pytest.approx(2 * math.pi * 10.0)        # no speed jump
    profile_total = profile.angle(5.0) - 0.4
    assert profile_total == pytest.approx(_integral_chain(), rel=1e-9)


def _integral_chain():
    first = DriveProfile()
    first.ramp_to(0.0, 10.0, 2.0)
    second = DriveProfile()
    second.ramp_to(0.0, 10.0, 2.0)
    second.ramp_to(3.1, 13.0, 0.5)
    return _integral(first, 0.0, 3.1) + _integral(second, 3.1, 5.0)


def test_change_mid_ramp_starts_from_the_present_speed():
    profile = DriveProfile()
    profile.ramp_to(0.0, 10.0, 2.0)
    present = profile.frequency(1.0)
    profile.ramp_to(1.0, 4.0, 1.0)
    assert profile.frequency(1.0) == pytest.approx(present)
    assert profile.frequency(2.0) == pytest.approx(4.0)


def test_sweep_is_linear_and_holds_its_end():
    profile = DriveProfile()
    profile.sweep(1.0, 4.0, 20.0, 8.0)
    assert profile.frequency(5.0) == pytest.approx(12.0)
    assert profile.angular_acceleration(5.0) == pytest.approx(2 * math.pi * 2.0)
    assert profile.frequency(30.0) == pytest.approx(20.0)
    assert profile.angle(9.0) - profile.angle(1.0) == pytest.approx(
        _integral(profile, 1.0, 9.0), rel=1e-9)


@pytest.mark.parametrize('frequency, says', [(-1.0, 'non-negative'), (math.nan, 'finite'),
                                             (MAX_FREQUENCY_HZ + 1, 'above the maximum')])
def test_bad_frequencies_are_refused(frequency, says):
    with pytest.raises(ValueError, match=says):
        DriveProfile().ramp_to(0.0, frequency, 1.0)


def test_a_sample_grid_skips_ahead_when_starved_and_moves_with_a_stepped_clock():
    from shaker_twin.model.mechanism.speed_law import SampleGrid
    ms = 1_000_000
    grid = SampleGrid(ms, 0.5)
    grid.start(10_000 * ms, 0)
    stamps, note = grid.due(10_004 * ms, 4 * ms)
    assert stamps == [(10_000 + k) * ms for k in range(5)] and note == ''
    # starved for 0.8 s (the steady clock moved as far): the drive's time follows, skipping
    stamps, note = grid.due(10_804 * ms, 804 * ms)
    assert note == 'fell 0.80 s behind the clock: skipped 799 samples' and len(stamps) == 1
    assert grid.seconds(stamps[0]) == pytest.approx(0.804)
    # the wall clock set back 5 s (the steady clock moved 5 ms): no wait, no skip; the drive
    # goes on where it was, its stamps 5 s earlier
    stamps, note = grid.due(5_809 * ms, 809 * ms)
    assert note.startswith('the clock was stepped back by 5 s')
    assert len(stamps) == 5 and grid.seconds(stamps[0]) == pytest.approx(0.805)
    assert stamps[-1] == 5_809 * ms
    # and set forward 3 s: the same, forward
    stamps, note = grid.due(8_819 * ms, 819 * ms)
    assert note.startswith('the clock was stepped forward by 3 s') and len(stamps) == 10
    assert grid.seconds(stamps[-1]) == pytest.approx(0.819)


def test_on_sim_time_a_pause_is_no_step_and_a_jump_back_moves_the_grid():
    from shaker_twin.model.mechanism.speed_law import SampleGrid
    ms = 1_000_000
    grid = SampleGrid(ms, 0.5)
    grid.start(4_000 * ms)
    assert len(grid.due(4_002 * ms)[0]) == 3
    # /clock paused (no steady clock here): nothing due, nothing said
    assert grid.due(4_002 * ms) == ([], '')
    # a looping replay: /clock back 4 s
    stamps, note = grid.due(2 * ms)
    assert note.startswith('the clock was stepped back by 4 s') and stamps == [2 * ms]
    assert grid.seconds(stamps[0]) == pytest.approx(0.003)


def test_angle_and_speed_in_one_call_are_the_same_bits_as_each_alone():
    # the crank driver's per-sample call: through a ramp, its hold, a sweep and a change
    # mid-ramp, at random times and at the segments' ends themselves
    profile = DriveProfile()
    profile.ramp_to(0.0, 10.0, 2.0)
    times = [0.0, 1.0, 2.0, np.nextafter(2.0, 3.0), 2.5, 1e4]
    profile_changes = [(lambda: profile.sweep(20.0, 3.0, 12.0, 5.0), [19.0, 20.0, 24.9, 25.0,
                                                                      30.0]),
                       (lambda: profile.ramp_to(31.0, 4.0, 3.0), [31.5, 34.0, 1e5])]
    generator = np.random.default_rng(7)
    for change, more in [(lambda: None, times)] + profile_changes:
        change()
        for time in [*more, *generator.uniform(0.0, 100.0, 200)]:
            assert profile.angle_and_speed(float(time)) == (profile.angle(float(time)),
                                                            profile.speed(float(time)))
