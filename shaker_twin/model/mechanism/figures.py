# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The figures an engineer reads off one crank cycle: strokes, peaks, g-levels, phase, throw."""

from dataclasses import asdict, dataclass
import math

import numpy as np

from shaker_twin.model.mechanism.kinematics import Linkage, PointMotion, TRAYS

#: Standard gravity [m/s^2]; the contract's g-levels are multiples of it.
STANDARD_GRAVITY = 9.80665


def _pair(values: np.ndarray) -> tuple[float, float]:
    return float(values[0]), float(values[1])


@dataclass(frozen=True)
class TrayFigures:
    """One tray's hinge over one crank cycle; pairs are (x, z), SI units, angles in degrees.

    ``*_max`` and ``*_min`` are the extreme values reached. The derived ``peak_*`` are the
    largest magnitudes and ``*_amplitude`` half the peak-to-peak swing (what a "+/-" reading of
    a plot gives). Vertical accelerations are not symmetric, because the hinges run on arcs,
    so the two differ. ``phase_z_minus_x`` is the lead of z's first harmonic over x's (0: in
    phase). ``throw_number`` is the largest deck-normal downward acceleration divided by
    ``g0 cos(deck_angle)``: material leaves the deck above 1.
    """

    mean_position: tuple[float, float]
    stroke: tuple[float, float]
    path_slope: float
    velocity_max: tuple[float, float]
    velocity_min: tuple[float, float]
    acceleration_max: tuple[float, float]
    acceleration_min: tuple[float, float]
    phase_z_minus_x: float
    throw_number: float

    @property
    def amplitude(self) -> tuple[float, float]:
        """Half the stroke per axis [m]."""
        return _pair(np.array(self.stroke) / 2.0)

    @property
    def peak_velocity(self) -> tuple[float, float]:
        """Largest speed per axis [m/s]."""
        return _pair(np.maximum(self.velocity_max, np.negative(self.velocity_min)))

    @property
    def velocity_amplitude(self) -> tuple[float, float]:
        """Half the peak-to-peak velocity per axis [m/s]."""
        return _pair((np.array(self.velocity_max) - self.velocity_min) / 2.0)

    @property
    def peak_acceleration(self) -> tuple[float, float]:
        """Largest acceleration magnitude per axis [m/s^2]."""
        return _pair(np.maximum(self.acceleration_max, np.negative(self.acceleration_min)))

    @property
    def acceleration_amplitude(self) -> tuple[float, float]:
        """Half the peak-to-peak acceleration per axis [m/s^2]."""
        return _pair((np.array(self.acceleration_max) - self.acceleration_min) / 2.0)

    @property
    def peak_acceleration_g(self) -> tuple[float, float]:
        """Largest acceleration magnitude per axis, in multiples of g0."""
        return _pair(np.array(self.peak_acceleration) / STANDARD_GRAVITY)

    def as_dict(self) -> dict:
        """Return every figure, the derived ones included, as plain Python numbers."""
        report = asdict(self)
        for name in ('amplitude', 'peak_velocity', 'velocity_amplitude', 'peak_acceleration',
                     'acceleration_amplitude', 'peak_acceleration_g'):
            report[name] = getattr(self, name)
        return report


def tray_figures(crank_angle: np.ndarray, hinge: PointMotion,
                 deck_angle: float = 0.0) -> TrayFigures:
    """Compute a tray's figures from samples of one whole crank cycle, uniform in time.

    ``deck_angle`` [rad] is the deck's inclination, rising along +x; the throw number uses the
    acceleration normal to it.
    """
    position, velocity, acceleration = hinge.position, hinge.velocity, hinge.acceleration
    centred = position - position.mean(axis=0)
    # Principal axis of the trajectory: the direction of the largest spread of the path.
    eigenvalues, eigenvectors = np.linalg.eigh(centred.T @ centred)
    axis = eigenvectors[:, np.argmax(eigenvalues)]
    slope = math.degrees(math.atan(axis[1] / axis[0])) if axis[0] != 0.0 else 90.0
    # First harmonic at the crank frequency, by projection on exp(-i phi).
    harmonic = np.exp(-1j * np.asarray(crank_angle)) @ centred
    phase = math.degrees(np.angle(harmonic[1] / harmonic[0])) if harmonic[0] != 0 else 0.0
    normal = np.array([-math.sin(deck_angle), math.cos(deck_angle)])
    downward_normal_peak = float(np.max(-(acceleration @ normal)))
    return TrayFigures(
        mean_position=_pair(position.mean(axis=0)),
        stroke=_pair(np.ptp(position, axis=0)),
        path_slope=slope,
        velocity_max=_pair(velocity.max(axis=0)),
        velocity_min=_pair(velocity.min(axis=0)),
        acceleration_max=_pair(acceleration.max(axis=0)),
        acceleration_min=_pair(acceleration.min(axis=0)),
        phase_z_minus_x=phase,
        throw_number=downward_normal_peak / (STANDARD_GRAVITY * math.cos(deck_angle)),
    )


def cycle_figures(linkage: Linkage, frequency_hz: float, samples_per_cycle: int = 3600,
                  deck_angles: dict[str, float] | None = None) -> dict[str, TrayFigures]:
    """Run one cycle at a constant crank frequency and return each tray's figures.

    ``deck_angles`` maps tray names to deck inclinations [rad] (default: horizontal decks).
    """
    if not (math.isfinite(frequency_hz) and frequency_hz > 0.0):
        raise ValueError(f'frequency_hz must be a positive number, got {frequency_hz!r}')
    crank_angle = np.linspace(0.0, 2.0 * math.pi, samples_per_cycle, endpoint=False)
    motion = linkage.solve(crank_angle, 2.0 * math.pi * frequency_hz)
    deck_angles = deck_angles or {}
    return {tray: tray_figures(crank_angle, motion.tray(tray), deck_angles.get(tray, 0.0))
            for tray in TRAYS}
