# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The crank stream: dropped samples, and how well it estimates the angular acceleration."""

import math

import numpy as np
import pytest

from shaker_twin.model.crank_stream import (ANGLE_OUT_OF_RANGE, CrankStream, NON_FINITE, NOT_NEWER,
                                            SPEED_OUT_OF_RANGE)
from shaker_twin.model.geometry import Geometry
from shaker_twin.model.kinematics import Linkage
from shaker_twin.model.speed_law import DriveProfile


def _feed(stream, times, speeds):
    return [stream.accept(t, 0.0, w) for t, w in zip(times, speeds)]


def test_constant_speed_gives_exactly_zero():
    samples = _feed(CrankStream(), np.arange(0, 1, 1e-3), np.full(1000, 62.8))
    assert all(sample.acceleration == 0.0 for sample in samples)


def test_linear_speed_gives_its_slope_exactly():
    times = 1.7e3 + np.arange(0, 1, 1e-3)   # an hour into a run: relative times keep precision
    samples = _feed(CrankStream(), times, 10.0 + 7.5 * (times - times[0]))
    assert [s.acceleration for s in samples[1:]] == pytest.approx([7.5] * 999, rel=1e-7)


def test_estimate_on_the_drives_ramp_and_its_effect_on_tray_acceleration():
    # the driver's 2 s ramp to 10 Hz sampled at 1 kHz, as the kinematics node sees it
    profile = DriveProfile()
    profile.ramp_to(0.0, 10.0, 2.0)
    times = np.arange(1, 2500) * 1e-3
    stream = CrankStream(window=0.02)
    errors, effect = [], []
    linkage = Linkage(Geometry.paper())
    for time in times:
        sample = stream.accept(time, profile.angle(time), profile.speed(time))
        exact = profile.angular_acceleration(time)
        errors.append(sample.acceleration - exact)
        estimated = linkage.solve_sample(sample.angle, sample.speed, sample.acceleration)
        true = linkage.solve_sample(sample.angle, sample.speed, exact)
        effect.append(abs(estimated[16] - true[16]))
    peak = 2 * math.pi * 10 / 2 * math.pi / 2
    # lag of half a window on a half-cosine: well under 2 % of the peak epsilon
    assert np.max(np.abs(errors)) < 0.02 * peak
    # on the upper tray's horizontal acceleration (28 m/s^2 at 10 Hz): under 1 cm/s^2
    assert max(effect) < 1e-2


def test_a_gap_restarts_the_fit():
    stream = CrankStream(max_gap=0.1)
    _feed(stream, [0.0, 0.001, 0.002], [0.0, 1.0, 2.0])
    after_gap = stream.accept(5.0, 0.0, 100.0)
    assert after_gap.acceleration == 0.0


@pytest.mark.parametrize('sample, reason', [((0.003, math.nan, 1.0), NON_FINITE),
                                            ((0.003, 0.0, math.inf), NON_FINITE),
                                            ((math.nan, 0.0, 1.0), NON_FINITE),
                                            ((0.001, 0.0, 1.0), NOT_NEWER),
                                            ((0.0005, 0.0, 1.0), NOT_NEWER)])
def test_bad_samples_are_dropped_and_leave_the_stream_as_it_was(sample, reason):
    stream = CrankStream()
    _feed(stream, [0.0, 0.001], [1.0, 1.0])
    assert stream.accept(*sample) == reason
    assert stream.accept(0.002, 0.0, 1.0).acceleration == 0.0
    assert stream.last_stamp == 0.002


def test_a_large_step_back_is_a_clock_restart():
    stream = CrankStream(reset_after=1.0)
    _feed(stream, [100.0, 100.001], [5.0, 6.0])
    restarted = stream.accept(3.0, 0.0, 1.0)
    assert restarted.stamp == 3.0 and restarted.acceleration == 0.0 and stream.resets == 1
    # and one sample stamped far in the future does not block the stream for good
    stream.accept(1e9, 0.0, 1.0)
    assert stream.accept(3.001, 0.0, 1.0).stamp == 3.001


def test_implausible_speeds_and_angles_are_dropped_and_leave_the_fit_alone():
    stream = CrankStream(max_speed=2 * math.pi * 100)
    for index in range(10):
        stream.accept(index * 1e-3, index * 0.0628, 62.8)
    assert stream.accept(0.0105, 0.66, 1e300) == SPEED_OUT_OF_RANGE
    assert stream.accept(0.0106, 1e300, 62.8) == ANGLE_OUT_OF_RANGE
    # the next good sample sees only the good ones: epsilon stays exactly 0
    assert stream.accept(0.011, 0.69, 62.8).acceleration == 0.0


def test_a_nanosecond_stream_gives_the_same_epsilon_wherever_its_samples_start():
    # a live node's first sample and a bag's first one differ; epsilon must not
    from shaker_twin.model.crank_stream import CrankStream
    stamps = [1_765_000_000_000_000_000 + 1_000_000 * index + (index * 7919) % 50_000
              for index in range(200)]
    speeds = [62.8 + 0.01 * index + 0.001 * (index % 3) for index in range(200)]
    late = CrankStream(0.02, 0.1, nanoseconds=True)
    early = CrankStream(0.02, 0.1, nanoseconds=True)
    for stamp, speed in zip(stamps[:60], speeds[:60]):
        early.accept(stamp, 0.0, speed)
    for stamp, speed in zip(stamps[60:], speeds[60:]):
        a, b = early.accept(stamp, 0.0, speed), late.accept(stamp, 0.0, speed)
        if stamp - stamps[60] > 25_000_000:    # both windows full
            assert a.acceleration == b.acceleration
