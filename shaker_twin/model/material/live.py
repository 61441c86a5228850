# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Following the trays' motion live: what the ``material`` node needs besides the flow state.

The node hears each tray's accelerations (the twin's, or a rig's measured ones) and needs each
tray's conveying now. The point mass costs a third of a second, far too much per update, so:

- :class:`ConveyingTable` runs it once, at start-up, over a grid of crank frequencies and of
  amplitude scales (a rig's tray moving more or less than the twin's), and interpolates;
- :class:`MotionWindow` keeps a tray's last accelerations and estimates its frequency (from
  the upward zero crossings of the acceleration along the deck) and its amplitude scale (the
  RMS acceleration over the RMS of the twin's motion at that frequency).
"""

from collections import deque
from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.material.conveying import DeckMotion
from shaker_twin.model.material.flow import DeckConveying
from shaker_twin.model.mechanism.geometry import TRAYS

#: The table's grid: crank frequencies [Hz] and amplitude scales.
TABLE_FREQUENCIES = np.arange(0.5, 20.01, 0.5)
TABLE_SCALES = np.array([0.7, 0.85, 1.0, 1.15, 1.3])
#: The window a tray's motion is judged over [s], and the least RMS acceleration [m/s^2]
#: that counts as motion (below it the tray is at rest: 5 mg).
WINDOW_S = 2.0
AT_REST_MPS2 = 0.05
#: Whole cycles the frequency estimate needs.
MIN_CYCLES = 2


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


class MotionWindow:
    """A tray's accelerations over the last :data:`WINDOW_S`, and what they say (module doc)."""

    def __init__(self, motion: DeckMotion):
        self._along = np.array([math.cos(motion.deck_angle), math.sin(motion.deck_angle)])
        centred = motion.unit_acceleration - motion.unit_acceleration.mean(axis=0)
        #: the twin's RMS acceleration at a crank speed of 1 rad/s
        self._unit_rms = float(np.sqrt(np.mean(np.sum(centred ** 2, axis=1))))
        self._chunks: deque = deque()
        self.newest_ns: int | None = None

    def add(self, stamps_ns: np.ndarray, acceleration: np.ndarray) -> None:
        """Add samples: stamps [ns] (N,) and accelerations (N, 2): x, z [m/s^2].

        Samples not newer than the newest held are dropped (a repeat or a restarted clock:
        a clock that jumps back starts the window afresh).
        """
        if not len(stamps_ns):
            return
        if self.newest_ns is not None and int(stamps_ns[0]) < self.newest_ns - int(1e9):
            self._chunks.clear()      # the clock went back: what was held is another time's
            self.newest_ns = None
        keep = np.ones(len(stamps_ns), dtype=bool) if self.newest_ns is None \
            else stamps_ns > self.newest_ns
        if not keep.any():
            return
        self._chunks.append((stamps_ns[keep], acceleration[keep]))
        self.newest_ns = int(stamps_ns[keep][-1])
        oldest = self.newest_ns - int(WINDOW_S * 1e9)
        while self._chunks and int(self._chunks[0][0][-1]) < oldest:
            self._chunks.popleft()

    def estimate(self) -> MotionEstimate | None:
        """Return the tray's frequency and amplitude scale, or None when it is at rest."""
        if not self._chunks:
            return None
        stamps = np.concatenate([chunk[0] for chunk in self._chunks])
        acceleration = np.concatenate([chunk[1] for chunk in self._chunks])
        keep = stamps >= stamps[-1] - int(WINDOW_S * 1e9)
        stamps, acceleration = stamps[keep], acceleration[keep]
        centred = acceleration - acceleration.mean(axis=0)
        rms = float(np.sqrt(np.mean(np.sum(centred ** 2, axis=1))))
        if len(stamps) < 8 or rms < AT_REST_MPS2:
            return None
        along = centred @ self._along
        seconds = (stamps - stamps[0]) * 1e-9
        rising = np.nonzero((along[:-1] < 0.0) & (along[1:] >= 0.0))[0]
        if len(rising) < MIN_CYCLES + 1:
            return None
        weight = -along[rising] / (along[rising + 1] - along[rising])
        crossings = seconds[rising] + weight * (seconds[rising + 1] - seconds[rising])
        frequency = (len(crossings) - 1) / (crossings[-1] - crossings[0])
        # the RMS over the whole cycles between the first and last crossing
        cycle = (seconds >= crossings[0]) & (seconds <= crossings[-1])
        cycle_rms = float(np.sqrt(np.mean(np.sum(centred[cycle] ** 2, axis=1))))
        omega = 2.0 * math.pi * frequency
        return MotionEstimate(float(frequency), cycle_rms / (omega * omega * self._unit_rms))
