# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a least-squares fit's data say of its parameters: standard errors and correlations.

Shared by the twin's two fits, ``calibrate`` (the geometry, from a rig recording:
:mod:`shaker_twin.model.rig.calibration`) and ``calibrate_material`` (the material, from a
sieve analysis or DEM runs: :mod:`shaker_twin.model.material.calibration`).
"""

from dataclasses import dataclass
import math

import numpy as np

#: Above this |correlation| two parameters are hardly told apart (said, errors include it).
CORRELATED = 0.99
#: Above this the data cannot tell them apart at all (the fit is refused, or one is held).
INSEPARABLE = 0.9999


@dataclass(frozen=True)
class FitParameter:
    """One fitted quantity: its name, nominal value (the fit's start), unit and bounds."""

    name: str
    nominal: float
    unit: str
    lower: float = -math.inf
    upper: float = math.inf


@dataclass(frozen=True)
class FitErrors:
    """A fit's standard errors, correlations, and a combination the data do not see.

    ``blind``: a unit direction in parameter space along which the residuals do not change
    (None when there is none); ``variance``: the residual variance per degree of freedom.
    """

    std_error: np.ndarray
    correlations: np.ndarray
    blind: np.ndarray | None
    variance: float


def fit_errors(jacobian: np.ndarray, residuals: np.ndarray,
               row_variance: np.ndarray | None = None) -> FitErrors:
    """Return the standard errors of a least-squares fit from its Jacobian and residuals.

    The covariance is the residual variance times ``(J^T J)^-1``, taken through the SVD of the
    column-scaled Jacobian, so that a direction the data do not see shows as a vanishing
    singular value (``blind``) instead of a bogus inverse. With ``row_variance`` (each
    residual's own variance, for rows whose scatter differs: a fit whose weights are not the
    data's inverse variances), it is the sandwich ``A^-1 J^T diag(v) J A^-1`` (``A = J^T J``),
    the linearised covariance of what the unit-weighted fit returns; ``variance`` is then
    their mean.
    """
    count, parameters = jacobian.shape
    dof = max(count - parameters, 1)
    variance = float(np.sum(residuals ** 2)) / dof
    norms = np.linalg.norm(jacobian, axis=0)
    norms[norms == 0.0] = 1.0
    left, singular, right = np.linalg.svd(jacobian / norms, full_matrices=False)
    blind = singular <= singular[0] * 1e-10 if len(singular) else np.array([], bool)
    inverse = np.where(blind, 0.0, 1.0 / np.where(blind, 1.0, singular))
    if row_variance is None:
        covariance = variance * ((right.T * inverse ** 2) @ right) / np.outer(norms, norms)
    else:
        variance = float(np.mean(row_variance)) if len(row_variance) else 0.0
        spread = (left.T * row_variance) @ left          # U^T diag(v) U
        middle = inverse[:, None] * spread * inverse[None, :]
        covariance = (right.T @ middle @ right) / np.outer(norms, norms)
    std_error = np.sqrt(np.clip(np.diag(covariance), 0.0, None))
    with np.errstate(invalid='ignore', divide='ignore'):
        correlations = covariance / np.outer(std_error, std_error)
    direction = right[int(np.argmax(blind))] if np.any(blind) else None
    return FitErrors(std_error, np.nan_to_num(correlations, nan=0.0), direction, variance)
