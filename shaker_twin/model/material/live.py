# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Following the trays' motion live: what the ``material`` node needs besides the flow state.

The node hears each tray's accelerations (the twin's, or a rig's measured ones) and needs each
tray's conveying now. The point mass costs a third of a second, far too much per update, so:

- :class:`ConveyingTable` runs it once, at start-up, over a grid of crank frequencies and of
  amplitude scales (a rig's tray moving more or less than the twin's), and interpolates;
- the frequency is the crank's (:func:`crank_frequency`, from a few of its latest samples:
  the twin's trays move as the linkage at that speed), and on a rig each tray's amplitude
  scale is its measured RMS acceleration over the twin's at that frequency
  (:func:`amplitude_scale`, from a short contiguous stretch of the measured accelerations).
  Both need only a few messages an update, not every sample of three 1 kHz streams.
"""

from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.material.conveying import DeckMotion
from shaker_twin.model.material.flow import DeckConveying
from shaker_twin.model.mechanism.geometry import TRAYS

#: The table's grid: crank frequencies [Hz] and amplitude scales.
TABLE_FREQUENCIES = np.arange(0.5, 20.01, 0.5)
TABLE_SCALES = np.array([0.7, 0.85, 1.0, 1.15, 1.3])
#: The least RMS acceleration [m/s^2] that counts as motion (below it the tray is at rest: 5 mg).
AT_REST_MPS2 = 0.05


@dataclass(frozen=True)
class MotionEstimate:
    """A tray's motion now: crank frequency [Hz] and amplitude scale (1: the twin's)."""

    frequency_hz: float
    scale: float


class ConveyingTable:
    """Each tray's conveying over frequency and amplitude scale, interpolated (module doc)."""

    def __init__(self, conveying_of, frequencies=TABLE_FREQUENCIES, scales=TABLE_SCALES):
        """Build the table; ``conveying_of(frequencies, scales)`` is the model's conveying."""
        self.frequencies = np.asarray(frequencies, dtype=np.float64)
        self.scales = np.asarray(scales, dtype=np.float64)
        grid_f, grid_s = np.meshgrid(self.frequencies, self.scales, indexing='ij')
        computed = conveying_of(grid_f.ravel(), grid_s.ravel())
        shape = grid_f.shape
        self._values = {tray: {name: getattr(computed[tray], name).reshape(shape)
                               for name in ('speed', 'landings', 'sliding',
                                            'peak_tangential_g')} for tray in TRAYS}

    def lookup(self, estimates: dict[str, MotionEstimate | None]) -> dict[str, DeckConveying]:
        """Return each tray's conveying (arrays of one) at its estimated motion.

        A tray at rest (None, or below the grid's lowest frequency) does not convey; a scale
        outside the grid is taken at its edge.
        """
        result = {}
        for tray in TRAYS:
            estimate = estimates.get(tray)
            if estimate is None or estimate.frequency_hz < self.frequencies[0]:
                result[tray] = DeckConveying(*(np.zeros(1) for _ in range(4)))
                continue
            f = min(estimate.frequency_hz, float(self.frequencies[-1]))
            s = min(max(estimate.scale, float(self.scales[0])), float(self.scales[-1]))
            i = min(int(np.searchsorted(self.frequencies, f, side='right')) - 1,
                    len(self.frequencies) - 2)
            j = min(int(np.searchsorted(self.scales, s, side='right')) - 1,
                    len(self.scales) - 2)
            wf = (f - self.frequencies[i]) / (self.frequencies[i + 1] - self.frequencies[i])
            ws = (s - self.scales[j]) / (self.scales[j + 1] - self.scales[j])
            values = []
            for name in ('speed', 'landings', 'sliding', 'peak_tangential_g'):
                grid = self._values[tray][name]
                value = ((1 - wf) * (1 - ws) * grid[i, j] + wf * (1 - ws) * grid[i + 1, j]
                         + (1 - wf) * ws * grid[i, j + 1] + wf * ws * grid[i + 1, j + 1])
                values.append(np.array([value]))
            result[tray] = DeckConveying(*values)
        return result


def crank_frequency(stamps_ns: np.ndarray, position: np.ndarray,
                    velocity: np.ndarray) -> float | None:
    """Return the crank's frequency [Hz] from a few of its latest JointState samples.

    The reported speeds where there are any; else the slope of the unwrapped positions over
    their stamps (a position-only encoder). None from fewer than two usable samples.
    """
    speeds = velocity[np.isfinite(velocity)]
    if len(speeds):
        return float(abs(np.mean(speeds)) / (2.0 * math.pi))
    usable = np.isfinite(position)
    if np.count_nonzero(usable) < 2:
        return None
    seconds = (stamps_ns[usable] - stamps_ns[usable][0]) * 1e-9
    if seconds[-1] <= 0.0:
        return None
    slope = np.polyfit(seconds, np.unwrap(position[usable]), 1)[0]
    return float(abs(slope) / (2.0 * math.pi))


def amplitude_scale(motion: DeckMotion, frequency_hz: float,
                    acceleration: np.ndarray) -> float | None:
    """Return how much a tray moves against the twin at this frequency: RMS over the twin's.

    ``acceleration`` (N, 2): a contiguous stretch of the tray's measured x and z [m/s^2],
    gravity removed; None from fewer than a cycle's worth of samples or at rest.
    """
    if frequency_hz <= 0.0 or len(acceleration) < 8:
        return None
    centred = motion.unit_acceleration - motion.unit_acceleration.mean(axis=0)
    unit_rms = float(np.sqrt(np.mean(np.sum(centred ** 2, axis=1))))
    measured = acceleration - acceleration.mean(axis=0)
    rms = float(np.sqrt(np.mean(np.sum(measured ** 2, axis=1))))
    if rms < AT_REST_MPS2:
        return None
    omega = 2.0 * math.pi * frequency_hz
    return rms / (omega * omega * unit_rms)
