# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The crank stream: dropped samples, and how well it estimates the angular acceleration."""

from fractions import Fraction
import math

import numpy as np
import pytest

from shaker_twin.model.mechanism.crank_stream import (ANGLE_OUT_OF_RANGE, CRANK_STREAM_PARAMETERS,
                                                      CrankStream, ENCODER_BACKWARDS, ENCODER_JUMP,
                                                      ESTIMATING, NON_FINITE, NOT_NEWER,
                                                      SlopeFit, SPEED_OUT_OF_RANGE)
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.mechanism.speed_law import DriveProfile
from shaker_twin.model.rig.simulation import encoder_positions


def _feed(stream, times, speeds):
    return [stream.accept(t, 0.0, w) for t, w in zip(times, speeds)]


def test_constant_speed_gives_exactly_zero():
    samples = _feed(CrankStream(), np.arange(0, 1, 1e-3), np.full(1000, 62.8))
    assert all(sample.acceleration == 0.0 for sample in samples)


def test_linear_speed_gives_its_slope_exactly():
    times = 1.7e3 + np.arange(0, 1, 1e-3)   # an hour into a run: relative times keep precision
    samples = _feed(CrankStream(), times, 10.0 + 7.5 * (times - times[0]))
    assert [s.acceleration for s in samples[1:]] == pytest.approx([7.5] * 999, rel=1e-7)


def _exact_slope(times, speeds):
    # the least-squares slope in rationals, rounded once: what SlopeFit promises
    count = len(times)
    t = [Fraction(time, 1_000_000_000) for time in times]
    w = [Fraction(speed) for speed in speeds]
    spread = count * sum(x * x for x in t) - sum(t) ** 2
    return float((count * sum(x * y for x, y in zip(t, w)) - sum(t) * sum(w)) / spread)


def _check_fit_against_exact(speed_at, gap_at, count):
    # feed a 16-sample, 20 ms window sample by sample; its slope must be the exact one each time
    fit = SlopeFit(max_samples=16)
    times, speeds = [], []
    stamp = 1_765_000_000_000_000_000
    for index in range(count):
        stamp += gap_at(index)
        speed = speed_at(index)
        fit.add(stamp, speed)
        fit.trim(stamp - 20_000_000)
        times.append(stamp)
        speeds.append(speed)
        kept = [i for i, t in enumerate(times) if t >= stamp - 20_000_000][-16:]
        assert len(fit) == len(kept)
        expected = (_exact_slope([times[i] for i in kept], [speeds[i] for i in kept])
                    if len(kept) >= 2 else 0.0)
        assert fit.slope() == expected, index


def test_the_speed_fit_is_the_exact_least_squares_slope_rounded_once():
    rng = np.random.default_rng(3)
    # mostly speeds near 62.8, now and then a much finer one (more bits to keep) or zero
    _check_fit_against_exact(
        lambda index: float(62.8 + rng.normal(0.0, 0.5)) if index % 37
        else float(rng.normal(0, 1e-9)),
        lambda index: int(rng.integers(1, 3_000_000)), 300)


def test_the_speed_fit_is_exact_across_runs_of_one_speed_and_changes():
    # a drive held at its speed keeps no sums, one that changes keeps them: the slope is the
    # exact one in both, and across every switch between them (window full, trimmed, emptied)
    rng = np.random.default_rng(5)
    held = [62.8]

    def speed_at(index):
        if rng.random() < 0.04:
            held[0] = float(62.8 + rng.normal(0.0, 0.5)) if index % 3 \
                else float(rng.normal(0, 1e-9))
        return held[0]
    _check_fit_against_exact(
        speed_at, lambda index: 150_000_000 if index % 211 == 0
        else int(rng.integers(500_000, 1_500_000)), 600)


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
    from shaker_twin.model.mechanism.crank_stream import CrankStream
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


# --- a position-only encoder ---------------------------------------------------------------

def _positions(stream, times, positions):
    return [stream.accept(t, p, None) for t, p in zip(times, positions)]


@pytest.mark.parametrize('wrap', [lambda a: np.mod(a, 2 * math.pi),
                                  lambda a: np.remainder(a + math.pi, 2 * math.pi) - math.pi])
def test_wrapped_positions_give_the_speed_and_acceleration_exactly(wrap):
    # a constant acceleration from 5 rad/s: the parabola is exact; both wrap conventions
    times = 3.6e3 + np.arange(0, 0.5, 1e-3)          # an hour in: relative times keep precision
    t = times - times[0]
    samples = _positions(CrankStream(), times, wrap(1.0 + 5.0 * t + 0.5 * 40.0 * t ** 2))
    assert samples[:2] == [ESTIMATING, ESTIMATING]
    assert [s.speed for s in samples[2:]] == pytest.approx(list(5.0 + 40.0 * t[2:]), abs=1e-6)
    assert [s.acceleration for s in samples[2:]] == pytest.approx([40.0] * (len(t) - 2),
                                                                  abs=1e-4)


@pytest.mark.parametrize('direction, offset', [(1, 0.3), (-1, 0.0), (-1, -2.5)])
def test_direction_and_offset_give_the_papers_angle(direction, offset):
    times = np.arange(0, 0.3, 1e-3)
    phi = 62.8 * times + 0.1
    readings = encoder_positions(phi, 0, direction, offset)
    stream = CrankStream(direction=direction, angle_offset=offset)
    samples = [s for s in _positions(stream, times, readings) if not isinstance(s, str)]
    assert len(samples) == len(times) - 2
    for sample, expected in zip(samples, phi[2:]):
        assert math.remainder(sample.angle - expected, 2 * math.pi) == pytest.approx(0, abs=1e-9)
        assert sample.speed == pytest.approx(62.8, rel=1e-9)
    # with a velocity, the direction applies to it too
    assert CrankStream(direction=-1).accept(0.0, 1.0, -62.8).speed == 62.8


def test_an_encoder_jump_is_dropped_and_restarts_the_fit():
    stream = CrankStream(max_speed=2 * math.pi * 100)
    _positions(stream, np.arange(10) * 1e-3, np.arange(10) * 0.0628)
    # 1 rad in 1 ms is 159 turns a second: a jump (a re-zeroed encoder)
    assert stream.accept(0.010, 1.5652, None) == ENCODER_JUMP
    # the fit starts again from the jumped reading: one more to estimate, then on
    assert stream.accept(0.011, 1.6280, None) == ESTIMATING
    sample = stream.accept(0.012, 1.6908, None)
    assert sample.speed == pytest.approx(62.8, rel=1e-6)


def test_running_backwards_is_dropped_but_dither_at_a_standstill_is_not():
    stream = CrankStream()
    step = 2 * math.pi / 4096
    dither = [0.0, step, 0.0, step, 0.0, step, 0.0]           # one count back and forth
    assert not any(s in (ENCODER_BACKWARDS, ENCODER_JUMP)
                   for s in _positions(stream, np.arange(7) * 1e-3, dither))
    assert stream.accept(0.008, -0.05, None) == ENCODER_BACKWARDS
    # and with direction -1, counting down is forwards
    reverse = CrankStream(direction=-1)
    results = _positions(reverse, np.arange(5) * 1e-3, -0.0628 * np.arange(5))
    assert results[-1].speed == pytest.approx(62.8, rel=1e-9)


def test_a_switch_between_velocities_and_positions_restarts_the_fit():
    stream = CrankStream()
    for index in range(5):
        stream.accept(index * 1e-3, index * 0.0628, 62.8)
    assert stream.accept(0.005, 0.314, None) == ESTIMATING
    assert stream.accept(0.006, 0.3768, None) == ESTIMATING
    assert stream.accept(0.007, 0.4396, None).speed == pytest.approx(62.8, rel=1e-9)
    assert stream.accept(0.008, 0.5024, 62.8).acceleration == 0.0


def test_direction_must_be_one_or_minus_one():
    with pytest.raises(ValueError, match='crank.direction must be 1 or -1'):
        CrankStream(direction=0)
    problem = [s for s in CRANK_STREAM_PARAMETERS if s.name == 'crank.direction'][0].check(0)
    assert problem == 'crank.direction must be 1 or -1, got 0'


def test_quantised_jittered_encoder_within_the_readmes_tolerance():
    # README, "Running beside a rig": 4096 counts read at 1 kHz with 20 us of stamp jitter
    # give the upper tray's acceleration within 0.2 m/s^2 (0.13 to 0.20 over ten seeds)
    from benchmarks.encoder_accuracy import tray_error
    for seed in range(3):
        worst, rms = tray_error(Linkage(Geometry.paper()), 4096, 1000.0, 20e-6, 2.0, seed)
        assert worst < 0.2 and rms < 0.06, (seed, worst, rms)


def test_samples_lost_over_more_than_half_a_turn_unwrap_forwards():
    # 10 Hz, position only, wrapped; 70 ms lost (0.7 of a turn, inside crank_max_gap_s 0.1):
    # the shortest way round would be 0.3 of a turn backwards
    speed = 2 * math.pi * 10.0
    times = np.concatenate([np.arange(0, 0.05, 1e-3), np.arange(0.12, 0.2, 1e-3)])
    samples = _positions(CrankStream(), times, np.mod(speed * times, 2 * math.pi))
    assert ENCODER_BACKWARDS not in samples
    # the fit window (crank_position_window_s, 50 ms) starts again: two to estimate, then on
    resumed = [s for s, t in zip(samples, times) if t >= 0.12]
    assert resumed[:2] == [ESTIMATING, ESTIMATING]
    expected = [speed] * (len(resumed) - 2)
    assert [s.speed for s in resumed[2:]] == pytest.approx(expected, rel=1e-9)
    # (after such a gap a reading is taken at the turns nearest the speed so far: one run
    # backwards then cannot be told from one run on; without a gap it is refused as ever,
    # test_running_backwards_is_dropped_but_dither_at_a_standstill_is_not)
