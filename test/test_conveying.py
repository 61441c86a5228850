# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Material conveying: the worked case, regime boundaries, trends, and the point-mass model."""

import math
import subprocess
import sys

import numpy as np
import pytest

from shaker_twin.model.material.conveying import (BEYOND_ONE_HOP, DeckMotion, flight_fraction,
                                                  harmonic_conveying, harmonic_motion, ideal_speed,
                                                  motions_conveying, NOT_THROWN, ONE_HOP_LIMIT,
                                                  regime, REST, simulate_particle, SLIDING,
                                                  THROWING)
from shaker_twin.model.material.particle import rolling_contact_step
from shaker_twin.model.mechanism.figures import cycle_figures, STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage

# the worked case: horizontal deck, A = 7.9 mm, f = 10 Hz, beta = 24 deg
AMPLITUDE, FREQUENCY, BETA = 0.0079, 10.0, math.radians(24.0)


def _gamma_of(n):
    angle = 2 * math.pi * n
    return math.sqrt(1 + ((0.5 * angle ** 2 + math.cos(angle) - 1) / (angle - math.sin(angle)))
                     ** 2)


def _frequency_for(gamma, amplitude=AMPLITUDE, beta=BETA):
    return math.sqrt(gamma * STANDARD_GRAVITY / (amplitude * math.sin(beta))) / (2 * math.pi)


def test_the_worked_case():
    point = harmonic_conveying(AMPLITUDE, FREQUENCY, BETA, friction=0.5)
    assert point.machine_index == pytest.approx(3.180, abs=5e-4)
    assert point.throw_number == pytest.approx(1.2935, abs=5e-5)
    assert point.flight_fraction == pytest.approx(0.4534, abs=5e-5)
    assert point.ideal_speed == pytest.approx(0.2264, abs=5e-5)
    assert point.regime == THROWING
    assert 0.0 < point.particle_speed < point.ideal_speed
    # the point mass flies for the ideal one-hop fraction (lift-off does not depend on mu)
    assert point.particle_flight_fraction == pytest.approx(point.flight_fraction, abs=2e-3)


def test_flight_fraction_inverts_the_vdi_relation():
    for n in (0.01, 0.2, 0.4534, 0.7, 0.95, 1.0):
        assert flight_fraction(_gamma_of(n))[0] == pytest.approx(n, abs=1e-9)
    assert flight_fraction([0.5, 1.0])[0] == 0.0 and flight_fraction(1.0)[0] == 0.0
    assert math.isnan(flight_fraction(ONE_HOP_LIMIT + 1e-9)[0])
    assert flight_fraction(ONE_HOP_LIMIT)[0] == pytest.approx(1.0, abs=1e-9)
    assert ONE_HOP_LIMIT == pytest.approx(3.30, abs=5e-3)


def test_regimes_follow_the_throw_number():
    # near lift-off the normal force vanishes and nothing holds the material: rest needs a
    # throw number well below 1 and enough friction
    assert harmonic_conveying(AMPLITUDE, _frequency_for(0.5), BETA, friction=50.0).regime == REST
    assert harmonic_conveying(AMPLITUDE, _frequency_for(0.5), BETA, friction=0.5).regime == \
        SLIDING
    below, above = _frequency_for(0.999), _frequency_for(1.001)
    not_thrown = harmonic_conveying(AMPLITUDE, below, BETA, friction=0.5)
    thrown = harmonic_conveying(AMPLITUDE, above, BETA, friction=0.5)
    assert not_thrown.particle_flight_fraction == 0.0 and not_thrown.ideal_speed == 0.0
    assert thrown.regime == THROWING and thrown.particle_flight_fraction > 0.0
    assert harmonic_conveying(AMPLITUDE, _frequency_for(3.29), BETA).regime == THROWING
    beyond = harmonic_conveying(AMPLITUDE, _frequency_for(3.31), BETA)
    assert beyond.regime == BEYOND_ONE_HOP and beyond.ideal_speed is None
    # flights longer than a period: the point mass is airborne nearly all the time
    assert beyond.particle_flight_fraction > 0.95
    assert regime(0.9) == NOT_THROWN and regime(0.9, True) == SLIDING


def test_speed_rises_with_frequency_through_the_one_hop_regime():
    frequencies = np.linspace(_frequency_for(1.05), _frequency_for(3.25), 12)
    points = motions_conveying([harmonic_motion(AMPLITUDE, BETA)], frequencies, 0.5)[0]
    ideal = [p.ideal_speed for p in points]
    particle = [p.particle_speed for p in points]
    assert np.all(np.diff(ideal) > 0) and np.all(np.diff(particle) > 0)


def test_speed_rises_with_friction_below_the_ideal_then_overtakes_it():
    motion = harmonic_motion(AMPLITUDE, BETA)
    omega_sq = (2 * math.pi * FREQUENCY) ** 2
    frictions = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.7, 1.0, 1e4])
    # one run, a friction per case
    speeds = simulate_particle(
        np.tile(omega_sq * motion.unit_acceleration[:, 0], (len(frictions), 1)),
        np.tile(omega_sq * motion.unit_acceleration[:, 1], (len(frictions), 1)),
        FREQUENCY, 0.0, frictions).speed
    assert speeds[4] == motions_conveying([motion], FREQUENCY, 0.5)[0][0].particle_speed
    ideal = harmonic_conveying(AMPLITUDE, FREQUENCY, BETA).ideal_speed
    assert np.all(np.diff(speeds[:7]) > 0)
    # documented in shaker_twin.model.material.conveying: up to about 0.6 the point mass is
    # slower than
    # ideal adhesion, above it faster, and a very high friction sticks and tends to it
    assert speeds[4] < ideal < speeds[5]
    assert speeds[7] == pytest.approx(ideal, rel=2e-3)


def test_the_point_mass_converges_with_the_step():
    motion = harmonic_motion(AMPLITUDE, BETA)
    omega_sq = (2 * math.pi * FREQUENCY) ** 2
    tangential = omega_sq * motion.unit_acceleration[:, 0]
    normal = omega_sq * motion.unit_acceleration[:, 1]
    coarse = simulate_particle(tangential, normal, FREQUENCY, 0.0, 0.5).speed
    fine = simulate_particle(tangential, normal, FREQUENCY, 0.0, 0.5, steps_per_cycle=5760).speed
    assert coarse[0] == pytest.approx(fine[0], rel=0.01)


def test_an_inclined_deck_uses_the_normal_and_the_slope():
    alpha = 0.1
    point = harmonic_conveying(AMPLITUDE, FREQUENCY, BETA, deck_angle=alpha)
    assert point.throw_number == pytest.approx(point.machine_index * math.sin(BETA)
                                               / math.cos(alpha), rel=1e-12)
    n = flight_fraction(point.throw_number)[0]
    assert point.ideal_speed == pytest.approx(
        STANDARD_GRAVITY * n * n * math.cos(alpha) * (1 / math.tan(BETA) - math.tan(alpha))
        / (2 * FREQUENCY), rel=1e-12)
    assert point.vibration_angle == pytest.approx(24.0)
    # uphill conveying is slower than on the flat
    assert point.particle_speed < harmonic_conveying(AMPLITUDE, FREQUENCY, BETA).particle_speed


def test_backwards_vibration_conveys_towards_minus_x():
    forward = harmonic_conveying(AMPLITUDE, FREQUENCY, BETA)
    backward = harmonic_conveying(AMPLITUDE, FREQUENCY, math.pi - BETA)
    assert backward.ideal_speed == pytest.approx(-forward.ideal_speed, rel=1e-12)
    assert backward.particle_speed == pytest.approx(-forward.particle_speed, rel=1e-9)


def test_the_linkage_trays_use_their_actual_motion():
    linkage = Linkage(Geometry.paper())
    phi = np.linspace(0.0, 2 * math.pi, 3600, endpoint=False)
    unit = linkage.solve(phi, 1.0)
    motions = [DeckMotion(unit.tray(t).position, unit.tray(t).acceleration) for t in TRAYS]
    points = dict(zip(TRAYS, (p[0] for p in motions_conveying(motions, 10.0, 0.5))))
    figures = cycle_figures(linkage, 10.0)
    for tray in TRAYS:
        point = points[tray]
        # the throw number is the monitor's (peak downward normal acceleration), the angle the
        # path's slope, the amplitude half the stroke along it
        assert point.throw_number == pytest.approx(figures[tray].throw_number, rel=1e-12)
        assert point.vibration_angle == pytest.approx(figures[tray].path_slope, abs=1e-9)
        assert point.amplitude == pytest.approx(math.hypot(*figures[tray].amplitude), rel=2e-3)
    # the upper tray's asymmetric vertical motion throws less than a sinusoid of its stroke
    upper = points['upper']
    harmonic = harmonic_conveying(upper.amplitude, 10.0, math.radians(upper.vibration_angle))
    assert upper.regime == THROWING and upper.throw_number < harmonic.throw_number
    assert points['lower'].regime in (REST, SLIDING)


def test_ideal_speed_is_zero_without_throw_and_broadcasts():
    speeds = ideal_speed([0.5, 1.2935], BETA, 0.0, FREQUENCY)
    assert speeds[0] == 0.0 and speeds[1] == pytest.approx(0.2264, abs=5e-5)


def test_a_rolling_contact_step_is_the_least_of_its_dissipation_function():
    # the backward-Euler contact of a sphere (friction and rolling resistance) minimises
    # (v - a)^2/2 + (w - b)^2/5 + alpha|v - w| + beta|w|; its minimum lies on one of the four
    # smooth pieces or on a kink (rolling without slip, or slipping without rotation), so the
    # least value over those closed forms is the minimum to check against
    rng = np.random.default_rng(7)
    for _ in range(3000):
        a, b = rng.normal(size=2)
        alpha = rng.exponential() * rng.integers(0, 2)
        beta = 0.5 * rng.exponential() * rng.integers(0, 2)
        v, w = rolling_contact_step(a, b, alpha, beta)

        def cost(v, w):
            return 0.5 * (v - a) ** 2 + 0.2 * (w - b) ** 2 + alpha * abs(v - w) + beta * abs(w)

        centre = a + 0.4 * b
        rolled = np.sign(centre) * max(abs(centre) - beta, 0.0) / 1.4
        held = np.sign(a) * max(abs(a) - alpha, 0.0)
        candidates = [(rolled, rolled), (held, 0.0)] + [
            (a - alpha * su, b + 2.5 * (alpha * su - beta * sw))
            for su in (-1.0, 1.0) for sw in (-1.0, 1.0)]
        assert cost(v, w) <= min(cost(*c) for c in candidates) + 1e-12


def test_a_sphere_whose_rolling_resistance_outweighs_its_friction_is_the_sliding_point_mass():
    # mu_r >= mu: the rolling resistance always holds the friction's torque, so the sphere never
    # turns: exactly today's sliding point mass, whatever mu_r (1.0 is the default)
    motion = harmonic_motion(0.004, math.radians(30.0))
    omega_sq = (2 * math.pi * FREQUENCY) ** 2
    tangential = omega_sq * motion.unit_acceleration[:, 0]
    normal = omega_sq * motion.unit_acceleration[:, 1]
    sliding = simulate_particle(tangential, normal, FREQUENCY, 0.0, 0.5)
    for mu_r in (0.5, 0.7, 1.0):
        rolled = simulate_particle(tangential, normal, FREQUENCY, 0.0, 0.5, mu_r)
        assert rolled.speed[0] == sliding.speed[0]
    # just below it the sphere rolls: it conveys otherwise
    rolling = simulate_particle(tangential, normal, FREQUENCY, 0.0, 0.5, 0.1)
    assert abs(rolling.speed[0] - sliding.speed[0]) > 0.01 * abs(sliding.speed[0])


def test_a_sphere_rolling_without_slip_accelerates_at_five_sevenths_of_the_push():
    # a free sphere on a deck that accelerates steadily along itself, gently enough that
    # friction holds the contact point: it rolls, and its centre lags the deck at 5/7 of
    # the push (I = 2/5 m r^2), not all of it as a sliding point mass would
    accel, steps = 0.5, 1440
    tangential = np.full((1, steps), accel)
    normal = np.zeros((1, steps))
    run = simulate_particle(tangential, normal, 1.0, 0.0, 0.5, 0.0, settle_cycles=0,
                            measured_cycles=1, max_cycles=1)
    # over one "cycle" of 1 s from rest the mean slip is -(5/7) a t / 2
    assert run.speed[0] == pytest.approx(-5.0 / 7.0 * accel / 2.0, rel=1e-3)
    blocked = simulate_particle(tangential, normal, 1.0, 0.0, 0.5, 1.0, settle_cycles=0,
                                measured_cycles=1, max_cycles=1)
    assert blocked.speed[0] == 0.0   # mu g = 4.9 m/s^2 holds a 0.5 m/s^2 push


def test_restitution_zero_is_the_plastic_landing_and_more_bounces():
    motion = harmonic_motion(0.004, math.radians(30.0))
    omega_sq = (2 * math.pi * 12.0) ** 2
    tangential = omega_sq * motion.unit_acceleration[:, 0]
    normal = omega_sq * motion.unit_acceleration[:, 1]
    plastic = simulate_particle(tangential, normal, 12.0, 0.0, 0.5)
    assert simulate_particle(tangential, normal, 12.0, 0.0, 0.5, 1.0, 0.0).speed[0] \
        == plastic.speed[0]
    assert plastic.landings[0] == pytest.approx(12.0)      # one hop a cycle
    bouncy = simulate_particle(tangential, normal, 12.0, 0.0, 0.5, 1.0, 0.6)
    assert bouncy.airborne[0] > plastic.airborne[0] + 0.05  # it spends longer in the air
    assert bouncy.landings[0] >= plastic.landings[0]


def test_a_bed_rides_on_its_rolling_bottom_layer_unless_the_deck_throws_it():
    # the bed above a bottom layer of spheres that roll: carried as a sliding bed where the
    # rolling resistance holds it (2 mu_r >= mu), not at all on free spheres, and always as a
    # sliding bed where the deck throws it (it leaves the rollers at every hop)
    from shaker_twin.model.material.conveying import bed_carried_share
    from shaker_twin.model.material.flow import deck_conveying
    from shaker_twin.model.material.prediction import tray_motions
    assert bed_carried_share(0.5, 0.0) == 0.0
    assert bed_carried_share(0.5, 0.25) == 1.0 == bed_carried_share(0.5, 3.0)
    shares = bed_carried_share(0.5, np.linspace(0.0, 0.25, 11))
    assert np.all(np.diff(shares) > 0.0)
    motions = tray_motions(Linkage(Geometry.paper()), {})
    frequencies = [8.0, 10.0, 12.0]
    sliding = deck_conveying(motions, frequencies, 0.5, bed=True)
    # the default, rotation blocked, and a bed whose rolling resistance holds it: the sliding bed
    for rolling_friction in (1.0, 0.25):
        held = deck_conveying(motions, frequencies, 0.5, rolling_friction=rolling_friction,
                              restitution=0.4, bed=True)
        for tray in TRAYS:
            np.testing.assert_array_equal(held[tray].speed, sliding[tray].speed)
    free = deck_conveying(motions, frequencies, 0.5, rolling_friction=0.0, bed=True)
    for tray in ('lower', 'intermediate'):          # never thrown at these frequencies
        np.testing.assert_array_equal(free[tray].speed, 0.0)
    figures = motions_conveying([motions['upper']], frequencies, 0.5)[0]
    thrown = np.array([point.throw_number > 1.0 for point in figures])
    assert thrown.tolist() == [False, True, True]
    np.testing.assert_array_equal(free['upper'].speed[thrown], sliding['upper'].speed[thrown])
    assert free['upper'].speed[0] == 0.0


def test_the_monitor_and_the_recorder_do_not_load_the_compiled_point_mass():
    # numba and its LLVM take some 40 MiB of resident memory; the monitor (the throw number)
    # and the recorder (the machine's frames) use none of what it compiles
    script = ('import sys, shaker_twin.nodes.monitor, shaker_twin.cli.record, '
              'shaker_twin.nodes.kinematics; print(sorted({"numba", "llvmlite", "scipy"} '
              '& set(sys.modules)))')
    completed = subprocess.run([sys.executable, '-c', script], capture_output=True, text=True,
                               timeout=120, check=True)
    assert completed.stdout.strip() == '[]'
