# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""What a simulated rig's sensors report: its crank encoder and its tray accelerometers.

``rig_sim`` (bags) and the ``rig`` node (live) make their readings here, so that they are one
rig. Its faults are the contract's: an accelerometer that reads ``(1 + amplitude_error)`` times
the tray's acceleration, ``lag`` seconds late.

The encoder is the inverse of the kinematics node's encoder parameters.

The node reads ``phi = direction * position + angle_offset``
(:class:`~shaker_twin.model.mechanism.crank_stream.CrankStream`); an encoder mounted with that
direction
and zero reports ``position = (phi - angle_offset) / direction``, truncated to whole counts as an
incremental encoder counts, and wrapped to [0, 2 pi) as a single-turn reading is. A count is
reported at its centre (rounded, not truncated): a truncating encoder reads half a count late
on average, which a calibration would rightly take as part of its offset, and a simulated rig
whose true offset is to be recovered must not carry that half count. The rig
simulators and the encoder accuracy measurement make their readings here, so that all three
are the same encoder.
"""

import math

import numpy as np

from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.rig.accelerometer import sensed_specific_force
from shaker_twin.model.schema import ParameterSpec


#: The ``rig`` node's own parameters (its geometry, encoder mounting, drive and sensor mountings
#: are the kinematics', crank_driver's and monitor's names: one parameters file describes the
#: rig for all of them). The faults may be set while it runs.
RIG_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('encoder_counts', 4096, '', 'encoder counts per turn (0: not quantised)',
                  minimum=0, maximum=2 ** 31),
    ParameterSpec('encoder_velocity', False, '', 'the encoder reports a velocity too (most '
                  'report the position only)'),
    ParameterSpec('imu_noise_mps2', 0.05, 'm/s^2', "the accelerometers' white noise, RMS per "
                  'axis', minimum=0.0, maximum=100.0),
    ParameterSpec('unknown_orientation', False, '', 'the accelerometers mark their orientation '
                  'unknown (the monitor then uses rig.<tray>.mounting)'),
    *(spec for tray in TRAYS for spec in (
        ParameterSpec(f'fault.{tray}.amplitude_error', 0.0, '', f'the {tray} accelerometer '
                      "reads (1 + this) x the tray's acceleration", minimum=-0.9, maximum=10.0,
                      read_only=False),
        ParameterSpec(f'fault.{tray}.lag_ms', 0.0, 'ms', f'the {tray} accelerometer reads '
                      'this late', minimum=0.0, maximum=1000.0, read_only=False))),
)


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


def accelerometer_readings(linkage: Linkage, tray: str, crank_angle, crank_speed,
                           crank_acceleration, mounting, amplitude_error: float = 0.0,
                           noise: float = 0.0, rng: np.random.Generator | None = None
                           ) -> np.ndarray:
    """Return what the tray's accelerometer reads (N, 3): specific force in its own frame.

    The crank state is the one the sensor sees, its lag already applied (the caller evaluates
    the crank at ``t - lag``); the rest is :func:`sensor_readings`.
    """
    return sensor_readings(
        linkage.solve(crank_angle, crank_speed, crank_acceleration).tray(tray).acceleration,
        mounting, amplitude_error, noise, rng)


def sensor_readings(tray_acceleration: np.ndarray, mounting, amplitude_error: float = 0.0,
                    noise: float = 0.0, rng: np.random.Generator | None = None) -> np.ndarray:
    """Return what an accelerometer reads (N, 3) on a tray moving with ``tray_acceleration``.

    ``tray_acceleration`` (N, 2) is x, z in the machine's plane [m/s^2] (one linkage solution
    serves every tray whose sensor sees the same crank state: the rig node solves once a tick).
    It is scaled by ``1 + amplitude_error``, read as specific force (REP 145: +g0 up at rest)
    in the frame that ``mounting`` (x, y, z, w in machine_frame) rotates, with white ``noise``
    [m/s^2 RMS per axis] from ``rng``.
    """
    acceleration = np.asarray(tray_acceleration, dtype=np.float64) * (1.0 + amplitude_error)
    count = len(acceleration)
    force = sensed_specific_force(np.column_stack(
        [acceleration[:, 0], np.zeros(count), acceleration[:, 1]]), np.asarray(mounting))
    if noise:
        force += (rng or np.random.default_rng()).normal(0.0, noise, (count, 3))
    return force
