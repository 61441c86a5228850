# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Accelerometer readings as tray accelerations in machine_frame (REP 145).

An accelerometer measures specific force, so at rest it reads +g0 along the sensor's up axis;
a sensor_msgs/Imu whose ``orientation_covariance[0]`` is -1 says it has no orientation, and the
mounting (roll, pitch, yaw of the sensor in machine_frame) must come from elsewhere. ``validate``
and the monitor's rig watching both read accelerometers through these functions.
"""

import functools
import math

import numpy as np

from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY

#: The orientation of a sensor aligned with machine_frame, as (x, y, z, w).
IDENTITY = np.array([0.0, 0.0, 0.0, 1.0])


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


def orientation_unknown(orientation_covariance: np.ndarray) -> bool:
    """Return whether Imu messages, (N, 9) covariances, all mark their orientation unknown.

    sensor_msgs/Imu (REP 145): orientation_covariance[0] = -1 means no orientation estimate.
    """
    return bool(np.all(np.asarray(orientation_covariance)[:, 0] == -1.0))


def machine_acceleration(specific_force: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """Return accelerations (N, 3) in machine_frame from accelerometer readings (REP 145).

    ``specific_force`` (N, 3) is in the sensor frame; ``orientation`` (N, 4) or (4,) rotates
    the sensor frame into machine_frame. a = R f - g0 z, since at rest f reads +g0 up.
    """
    rotations = quaternion_matrices(np.broadcast_to(orientation, (len(specific_force), 4)))
    force = np.einsum('nij,nj->ni', rotations, specific_force)
    force[:, 2] -= STANDARD_GRAVITY
    return force


def mounting_quaternion(parameters: dict, tray: str) -> np.ndarray:
    """Return the quaternion (x, y, z, w) of ``rig.<tray>.mounting.{roll,pitch,yaw}``."""
    return rpy_quaternion(*(parameters[f'rig.{tray}.mounting.{angle}']
                            for angle in ('roll', 'pitch', 'yaw')))


def usable_readings(named: np.ndarray, orientation: np.ndarray, orientation_unknown: np.ndarray,
                    specific_force: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return which Imu readings can be used: (usable, finite, zero quaternion), each (N,).

    Usable: in the expected frame (``named``), finite, and with an orientation of nonzero length
    where the message carries one.
    """
    finite = np.isfinite(specific_force).all(axis=1) & np.isfinite(orientation).all(axis=1)
    zero = ~orientation_unknown & (np.sum(orientation ** 2, axis=1) < 1e-12)
    return named & finite & ~zero, finite, zero


def sensor_orientations(orientation: np.ndarray, orientation_unknown: np.ndarray,
                        mounting: np.ndarray) -> np.ndarray:
    """Return each message's rotation into machine_frame (N, 4): its own, or the mounting's.

    ``orientation`` (N, 4) as the messages carry it, ``orientation_unknown`` (N,) where they mark
    it unknown (REP 145: covariance[0] = -1), ``mounting`` (4,) the sensor as mounted.
    """
    return np.where(np.asarray(orientation_unknown)[:, None], np.asarray(mounting, float),
                    orientation)


def sensed_specific_force(acceleration: np.ndarray, orientation: np.ndarray) -> np.ndarray:
    """Return what an accelerometer reads (N, 3) for machine_frame accelerations (N, 3).

    The inverse of :func:`machine_acceleration` for one mounting ``orientation`` (4,): the rig
    simulators use it to make readings of a sensor mounted that way.
    """
    force = np.array(acceleration, dtype=np.float64)
    force[:, 2] += STANDARD_GRAVITY
    return force @ _mounting_rotation(tuple(np.asarray(orientation, dtype=np.float64).tolist()))


@functools.lru_cache(maxsize=64)
def _mounting_rotation(orientation: tuple[float, ...]) -> np.ndarray:
    """Return the rotation matrix of one mounting, read-only (the rig node's sensors have three).

    Kept, since the live rig turns every tick's readings by the same few mountings and the
    matrix took a third of its work.
    """
    rotation = quaternion_matrices(np.array(orientation)[None, :])[0]
    rotation.setflags(write=False)
    return rotation
