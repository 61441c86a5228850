# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What the paper reports (Korendiy et al. 2025, Figs. 3-4), and how the model compares.

The paper's figures are read off plots, so each is a band, not a number. A velocity or
acceleration reading is accepted anywhere between the paper's direct reading and the value its
own displacement amplitude implies (``A omega`` or ``A omega**2``), widened by
:data:`READING_TOLERANCE`: two of the readings disagree with the paper's own amplitudes by more
than a few percent (v_Kz 0.07 m/s against 1.0 mm x 62.8 rad/s = 0.063 m/s; a_Bz 3 m/s^2
against 0.85 mm x (62.8 rad/s)^2 = 3.4 m/s^2), and no model can match both.
"""

from dataclasses import dataclass
import math
from typing import Any

from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY, TrayFigures

#: The paper's operating point: crank at 10 Hz.
PAPER_FREQUENCY_HZ = 10.0
#: Relative reading precision of the paper's plots ("good to a few percent").
READING_TOLERANCE = 0.05
#: Relative reading precision of the mean positions, read off the absolute plots of Fig. 3(a).
MEAN_TOLERANCE = 0.01
#: Absolute reading precision of the paper's "about 25 degrees" path slope, in degrees.
SLOPE_TOLERANCE_DEG = 2.5
#: How far from 0 degrees "x and z oscillate roughly in phase" may be, in degrees.
PHASE_TOLERANCE_DEG = 10.0

# tray: (mean x, mean z) [mm] as (low, high); stroke, amplitude [mm]; slope [deg];
# velocity [m/s]; acceleration [m/s^2]; acceleration [g] where the paper gives it.
PAPER_FIGURES: dict[str, dict[str, Any]] = {
    'lower': {'mean': ((241.0, 242.0), (96.0, 96.0)), 'stroke': (3.7, 1.7),
              'amplitude': (1.85, 0.85), 'slope': 25.0, 'velocity': (0.12, 0.05),
              'acceleration': (7.0, 3.0), 'acceleration_g': None},
    'intermediate': {'mean': ((177.0, 178.0), (245.0, 245.0)), 'stroke': (4.6, 2.0),
                     'amplitude': (2.3, 1.0), 'slope': 25.0, 'velocity': (0.15, 0.07),
                     'acceleration': (9.0, 4.0), 'acceleration_g': None},
    'upper': {'mean': ((22.0, 23.0), (422.0, 423.0)), 'stroke': (14.5, 6.4),
              'amplitude': (7.25, 3.2), 'slope': 25.0, 'velocity': (0.45, 0.20),
              'acceleration': (28.0, 12.0), 'acceleration_g': (3.0, 1.3)},
}


@dataclass(frozen=True)
class Comparison:
    """One figure: the model's value beside the paper's reading, and the band it is accepted in.

    ``reading_low``..``reading_high`` is what the paper says (equal for a single number);
    ``accepted_low``..``accepted_high`` widens it by the reading precision (module doc).
    """

    tray: str
    quantity: str
    unit: str
    model: float
    reading_low: float
    reading_high: float
    accepted_low: float
    accepted_high: float
    approximate: bool = False

    @property
    def paper(self) -> str:
        """Return the paper's reading as the paper writes it (``241-242``, ``~25``)."""
        text = (f'{self.reading_low:g}' if self.reading_low == self.reading_high
                else f'{self.reading_low:g}-{self.reading_high:g}')
        return f'~{text}' if self.approximate else text

    @property
    def within(self) -> bool:
        """Return whether the model's value lies in the accepted band."""
        return self.accepted_low <= self.model <= self.accepted_high

    @property
    def deviation(self) -> float:
        """Return the model's relative distance from the paper's reading (0: on it).

        For a reading of zero, the absolute distance in the figure's unit.
        """
        if self.reading_low <= self.model <= self.reading_high:
            return 0.0
        nearest = self.reading_low if self.model < self.reading_low else self.reading_high
        return (self.model - nearest) / abs(nearest) if nearest else self.model - nearest


def _row(tray: str, quantity: str, unit: str, model: float, reading: float,
         implied: float | None = None, approximate: bool = False) -> Comparison:
    values = [reading] if implied is None else [reading, implied]
    return Comparison(tray, quantity, unit, model, reading, reading,
                      min(values) * (1.0 - READING_TOLERANCE),
                      max(values) * (1.0 + READING_TOLERANCE), approximate)


def compare_with_paper(figures: dict[str, TrayFigures],
                       frequency_hz: float = PAPER_FREQUENCY_HZ) -> list[Comparison]:
    """Compare figures computed at the paper's operating point with every figure it reports."""
    omega = 2.0 * math.pi * frequency_hz
    rows = []
    for tray, paper in PAPER_FIGURES.items():
        model = figures[tray]
        for axis, name in enumerate('xz'):
            low, high = paper['mean'][axis]
            rows.append(Comparison(tray, f'mean {name}', 'mm', model.mean_position[axis] * 1e3,
                                   low, high, low * (1 - MEAN_TOLERANCE),
                                   high * (1 + MEAN_TOLERANCE), approximate=low == high))
        for axis, name in enumerate('xz'):
            rows.append(_row(tray, f'stroke {name}', 'mm', model.stroke[axis] * 1e3,
                             paper['stroke'][axis]))
        for axis, name in enumerate('xz'):
            rows.append(_row(tray, f'amplitude {name}', 'mm', model.amplitude[axis] * 1e3,
                             paper['amplitude'][axis]))
        rows.append(Comparison(tray, 'path slope', 'deg', model.path_slope, paper['slope'],
                               paper['slope'], paper['slope'] - SLOPE_TOLERANCE_DEG,
                               paper['slope'] + SLOPE_TOLERANCE_DEG, approximate=True))
        rows.append(Comparison(tray, 'phase z-x', 'deg', model.phase_z_minus_x, 0.0, 0.0,
                               -PHASE_TOLERANCE_DEG, PHASE_TOLERANCE_DEG, approximate=True))
        for axis, name in enumerate('xz'):
            amplitude = paper['amplitude'][axis] * 1e-3
            rows.append(_row(tray, f'velocity {name}', 'm/s', model.velocity_amplitude[axis],
                             paper['velocity'][axis], amplitude * omega))
        for axis, name in enumerate('xz'):
            amplitude = paper['amplitude'][axis] * 1e-3
            rows.append(_row(tray, f'acceleration {name}', 'm/s^2',
                             model.acceleration_amplitude[axis], paper['acceleration'][axis],
                             amplitude * omega ** 2))
        if paper['acceleration_g']:
            for axis, name in enumerate('xz'):
                amplitude = paper['amplitude'][axis] * 1e-3
                rows.append(_row(tray, f'acceleration {name}', 'g',
                                 model.acceleration_amplitude[axis] / STANDARD_GRAVITY,
                                 paper['acceleration_g'][axis],
                                 amplitude * omega ** 2 / STANDARD_GRAVITY, approximate=True))
    return rows
