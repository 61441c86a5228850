# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The first harmonic of a measured tray acceleration against the model's, at the crank angle.

The crank angle itself is the phase reference, so slow speed changes do not smear the fit.
Least squares on the basis (1, cos phi, sin phi) through its normal equations: blocks of samples
are added one at a time and the result is the fit over all of them.
"""

import math

import numpy as np

#: Fewer samples than this give no figures.
MIN_SAMPLES = 10


class HarmonicFit:
    """The first-harmonic comparison, accumulated sample block by sample block."""

    def __init__(self) -> None:
        self.gram = np.zeros((3, 3))
        self.measured = np.zeros((2, 3))
        self.model = np.zeros((2, 3))
        self.squares = 0.0
        self.count = 0
        self.speed = 0.0

    def add(self, angle: np.ndarray, speed: np.ndarray, model: np.ndarray,
            measured: np.ndarray) -> None:
        """Add samples: crank angle and speed, model (N, 2) and measured (N, 3) accelerations."""
        basis = np.column_stack([np.ones_like(angle), np.cos(angle), np.sin(angle)])
        self.gram += basis.T @ basis
        self.measured += (basis.T @ measured[:, [0, 2]]).T
        self.model += (basis.T @ model).T
        self.squares += float(np.sum((measured[:, 0] - model[:, 0]) ** 2)
                              + np.sum((measured[:, 2] - model[:, 1]) ** 2))
        self.count += len(angle)
        self.speed += float(np.sum(speed))

    def result(self) -> dict:
        """Return amplitude ratios, phase lag [ms] (measured behind positive), RMS error."""
        if self.count < MIN_SAMPLES:
            return {'samples': self.count}
        ratios, cross = {}, 0j
        for axis, name in enumerate('xz'):
            _, model_cos, model_sin = np.linalg.solve(self.gram, self.model[axis])
            _, measured_cos, measured_sin = np.linalg.solve(self.gram, self.measured[axis])
            model_h = complex(model_cos, -model_sin)
            measured_h = complex(measured_cos, -measured_sin)
            ratios[name] = abs(measured_h) / abs(model_h)
            cross += measured_h * model_h.conjugate()
        lag = -math.atan2(cross.imag, cross.real) / (self.speed / self.count)
        return {'samples': self.count, 'amplitude_ratio_x': ratios['x'],
                'amplitude_ratio_z': ratios['z'], 'phase_lag_ms': lag * 1e3,
                'rms_error_mps2': math.sqrt(self.squares / (2 * self.count))}
