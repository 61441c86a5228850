# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The exact kinematics: loop closure, analytic derivatives against finite differences."""

import math

from hypothesis import given, settings
from hypothesis import strategies as st
import numpy as np
import pytest

from shaker_twin.model.errors import CrankInputError
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import HINGES, Linkage, TRAY_HINGES, TRAYS
from strategies import feasible_geometries  # noqa: I100, I201 - test/ helper beside this file

CLOSURE_TOLERANCE_M = 1e-12
DERIVATIVE_TOLERANCE = 1e-7

# Eighth-order central differences for the first and second derivative.
FIRST = np.array([1 / 280, -4 / 105, 1 / 5, -4 / 5, 0.0, 4 / 5, -1 / 5, 4 / 105, -1 / 280])
SECOND = np.array([-1 / 560, 8 / 315, -1 / 5, 8 / 5, -205 / 72, 8 / 5, -1 / 5, 8 / 315,
                   -1 / 560])
OFFSETS = np.arange(-4, 5)


def _distance(p, q):
    return np.hypot(p[:, 0] - q[0], p[:, 1] - q[1]) if np.ndim(q) == 1 else \
        np.hypot(*(p - q).T)


@settings(max_examples=300, deadline=None)
@given(geometry=feasible_geometries(), seed=st.integers(0, 2 ** 32 - 1))
def test_loop_closure_holds_over_random_angles(geometry, seed):
    crank_angle = np.random.default_rng(seed).uniform(-20.0, 20.0, 256)
    motion = Linkage(geometry).solve(crank_angle, 60.0)
    a, b, c, k, q = (motion.hinge(name).position for name in HINGES)
    g = geometry
    f, b1, pivot_l = np.array([g.x_f, g.y_f]), np.array([g.x_b1, g.y_b1]), np.array([g.x_l, g.y_l])
    assert np.max(np.abs(_distance(a, np.zeros(2)) - g.l_oa)) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs(_distance(b, a) - g.l_ab)) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs(_distance(b, b1) - g.l_bb1)) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs(_distance(c, f) - g.l_cf)) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs(_distance(k, f) - g.l_kf)) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs(_distance(q, pivot_l) - g.l_lq)) < CLOSURE_TOLERANCE_M
    # C, F, K on one rocker with F between; LQ parallel to FK (eqs. 6-7).
    assert np.max(np.abs((k - f) + (g.l_kf / g.l_cf) * (c - f))) < CLOSURE_TOLERANCE_M
    assert np.max(np.abs((q - pivot_l) / g.l_lq - (k - f) / g.l_kf)) < CLOSURE_TOLERANCE_M
    # The branch: B clockwise (lower) or counter-clockwise (upper) of the line from A to B1.
    cross = (b1[0] - a[:, 0]) * (b[:, 1] - a[:, 1]) - (b1[1] - a[:, 1]) * (b[:, 0] - a[:, 0])
    assert np.all(np.sign(cross) == g.branch_sign)


def _crank_law(times, omega0, epsilon0, wobble, wobble_rate):
    """Return phi, omega, epsilon of a crank speeding up with a superposed speed wobble."""
    phi = 0.3 + omega0 * times + 0.5 * epsilon0 * times ** 2 + wobble * np.sin(wobble_rate * times)
    omega = omega0 + epsilon0 * times + wobble * wobble_rate * np.cos(wobble_rate * times)
    epsilon = epsilon0 - wobble * wobble_rate ** 2 * np.sin(wobble_rate * times)
    return phi, omega, epsilon


def _relative_error(analytic, numeric):
    return np.max(np.abs(analytic - numeric)) / np.max(np.abs(numeric))


def _stencil_solve(linkage, times, crank_law):
    """Solve at every time and return (exact motion, motion on the stencil around each, step)."""
    crank = crank_law(times)
    # about 0.02 rad of crank per step at the fastest: the eighth-order truncation stays far
    # below the tolerance, and so does the round-off of the positions divided by the step
    step = 0.02 / np.max(np.abs(crank[1]))
    stencil_times = times[:, None] + OFFSETS[None, :] * step
    shifted = linkage.solve(*(x.ravel() for x in crank_law(stencil_times)))
    return linkage.solve(*crank), shifted, step


def _on_stencil(array, count):
    return array.reshape(count, len(OFFSETS), 2)


@pytest.mark.parametrize('varying_speed', [False, True], ids=['constant', 'accelerating'])
@settings(max_examples=60, deadline=None)
@given(geometry=feasible_geometries(), omega0=st.floats(10.0, 150.0))
def test_analytic_derivatives_match_finite_differences(varying_speed, geometry, omega0):
    # velocity = d(position)/dt and acceleration = d(velocity)/dt, each against an
    # eighth-order central difference; one power of 1/step keeps the reference's round-off
    # small even where the motion is 1/1000 of the hinges' distance from the origin
    epsilon0, wobble = (0.3 * omega0 ** 2, 0.2) if varying_speed else (0.0, 0.0)
    times = np.linspace(0.0, 4.0 * math.pi / omega0, 64)
    exact, shifted, step = _stencil_solve(
        Linkage(geometry), times,
        lambda t: _crank_law(t, omega0, epsilon0, wobble, 0.7 * omega0))
    if varying_speed:
        assert np.ptp(exact.crank_acceleration) > 0.1 * omega0 ** 2
    for name in HINGES:
        moved = shifted.hinge(name)
        velocity = np.einsum('k,nki->ni', FIRST, _on_stencil(moved.position, len(times))) / step
        acceleration = np.einsum('k,nki->ni', FIRST,
                                 _on_stencil(moved.velocity, len(times))) / step
        hinge = exact.hinge(name)
        assert _relative_error(hinge.velocity, velocity) < DERIVATIVE_TOLERANCE, name
        assert _relative_error(hinge.acceleration, acceleration) < DERIVATIVE_TOLERANCE, name


@pytest.mark.parametrize('epsilon0, wobble', [(0.0, 0.0), (400.0, 0.3)],
                         ids=['constant', 'accelerating'])
def test_accelerations_are_second_derivatives_of_positions(epsilon0, wobble):
    times = np.linspace(0.0, 0.2, 200)
    exact, shifted, step = _stencil_solve(
        Linkage(Geometry.paper()), times,
        lambda t: _crank_law(t, 62.8, epsilon0, wobble, 40.0))
    for name in HINGES:
        positions = _on_stencil(shifted.hinge(name).position, len(times))
        acceleration = np.einsum('k,nki->ni', SECOND, positions) / step ** 2
        assert _relative_error(exact.hinge(name).acceleration, acceleration) \
            < DERIVATIVE_TOLERANCE, name


def test_trays_are_their_hinges_and_shapes_are_documented():
    motion = Linkage(Geometry.paper()).solve(np.linspace(0, 1, 10), 62.8)
    assert len(motion) == 10
    for tray in TRAYS:
        hinge = motion.hinge(TRAY_HINGES[tray])
        assert motion.tray(tray) is hinge
        for array in (hinge.position, hinge.velocity, hinge.acceleration):
            assert array.shape == (10, 2)
    with pytest.raises(KeyError, match='unknown tray'):
        motion.tray('middle')


def test_scalars_and_blocks_give_the_same_answer():
    linkage = Linkage(Geometry.paper())
    crank_angle = np.linspace(0.0, 40.0, 10_001)  # longer than one internal block
    whole = linkage.solve(crank_angle, 62.8, 5.0)
    single = linkage.solve(crank_angle[7777], 62.8, 5.0)
    assert len(single) == 1
    np.testing.assert_array_equal(single.hinge_q.acceleration[0], whole.hinge_q.acceleration[7777])


@pytest.mark.parametrize('arguments, says', [
    ((np.array([0.0, np.nan]), 62.8), 'crank_angle is not finite at sample 1'),
    ((0.0, np.inf), 'crank_speed is not finite at sample 0'),
    ((np.zeros(3), np.zeros(4)), 'crank samples of different lengths'),
    ((np.zeros((2, 2)), 1.0), 'crank_angle must be a scalar or a 1-D array'),
])
def test_bad_crank_samples_are_refused(arguments, says):
    with pytest.raises(CrankInputError, match=says):
        Linkage(Geometry.paper()).solve(*arguments)


@settings(max_examples=100, deadline=None)
@given(geometry=feasible_geometries(), seed=st.integers(0, 2 ** 32 - 1))
def test_scalar_path_equals_the_vectorised_one(geometry, seed):
    rng = np.random.default_rng(seed)
    phi, omega, epsilon = rng.uniform(-50, 50, 16), rng.uniform(-200, 200, 16), \
        rng.normal(0, 1000, 16)
    linkage = Linkage(geometry)
    motion = linkage.solve(phi, omega, epsilon)
    for index in range(16):
        expected = [value for hinge in (motion.hinge_b, motion.hinge_k, motion.hinge_q)
                    for array in (hinge.position, hinge.velocity, hinge.acceleration)
                    for value in array[index]]
        np.testing.assert_allclose(linkage.solve_sample(phi[index], omega[index], epsilon[index]),
                                   expected, rtol=1e-12, atol=1e-14)
