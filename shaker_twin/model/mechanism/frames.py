# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The frames the twin's messages name, as static transforms for viewers (RViz, Foxglove).

The tree is ``machine_frame`` (the root, parameter ``frame_id``) -> ``<tray>_tray`` ->
``<tray>_imu``:

- ``<tray>_tray`` sits at the tray's hinge (B, K, Q) at mid-stroke (its mean position over a crank
  turn) with the deck's attitude. The trays move a few millimetres about it; their motion is on
  ``trays/<tray>/pose``. A static frame is what a viewer needs to place the tray and its sensor,
  and costs nothing at 1 kHz (a moving frame would be another 3 kHz of ``/tf``).
- ``<tray>_imu`` is the frame a rig's accelerometer names (``rig/<tray>/imu``), on the hinge,
  rotated by the sensor's mounting (its orientation in machine_frame).

Quaternions are (x, y, z, w), as in the messages.
"""

from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage

#: Crank angles the mid-stroke position is averaged over.
_TURN_SAMPLES = 360


@dataclass(frozen=True)
class StaticFrame:
    """One static transform: where ``child`` is in ``parent``."""

    parent: str
    child: str
    translation: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def tray_frame(tray: str) -> str:
    """Return the name of tray ``tray``'s frame (``upper_tray``)."""
    return f'{tray}_tray'


def imu_frame(tray: str) -> str:
    """Return the name of the frame of the accelerometer on tray ``tray`` (``upper_imu``)."""
    return f'{tray}_imu'


def deck_quaternion(deck_angle: float) -> tuple[float, float, float, float]:
    """Return (x, y, z, w) of a deck rising by ``deck_angle`` along +x in machine_frame.

    Rotating +x towards +z is a rotation about -y (right hand, z up).
    """
    return 0.0, -math.sin(deck_angle / 2.0), 0.0, math.cos(deck_angle / 2.0)


def quaternion_product(first, second) -> tuple[float, float, float, float]:
    """Return the rotation ``first`` then ``second`` in ``first``'s frame: first * second."""
    x1, y1, z1, w1 = (float(v) for v in first)
    x2, y2, z2, w2 = (float(v) for v in second)
    return (w1 * x2 + x1 * w2 + y1 * z2 - z1 * y2,
            w1 * y2 - x1 * z2 + y1 * w2 + z1 * x2,
            w1 * z2 + x1 * y2 - y1 * x2 + z1 * w2,
            w1 * w2 - x1 * x2 - y1 * y2 - z1 * z2)


def quaternion_inverse(rotation) -> tuple[float, float, float, float]:
    """Return the inverse of a unit quaternion (its conjugate)."""
    x, y, z, w = (float(v) for v in rotation)
    return -x, -y, -z, w


def mid_stroke(linkage: Linkage) -> dict[str, tuple[float, float]]:
    """Return each tray hinge's mean (x, z) over a crank turn [m]."""
    turn = linkage.solve(np.linspace(0.0, 2.0 * math.pi, _TURN_SAMPLES, endpoint=False), 0.0)
    means = {tray: turn.tray(tray).position.mean(axis=0) for tray in TRAYS}
    return {tray: (float(x), float(z)) for tray, (x, z) in means.items()}


def twin_frames(linkage: Linkage, frame_id: str = 'machine_frame',
                deck_angles: dict[str, float] | None = None,
                mountings: dict[str, object] | None = None) -> list[StaticFrame]:
    """Return the static frames of the trays, and of the accelerometers in ``mountings``.

    ``mountings`` maps a tray to its sensor's orientation in machine_frame (x, y, z, w); a tray
    without one gets no IMU frame (its sensor's frame is for whoever knows the mounting).
    """
    decks = deck_angles or {}
    frames = []
    for tray, (x, z) in mid_stroke(linkage).items():
        deck = deck_quaternion(decks.get(tray, 0.0))
        frames.append(StaticFrame(frame_id, tray_frame(tray), (x, 0.0, z), deck))
        if mountings and tray in mountings:
            relative = quaternion_product(quaternion_inverse(deck), mountings[tray])
            frames.append(StaticFrame(tray_frame(tray), imu_frame(tray), (0.0, 0.0, 0.0),
                                      relative))
    return frames
