# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The monitor's rig watching, without a graph: a batch of accelerometer messages judged."""

import numpy as np

from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import bands_from_parameters
from shaker_twin.model.monitoring.rig_watch import (NON_FINITE, NOT_NEWER, RigWatch, WRONG_FRAME,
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
