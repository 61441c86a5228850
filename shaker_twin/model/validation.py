# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Comparing recordings with the model: the twin's own outputs, and a rig's accelerometers.

Everything here works on arrays (stamps in int64 nanoseconds, SI values), so it needs neither
a bag nor a ROS graph:

- :func:`crank_samples` runs the recorded crank states through the same
  :class:`~shaker_twin.model.crank_stream.CrankStream` the kinematics node uses, so the angular
  acceleration, and therefore every recomputed output, is the node's own;
- :func:`model_errors` matches recorded tray outputs to crank samples by their exact stamps;
- :func:`machine_acceleration` turns accelerometer readings into tray accelerations in
  machine_frame, honouring REP 145: an accelerometer measures specific force, so at rest it
  reads +g0 along the sensor's up axis;
- :func:`harmonic_comparison` fits the first harmonic at the crank frequency, using the crank
  angle itself as the phase reference (so slow speed changes do not smear it), and returns the
  amplitude ratios, the lag and the RMS error.
"""

from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.crank_stream import CrankStream
from shaker_twin.model.figures import STANDARD_GRAVITY
from shaker_twin.model.kinematics import Linkage, PointMotion


@dataclass(frozen=True)
class CrankSamples:
    """Accepted crank samples: stamps [ns], angle [rad], speed [rad/s], acceleration [rad/s^2]."""

    stamps: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray
    dropped: int


def crank_samples(stamps: np.ndarray, angle: np.ndarray, speed: np.ndarray,
                  window: float = 0.02, max_gap: float = 0.1,
                  reset_after: float = 1.0) -> CrankSamples:
    """Return the samples the kinematics node would accept, with its epsilon estimate."""
    stream = CrankStream(window, max_gap, reset_after=reset_after)
    origin = int(stamps[0]) if len(stamps) else 0
    kept, epsilon = [], []
    for index, (stamp, phi, omega) in enumerate(zip(stamps.tolist(), angle.tolist(),
                                                    speed.tolist())):
        sample = stream.accept((stamp - origin) * 1e-9, phi, omega)
        if isinstance(sample, str):
            continue
        kept.append(index)
        epsilon.append(sample.acceleration)
    kept = np.asarray(kept, dtype=np.int64)
    return CrankSamples(stamps[kept], angle[kept], speed[kept], np.asarray(epsilon),
                        len(stamps) - len(kept))


def match_stamps(reference: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (indices into ``reference``, indices into ``stamps``) of equal stamps."""
    order = np.argsort(reference, kind='stable')
    at = np.searchsorted(reference[order], stamps)
    at = np.clip(at, 0, len(reference) - 1)
    found = reference[order][at] == stamps if len(reference) else np.zeros(len(stamps), bool)
    return order[at[found]], np.flatnonzero(found)


def model_errors(motion: PointMotion, crank: CrankSamples, positions=None,
                 accelerations=None, warm_up: float = 0.02) -> dict:
    """Compare recorded pose positions / accelerations (stamps, (N, 3)) with ``motion``.

    ``motion`` is the model at ``crank``'s samples. Outputs stamped before the first crank
    sample plus ``warm_up`` seconds (the epsilon estimate's window: the node had history the
    recording may lack) or after the last are not compared, only counted (``outside``). Returns
    the matched and unmatched counts and the largest absolute errors [m], [m/s^2] (y compared
    with 0: the mechanism is planar).
    """
    report = {}
    first = crank.stamps[0] + int(warm_up * 1e9)
    for name, recorded, model in (('position', positions, motion.position),
                                  ('acceleration', accelerations, motion.acceleration)):
        if recorded is None:
            continue
        stamps, values = recorded
        inside = (stamps >= first) & (stamps <= crank.stamps[-1])
        report[f'{name}_outside'] = int(np.count_nonzero(~inside))
        stamps, values = stamps[inside], values[inside]
        model_index, recorded_index = match_stamps(crank.stamps, stamps)
        expected = np.zeros((len(model_index), 3))
        expected[:, 0], expected[:, 2] = model[model_index, 0], model[model_index, 1]
        error = np.abs(values[recorded_index] - expected)
        report[f'{name}_matched'] = int(len(recorded_index))
        report[f'{name}_unmatched'] = int(len(stamps) - len(recorded_index))
        unit = 'm' if name == 'position' else 'mps2'
        report[f'max_{name}_error_{unit}'] = float(error.max()) if error.size else None
    return report


def quaternion_matrices(quaternions: np.ndarray) -> np.ndarray:
    """Return rotation matrices (N, 3, 3) for unit quaternions (N, 4) as (x, y, z, w)."""
    q = quaternions / np.linalg.norm(quaternions, axis=1, keepdims=True)
    x, y, z, w = q.T
    return np.stack([
        np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], axis=1),
        np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], axis=1),
        np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], axis=1),
    ], axis=1)


def rpy_quaternion(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """Return the (x, y, z, w) quaternion of fixed-axis roll, pitch, yaw (REP 103)."""
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return np.array([sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy,
                     cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy])


def machine_acceleration(specific_force: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """Return accelerations (N, 3) in machine_frame from accelerometer readings (REP 145).

    ``specific_force`` (N, 3) is in the sensor frame; ``orientation`` (N, 4) or (4,) rotates
    the sensor frame into machine_frame. a = R f - g0 z, since at rest f reads +g0 up.
    """
    rotations = quaternion_matrices(np.broadcast_to(orientation, (len(specific_force), 4)))
    force = np.einsum('nij,nj->ni', rotations, specific_force)
    force[:, 2] -= STANDARD_GRAVITY
    return force


def crank_at(crank: CrankSamples, stamps: np.ndarray) -> tuple[np.ndarray, ...]:
    """Interpolate the crank's angle (unwrapped), speed and acceleration at ``stamps`` [ns]."""
    times = (crank.stamps - crank.stamps[0]) * 1e-9
    at = (stamps - crank.stamps[0]) * 1e-9
    angle = np.unwrap(crank.angle)
    return (np.interp(at, times, angle), np.interp(at, times, crank.speed),
            np.interp(at, times, crank.acceleration))


def first_harmonic(phase: np.ndarray, signal: np.ndarray) -> complex:
    """Return H with signal ~ c + Re(H exp(i phase)), by least squares."""
    basis = np.column_stack([np.ones_like(phase), np.cos(phase), np.sin(phase)])
    (_, cos_part, sin_part), *_ = np.linalg.lstsq(basis, signal, rcond=None)
    return complex(cos_part, -sin_part)


def model_at(linkage: Linkage, tray: str, crank: CrankSamples,
             stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the tray's model acceleration at ``stamps``, the crank interpolated there.

    Returns (which stamps lie inside the crank recording, the crank angle at those, the model
    acceleration (N, 2) at those).
    """
    inside = (stamps >= crank.stamps[0]) & (stamps <= crank.stamps[-1])
    angle, speed, acceleration = crank_at(crank, stamps[inside])
    return inside, angle, linkage.solve(angle, speed, acceleration).tray(tray).acceleration


def harmonic_comparison(linkage: Linkage, tray: str, crank: CrankSamples, stamps: np.ndarray,
                        measured: np.ndarray) -> dict:
    """Compare measured tray accelerations (stamps [ns], (N, 3) in machine_frame) with the model.

    Only samples inside the crank recording count. Returns ``amplitude_ratio_x``,
    ``amplitude_ratio_z`` (measured / model), ``phase_lag_ms`` (measured behind the model is
    positive; from the amplitude-weighted phase of both axes), ``rms_error_mps2`` and the
    number of samples used.
    """
    inside, angle, model = model_at(linkage, tray, crank, stamps)
    measured = measured[inside]
    if len(measured) < 10:
        return {'samples': int(len(measured))}
    speed = crank_at(crank, stamps[inside])[1]
    ratios, cross = {}, 0j
    for axis, name in ((0, 'x'), (2, 'z')):
        model_h = first_harmonic(angle, model[:, 0 if axis == 0 else 1])
        measured_h = first_harmonic(angle, measured[:, axis])
        ratios[name] = abs(measured_h) / abs(model_h)
        cross += measured_h * model_h.conjugate()
    lag = -math.atan2(cross.imag, cross.real) / float(np.mean(speed))
    residual = np.concatenate([measured[:, 0] - model[:, 0], measured[:, 2] - model[:, 1]])
    return {'samples': int(len(measured)), 'amplitude_ratio_x': ratios['x'],
            'amplitude_ratio_z': ratios['z'], 'phase_lag_ms': lag * 1e3,
            'rms_error_mps2': float(np.sqrt(np.mean(residual ** 2)))}


def g_levels(acceleration: np.ndarray, deck_angle: float = 0.0) -> dict:
    """Return peak horizontal and vertical g and the throw number of (N, 2|3) accelerations."""
    x, z = acceleration[:, 0], acceleration[:, -1]
    normal = -math.sin(deck_angle) * x + math.cos(deck_angle) * z
    return {'peak_horizontal_g': float(np.max(np.abs(x)) / STANDARD_GRAVITY),
            'peak_vertical_g': float(np.max(np.abs(z)) / STANDARD_GRAVITY),
            'throw_number': float(np.max(-normal) / (STANDARD_GRAVITY * math.cos(deck_angle)))}
