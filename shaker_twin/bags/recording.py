# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A bag's twin and rig topics as :class:`~shaker_twin.model.rig.validation.RecordingWindow` s.

The one place where the topic names of a recording meet the pure comparison: ``validate`` (and
anything else that reads a recording window by window) asks for windows of streams, not of
topics.
"""

from collections.abc import Iterator

import numpy as np

from shaker_twin import topics
from shaker_twin.bags.reader import Bag
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.rig.validation import AccelerometerSamples, RecordingWindow, Stamped

#: Every topic a recording window is made of, relative to the bag's namespace.
RECORDING_TOPICS = [topics.CRANK] + [topics.tray(tray, kind) for tray in TRAYS
                                     for kind in ('pose', 'accel')] + [
    topics.rig_imu(tray) for tray in TRAYS] + [topics.CRANK_WRENCH, topics.FRAME_WRENCH]


def recording_window(arrays: dict[str, dict[str, np.ndarray]]) -> RecordingWindow:
    """Return the streams of one window of decoded topics (as :meth:`Bag.read_windows` yields)."""
    window = RecordingWindow()
    crank = arrays.get(topics.CRANK)
    if crank is not None:
        # position, velocity, and whether there is one (a position-only encoder has none)
        window.crank = Stamped(crank['stamps'], np.column_stack(
            [crank['position'], crank['velocity'], crank['has_velocity']]))
    for tray in TRAYS:
        pose = arrays.get(topics.tray(tray, 'pose'))
        if pose is not None:
            window.tray_positions[tray] = Stamped(pose['stamps'], pose['position'])
        accel = arrays.get(topics.tray(tray, 'accel'))
        if accel is not None:
            window.tray_accelerations[tray] = Stamped(accel['stamps'], accel['linear'])
        imu = arrays.get(topics.rig_imu(tray))
        if imu is not None:
            window.accelerometers[tray] = AccelerometerSamples(
                imu['stamps'], imu['linear_acceleration'], imu['orientation'],
                imu['orientation_covariance'])
    for topic, name in ((topics.CRANK_WRENCH, 'crank_wrenches'),
                        (topics.FRAME_WRENCH, 'frame_wrenches')):
        wrench = arrays.get(topic)
        if wrench is not None:
            setattr(window, name, Stamped(wrench['stamps'],
                                          np.hstack([wrench['force'], wrench['torque']])))
    return window


def recording_windows(bag: Bag, window_ns: int) -> Iterator[RecordingWindow]:
    """Yield the bag's recording window by window of bag (receive) time, in one pass."""
    for arrays in bag.read_windows(RECORDING_TOPICS, window_ns):
        yield recording_window(arrays)
