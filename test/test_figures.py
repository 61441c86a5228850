# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The cycle figures, and the model against every number the paper reports."""

import math

import numpy as np
import pytest

from shaker_twin.model.mechanism.figures import cycle_figures, STANDARD_GRAVITY, tray_figures
from shaker_twin.model.mechanism.geometry import Geometry
from shaker_twin.model.mechanism.kinematics import Linkage, PointMotion
from shaker_twin.model.mechanism.paper import compare_with_paper, PAPER_FIGURES


def _figures(branch='lower', frequency=10.0):
    return cycle_figures(Linkage(Geometry.from_parameters({'geometry.branch': branch})),
                         frequency)


def test_every_paper_figure_is_reproduced_by_the_default_branch():
    rows = compare_with_paper(_figures())
    # 12 figures per tray, and the upper tray's two g-levels.
    assert len(rows) == 12 * len(PAPER_FIGURES) + 2
    outside = [f'{r.tray} {r.quantity}: model {r.model:.4g} {r.unit}, paper {r.paper} '
               f'(accepted {r.accepted_low:.4g}..{r.accepted_high:.4g})'
               for r in rows if not r.within]
    assert not outside, '\n'.join(outside)


def test_the_other_branch_gives_clearly_different_numbers():
    rows = compare_with_paper(_figures('upper'))
    within = [r for r in rows if r.within]
    assert len(within) < len(rows) / 4
    lower, upper = _figures('lower'), _figures('upper')
    # the other branch mirrors the rocker: B sits about 110 mm higher, Q far below K.
    assert upper['lower'].mean_position[1] - lower['lower'].mean_position[1] > 0.1
    assert upper['upper'].mean_position[1] < upper['intermediate'].mean_position[1]


def test_amplitude_implied_band_is_what_rescues_the_papers_inconsistent_readings():
    rows = {(r.tray, r.quantity, r.unit): r for r in compare_with_paper(_figures())}
    # The paper's v_Kz 0.07 m/s contradicts its 1.0 mm amplitude at 62.8 rad/s (0.063 m/s).
    row = rows[('intermediate', 'velocity z', 'm/s')]
    assert row.deviation < -0.05 and row.within
    assert row.model == pytest.approx(1.0e-3 * 2 * math.pi * 10, rel=0.02)


def test_upper_tray_g_levels_are_the_abstracts():
    upper = _figures()['upper']
    assert upper.acceleration_amplitude[0] / STANDARD_GRAVITY == pytest.approx(3.0, rel=0.05)
    assert upper.acceleration_amplitude[1] / STANDARD_GRAVITY == pytest.approx(1.3, rel=0.05)
    # vertical acceleration is asymmetric: the hinge runs on an arc (second harmonic)
    assert upper.acceleration_max[1] > 1.1 * -upper.acceleration_min[1]
    assert upper.peak_acceleration[1] == upper.acceleration_max[1]
    assert upper.throw_number == pytest.approx(-upper.acceleration_min[1] / STANDARD_GRAVITY)


def test_trays_move_in_phase_on_inclined_lines():
    for figures in _figures().values():
        assert abs(figures.phase_z_minus_x) < 1.0
        assert figures.path_slope == pytest.approx(
            math.degrees(math.atan2(figures.stroke[1], figures.stroke[0])), abs=0.2)


def _sinusoid(amplitude, direction, frequency, count=720):
    crank_angle = np.linspace(0.0, 2 * math.pi, count, endpoint=False)
    omega = 2 * math.pi * frequency
    unit = np.array([math.cos(direction), math.sin(direction)])
    s = amplitude * np.sin(crank_angle)
    return crank_angle, PointMotion(
        np.outer(s, unit), np.outer(amplitude * omega * np.cos(crank_angle), unit),
        np.outer(-omega ** 2 * s, unit))


@pytest.mark.parametrize('deck_angle_deg', [0.0, 5.0, -8.0])
def test_throw_number_follows_its_definition_for_a_sinusoid(deck_angle_deg):
    # VDI 2333: Gamma = A omega^2 sin(beta) / (g cos(alpha)), beta measured from the deck.
    amplitude, direction, frequency = 0.004, math.radians(30.0), 11.0
    deck_angle = math.radians(deck_angle_deg)
    crank_angle, motion = _sinusoid(amplitude, direction, frequency)
    figures = tray_figures(crank_angle, motion, deck_angle)
    beta = direction - deck_angle
    expected = amplitude * (2 * math.pi * frequency) ** 2 * math.sin(beta) / (
        STANDARD_GRAVITY * math.cos(deck_angle))
    assert figures.throw_number == pytest.approx(expected, rel=1e-4)
    assert figures.path_slope == pytest.approx(30.0)
    assert figures.stroke[0] == pytest.approx(2 * amplitude * math.cos(direction), rel=1e-4)


def test_figures_scale_with_frequency_squared():
    slow, fast = _figures(frequency=10.0), _figures(frequency=13.0)
    for tray in slow:
        assert fast[tray].stroke == pytest.approx(slow[tray].stroke, rel=1e-12)
        assert fast[tray].peak_acceleration[0] == pytest.approx(
            slow[tray].peak_acceleration[0] * 1.69, rel=1e-9)


def test_as_dict_carries_derived_figures():
    report = _figures()['upper'].as_dict()
    assert report['peak_acceleration_g'][0] == pytest.approx(2.89, abs=0.01)
    assert set(report) >= {'mean_position', 'stroke', 'amplitude', 'throw_number'}


def test_frequency_must_be_positive():
    with pytest.raises(ValueError, match='frequency_hz must be a positive number'):
        cycle_figures(Linkage(Geometry.paper()), 0.0)
