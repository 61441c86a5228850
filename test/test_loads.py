# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Drive dynamics: energy balance, the virtual-power form, frame loads and balancing."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from shaker_twin.model.drive.loads import (drive_cycle, DriveModel, DynamicsError,
                                           EXAMPLE_TRAY_MASSES, MassModel)
from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.mechanism.speed_law import DriveProfile

LINKAGE = Linkage(Geometry.paper())
WITH_LINKS = MassModel(connecting_rod_mass=1.3, rocker_mass=0.9, upper_guide_mass=1.7,
                       crank_inertia=0.02)
# eighth-order central difference weights
FD8 = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])


def _derivative(function, x, step):
    return sum(w * function(x + (k - 4) * step) for k, w in enumerate(FD8)) / step


def _profile():
    profile = DriveProfile()
    profile.ramp_to(0.0, 12.0, 1.5)
    return profile


def test_torque_times_speed_is_the_rate_of_change_of_energy():
    # through a run-up (omega and epsilon both changing), links and crank inertia included
    model = DriveModel(LINKAGE, WITH_LINKS)
    profile = _profile()

    def energy(time):
        time = np.atleast_1d(time)
        loads = model.loads(np.array([profile.angle(t) for t in time]),
                            np.array([profile.speed(t) for t in time]),
                            np.array([profile.angular_acceleration(t) for t in time]))
        return loads.kinetic_energy + loads.potential_energy

    times = np.linspace(0.05, 1.45, 57)
    loads = model.loads([profile.angle(t) for t in times], [profile.speed(t) for t in times],
                        [profile.angular_acceleration(t) for t in times])
    rate = _derivative(energy, times, 1e-4)
    scale = np.max(np.abs(loads.drive_power))
    assert np.max(np.abs(rate - loads.drive_power)) < 1e-7 * scale


def test_generalised_inertia_derivative_matches_its_own_half_derivative():
    # H = J'/2 is what makes T omega = dE/dt exact; check it to round-off of the difference
    model = DriveModel(LINKAGE, WITH_LINKS)
    phi = np.linspace(0.0, 2 * math.pi, 41)
    _, coefficients = model._unit_coefficients(phi)
    inertia, half_derivative = model._terms(coefficients)[:2]

    def inertia_at(angle):
        return model._terms(model._unit_coefficients(angle)[1])[0]

    assert np.allclose(_derivative(inertia_at, phi, 1e-3) / 2, half_derivative,
                       rtol=0, atol=1e-9 * np.max(np.abs(inertia)))


@settings(max_examples=100, deadline=None)
@given(phi=st.floats(-100, 100), omega=st.floats(-150, 150), epsilon=st.floats(-2000, 2000))
def test_torque_is_the_virtual_power_sum_over_the_trays(phi, omega, epsilon):
    model = DriveModel(LINKAGE, MassModel())
    motion = LINKAGE.solve(phi, omega, epsilon)
    virtual_power = sum(
        model.masses.tray_mass(tray) * (motion.tray(tray).acceleration[0]
                                        @ motion.tray(tray).velocity[0]
                                        + STANDARD_GRAVITY * motion.tray(tray).velocity[0][1])
        for tray in TRAYS)
    loads = model.loads(phi, omega, epsilon)
    assert loads.drive_power[0] == pytest.approx(virtual_power, rel=1e-10, abs=1e-12)
    force = -sum(model.masses.tray_mass(t) * motion.tray(t).acceleration[0] for t in TRAYS)
    assert np.allclose(loads.shaking_force[0], force, rtol=1e-12, atol=1e-12)
    for tray in TRAYS:
        assert np.array_equal(loads.tray_inertial_force[tray][0],
                              -model.masses.tray_mass(tray) * motion.tray(tray).acceleration[0])


def test_static_torque_holds_the_weight():
    model = DriveModel(LINKAGE, WITH_LINKS)
    phi = np.linspace(0.0, 2 * math.pi, 25)

    def potential(angle):
        return model.loads(angle, 0.0).potential_energy

    assert np.allclose(model.loads(phi, 0.0).crank_torque, _derivative(potential, phi, 1e-3),
                       rtol=0, atol=1e-9)


def test_link_energies_match_rigid_body_formulas():
    geometry = LINKAGE.geometry
    phi = np.linspace(0.0, 2 * math.pi, 19)
    omega, epsilon = 55.0, 300.0
    motion = LINKAGE.solve(phi, omega, epsilon)
    a, b, c, q = (motion.hinge(n) for n in 'ABCQ')

    def spin(start, end, lever):  # angular velocity of a link from its ends' velocities
        r = end.position - start.position
        v = end.velocity - start.velocity
        return (r[:, 0] * v[:, 1] - r[:, 1] * v[:, 0]) / lever ** 2

    rod = 0.5 * (a.velocity + b.velocity)
    expected = {
        'connecting_rod_mass': 0.5 * 2.0 * np.sum(rod ** 2, axis=1)
        + 0.5 * 2.0 * geometry.l_ab ** 2 / 12 * spin(a, b, geometry.l_ab) ** 2,
    }
    fixed_f = type(c)(np.array([[geometry.x_f, geometry.y_f]]), np.zeros((1, 2)),
                      np.zeros((1, 2)))
    rocker_spin = spin(fixed_f, c, geometry.l_cf)
    length = geometry.l_cf + geometry.l_kf
    offset = (geometry.l_cf - geometry.l_kf) / 2
    expected['rocker_mass'] = 0.5 * (2.0 * length ** 2 / 12 + 2.0 * offset ** 2) \
        * rocker_spin ** 2
    fixed_l = type(q)(np.array([[geometry.x_l, geometry.y_l]]), np.zeros((1, 2)),
                      np.zeros((1, 2)))
    expected['upper_guide_mass'] = 0.5 * 2.0 * geometry.l_lq ** 2 / 3 \
        * spin(fixed_l, q, geometry.l_lq) ** 2
    for name, kinetic in expected.items():
        masses = MassModel(tray_masses=(0.0, 0.0, 0.0), **{name: 2.0})
        loads = DriveModel(LINKAGE, masses).loads(phi, omega, epsilon)
        assert np.allclose(loads.kinetic_energy, kinetic, rtol=1e-9), name


@settings(max_examples=60, deadline=None)
@given(phi=st.floats(-50, 50), omega=st.floats(-150, 150), epsilon=st.floats(-2000, 2000))
def test_the_live_path_equals_the_vectorised_one(phi, omega, epsilon):
    model = DriveModel(LINKAGE, WITH_LINKS)
    loads = model.loads(phi, omega, epsilon)
    vector = (loads.crank_torque[0], loads.drive_power[0], *loads.shaking_force[0],
              loads.shaking_moment[0])
    assert np.allclose(model.loads_sample(phi, omega, epsilon), vector, rtol=1e-12,
                       atol=1e-12)


def test_the_shaking_moment_is_minus_the_rate_of_angular_momentum():
    model = DriveModel(LINKAGE, MassModel())
    profile = _profile()

    def momentum(time):
        time = np.atleast_1d(time)
        motion = LINKAGE.solve(np.array([profile.angle(t) for t in time]),
                               np.array([profile.speed(t) for t in time]))
        return sum(model.masses.tray_mass(t) * (
            motion.tray(t).position[:, 0] * motion.tray(t).velocity[:, 1]
            - motion.tray(t).position[:, 1] * motion.tray(t).velocity[:, 0]) for t in TRAYS)

    times = np.linspace(0.1, 1.4, 27)
    loads = model.loads([profile.angle(t) for t in times], [profile.speed(t) for t in times],
                        [profile.angular_acceleration(t) for t in times])
    rate = _derivative(momentum, times, 1e-4)
    assert np.allclose(loads.shaking_moment, -rate, rtol=0,
                       atol=1e-7 * np.max(np.abs(rate)))


def test_a_steady_cycle_takes_no_mean_power_and_balancing_cancels_the_frame_force():
    model = DriveModel(LINKAGE, MassModel())
    cycle = drive_cycle(model, 10.0)
    assert abs(cycle.mean_power) < 1e-9 * cycle.peak_power
    kappa = LINKAGE.geometry.l_kf / LINKAGE.geometry.l_cf
    mu = LINKAGE.geometry.l_lq / LINKAGE.geometry.l_cf
    m = EXAMPLE_TRAY_MASSES
    counter = kappa * m['intermediate'] + mu * m['upper']
    # K and Q are affine in B, so the trays alone balance exactly, not just to first order
    assert cycle.counter_phase_mass_ratio == pytest.approx(counter / m['lower'], rel=1e-12)
    assert cycle.balancing_mass == pytest.approx(counter - m['lower'], rel=1e-12)
    assert cycle.residual_first_harmonic_force < 1e-9
    balanced = MassModel(tray_masses=(counter, m['intermediate'], m['upper']))
    balanced_cycle = drive_cycle(DriveModel(LINKAGE, balanced), 10.0)
    assert max(balanced_cycle.peak_shaking_force) < 1e-9
    assert balanced_cycle.counter_phase_mass_ratio == pytest.approx(1.0)


def test_with_links_the_balancing_mass_cancels_the_first_harmonic_best():
    cycle = drive_cycle(DriveModel(LINKAGE, WITH_LINKS), 10.0)
    adjusted = MassModel((WITH_LINKS.tray_masses[0] + cycle.balancing_mass,
                          *WITH_LINKS.tray_masses[1:]), *list(WITH_LINKS.__dict__.values())[1:])
    after = drive_cycle(DriveModel(LINKAGE, adjusted), 10.0)
    assert math.hypot(*after.first_harmonic_force) == pytest.approx(
        cycle.residual_first_harmonic_force, rel=1e-6)
    assert after.balancing_mass == pytest.approx(0.0, abs=1e-9)
    for extra in (-0.5, 0.5):  # it is the least-squares optimum
        moved = MassModel((adjusted.tray_masses[0] + extra, *adjusted.tray_masses[1:]),
                          *list(WITH_LINKS.__dict__.values())[1:])
        worse = drive_cycle(DriveModel(LINKAGE, moved), 10.0)
        assert math.hypot(*worse.first_harmonic_force) > math.hypot(*after.first_harmonic_force)


@pytest.mark.parametrize('parameters, says', [
    ({'trays.upper.mass': -1.0}, 'trays.upper.mass = -1 is below the minimum of 0 kg'),
    ({'links.rocker.mass': 'heavy'}, 'links.rocker.mass must be a number in kg'),
    ({'links.crank.inertia': math.inf}, 'links.crank.inertia = inf is above the maximum'),
])
def test_unusable_masses_name_the_parameter(parameters, says):
    with pytest.raises(DynamicsError, match=says):
        MassModel.from_parameters(parameters)


def test_masses_from_parameters_and_defaults():
    masses = MassModel.from_parameters({'trays.lower.mass': 7, 'links.rocker.mass': 0.5})
    assert masses.tray_masses == (7.0, EXAMPLE_TRAY_MASSES['intermediate'],
                                  EXAMPLE_TRAY_MASSES['upper'])
    assert masses.rocker_mass == 0.5 and masses.connecting_rod_mass == 0.0


def test_an_undefined_ratio_is_none_in_the_report():
    # nothing swings with the lower tray when it has no mass: the ratio is infinite
    cycle = drive_cycle(DriveModel(LINKAGE, MassModel(tray_masses=(0.0, 1.0, 1.0))), 10.0)
    assert cycle.counter_phase_mass_ratio == math.inf
    report = cycle.as_dict()
    assert report['counter_phase_mass_ratio'] is None
    assert report['peak_torque'] == cycle.peak_torque
