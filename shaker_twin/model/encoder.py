# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a crank encoder reports: the inverse of the kinematics node's encoder parameters.

The node reads ``phi = direction * position + angle_offset``
(:class:`~shaker_twin.model.crank_stream.CrankStream`); an encoder mounted with that direction
and zero reports ``position = (phi - angle_offset) / direction``, truncated to whole counts as an
incremental encoder counts, and wrapped to [0, 2 pi) as a single-turn reading is. A count is
reported at its centre (rounded, not truncated): a truncating encoder reads half a count late
on average, which a calibration would rightly take as part of its offset, and a simulated rig
whose true offset is to be recovered must not carry that half count. The rig
simulators (``rig_sim``, the ``rig`` node) and the encoder accuracy measurement make their
readings here, so that all three are the same encoder.
"""

import math

import numpy as np


def encoder_positions(crank_angle, counts: int, direction: int = 1,
                      angle_offset: float = 0.0) -> np.ndarray:
    """Return the encoder's positions [rad] for the paper's crank angles ``crank_angle``.

    Whole counts (the nearest), wrapped to [0, 2 pi).

    ``counts`` per turn (0: not quantised); direction 1 or -1.
    """
    position = (np.asarray(crank_angle, dtype=np.float64) - angle_offset) * direction
    if counts:
        step = 2.0 * math.pi / counts
        position = np.round(position / step) * step
    return np.mod(position, 2.0 * math.pi)
