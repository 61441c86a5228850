# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Operating-point sweeps: each row equals the single-point functions; the window is honest."""

import math

import numpy as np
import pytest

from shaker_twin.model.drive.loads import drive_cycle, DriveModel, MassModel
from shaker_twin.model.material.conveying import DeckMotion, motions_conveying
from shaker_twin.model.mechanism.figures import cycle_figures
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import Band, DEFAULT_BANDS, ERROR, OK, WARN
from shaker_twin.model.sweep import frequency_grid, operating_point, Sweep, sweep, SweepModel

BANDS = {tray: {quantity: Band(**bounds) for quantity, bounds in quantities.items()}
         for tray, quantities in DEFAULT_BANDS.items()}


@pytest.fixture(scope='module')
def model():
    return SweepModel(DriveModel(Linkage(Geometry.paper()), MassModel()), {}, 0.5, BANDS, {})


@pytest.fixture(scope='module')
def default_sweep(model):
    return sweep(model, frequency_grid(4.0, 20.0, 0.25))


def test_rows_equal_the_single_point_functions(model, default_sweep):
    linkage = model.drive.linkage
    for frequency in (4.0, 9.25, 10.0, 13.5, 20.0):
        row = next(p for p in default_sweep.points if p.frequency_hz == frequency)
        assert row.as_dict() == operating_point(model, frequency).as_dict()
        figures = cycle_figures(linkage, frequency)
        for tray in TRAYS:
            assert (row.trays[tray].peak_horizontal_g, row.trays[tray].peak_vertical_g) == \
                figures[tray].peak_acceleration_g
            assert row.trays[tray].conveying.throw_number == \
                pytest.approx(figures[tray].throw_number, rel=1e-12)
        assert row.drive == drive_cycle(model.drive, frequency)
    unit = linkage.solve(np.linspace(0, 2 * math.pi, 3600, endpoint=False), 1.0)
    alone = motions_conveying([DeckMotion(unit.tray('upper').position,
                                          unit.tray('upper').acceleration)], [10.0], 0.5)[0][0]
    assert alone == next(p for p in default_sweep.points
                         if p.frequency_hz == 10.0).trays['upper'].conveying


def test_the_recommended_window_is_the_widest_run_of_ok(default_sweep):
    low, high = default_sweep.recommended_window()
    levels = {p.frequency_hz: p.level for p in default_sweep.points}
    assert all(level == OK for f, level in levels.items() if low <= f <= high)
    assert levels[low - 0.25] != OK and levels[high + 0.25] != OK
    # the upper tray needs a throw number of 1 (about 9.2 Hz) and stays below 4 g horizontal
    # (about 11.8 Hz): the default bands' reasons in limits.py
    assert (low, high) == (9.25, 11.75)
    assert levels[6.0] == WARN and levels[20.0] == ERROR


def test_rising_frequency_raises_g_levels_torque_and_throw(default_sweep):
    upper = [p.trays['upper'] for p in default_sweep.points]
    assert np.all(np.diff([t.peak_horizontal_g for t in upper]) > 0)
    assert np.all(np.diff([t.conveying.throw_number for t in upper]) > 0)
    assert np.all(np.diff([p.drive.peak_torque for p in default_sweep.points]) > 0)


def test_drive_limits_join_the_verdict(model):
    strict = SweepModel(model.drive, {}, 0.5, BANDS, {'crank_torque': Band(warn_max=0.3)})
    point = operating_point(strict, 10.0)
    assert point.drive_level == WARN and point.level == WARN
    assert 'peak crank torque 0.38 above the warn limit 0.30' in point.drive_message


def test_no_window_when_nothing_is_ok(model):
    assert Sweep([operating_point(model, 4.0)]).recommended_window() is None


@pytest.mark.parametrize('start, stop, step, says', [
    (0.0, 10.0, 1.0, '--from must be above 0 Hz'),
    (10.0, 5.0, 1.0, r'--to \(5 Hz\) is below --from \(10 Hz\)'),
    (4.0, 20.0, 0.0, '--step must be above 0 Hz'),
    (4.0, math.nan, 1.0, '--to must be a number'),
    (1.0, 1e6, 1e-3, 'too many'),
])
def test_bad_ranges_say_what_is_wrong(start, stop, step, says):
    with pytest.raises(ValueError, match=says):
        frequency_grid(start, stop, step)


def test_grid_includes_the_end():
    assert frequency_grid(4.0, 20.0, 0.25).tolist()[-1] == 20.0
    assert len(frequency_grid(4.0, 20.0, 0.25)) == 65
    assert frequency_grid(10.0, 10.0, 1.0).tolist() == [10.0]
