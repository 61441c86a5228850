# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Comparing recordings with the model: the twin's own outputs, and a rig's accelerometers.

Everything here works on arrays (stamps in int64 nanoseconds, SI values), so it needs neither
a bag nor a ROS graph:

- :func:`crank_samples` runs the recorded crank states through the same
  :class:`~shaker_twin.model.crank_stream.CrankStream` the kinematics node uses, so the angular
  acceleration, and therefore every recomputed output, is the node's own;
- :class:`Validation` matches recorded tray outputs (and, given a drive model, the recorded
  drive wrenches) to crank samples by their exact stamps, window by window of a recording, so
  memory stays flat;
- :func:`machine_acceleration` turns accelerometer readings into tray accelerations in
  machine_frame, honouring REP 145: an accelerometer measures specific force, so at rest it
  reads +g0 along the sensor's up axis;
- :class:`HarmonicFit` fits the first harmonic at the crank frequency, using the crank angle
  itself as the phase reference (so slow speed changes do not smear it), block by block, and
  returns the amplitude ratios, the lag and the RMS error.
"""

from dataclasses import dataclass
import math

import numpy as np

from shaker_twin.model.crank_stream import CrankStream, CrankStreamSettings
from shaker_twin.model.figures import STANDARD_GRAVITY
from shaker_twin.model.kinematics import Linkage
from shaker_twin.model.loads import DriveModel


@dataclass(frozen=True)
class CrankSamples:
    """Accepted crank samples: stamps [ns], angle [rad], speed [rad/s], acceleration [rad/s^2]."""

    stamps: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray
    dropped: int


class CrankReplay:
    """Recorded crank states through the kinematics node's own rules, block by block.

    Keeps the node's :class:`CrankStream` state between blocks, so the accepted samples and
    their epsilon do not depend on how the recording is cut into blocks; stamps stay integer
    nanoseconds, so they do not depend on where the recording starts either.
    """

    def __init__(self, settings: CrankStreamSettings = CrankStreamSettings()):
        self._stream = CrankStream.from_settings(settings)

    def accept(self, stamps: np.ndarray, angle: np.ndarray, speed: np.ndarray) -> CrankSamples:
        """Return the block's accepted samples with their epsilon; ``dropped`` counts the rest."""
        kept, epsilon = [], []
        for index, (stamp, phi, omega) in enumerate(zip(stamps.tolist(), angle.tolist(),
                                                        speed.tolist())):
            sample = self._stream.accept(stamp, phi, omega)
            if not isinstance(sample, str):
                kept.append(index)
                epsilon.append(sample.acceleration)
        kept = np.asarray(kept, dtype=np.int64)
        return CrankSamples(stamps[kept], angle[kept], speed[kept],
                            np.asarray(epsilon, dtype=np.float64), len(stamps) - len(kept))


def crank_samples(stamps: np.ndarray, angle: np.ndarray, speed: np.ndarray,
                  settings: CrankStreamSettings = CrankStreamSettings()) -> CrankSamples:
    """Return the samples the kinematics node would accept, with its epsilon estimate."""
    return CrankReplay(settings).accept(stamps, angle, speed)


def match_stamps(reference: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (indices into ``reference``, indices into ``stamps``) of equal stamps."""
    order = np.argsort(reference, kind='stable')
    at = np.searchsorted(reference[order], stamps)
    at = np.clip(at, 0, len(reference) - 1)
    found = reference[order][at] == stamps if len(reference) else np.zeros(len(stamps), bool)
    return order[at[found]], np.flatnonzero(found)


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


def orientation_unknown(imu: dict) -> bool:
    """Return whether decoded Imu messages mark their orientation as not provided.

    sensor_msgs/Imu (REP 145): orientation_covariance[0] = -1 means no orientation estimate.
    """
    return bool(np.all(imu['orientation_covariance'][:, 0] == -1.0))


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


def model_at(linkage: Linkage, tray: str, crank: CrankSamples,
             stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return the tray's model acceleration at ``stamps``, the crank interpolated there.

    Returns (which stamps lie inside the crank recording, the crank angle at those, the model
    acceleration (N, 2) at those).
    """
    inside = (stamps >= crank.stamps[0]) & (stamps <= crank.stamps[-1])
    angle, speed, acceleration = crank_at(crank, stamps[inside])
    return inside, angle, linkage.solve(angle, speed, acceleration).tray(tray).acceleration


class HarmonicFit:
    """The first-harmonic comparison, accumulated sample block by sample block.

    Least squares on the basis (1, cos phi, sin phi) through its normal equations, so blocks of
    a long recording can be added one at a time and the result is the fit over all of them.
    """

    def __init__(self):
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
        if self.count < 10:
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


class Validation:
    """The whole comparison of a recording, fed window by window of it (memory stays flat).

    Carries across windows what the next one needs: the crank stream's state, the last
    ``carry`` seconds of crank samples with the model at them (outputs and accelerometer samples
    arrive after their crank sample), and outputs or accelerometer samples stamped after the
    newest crank sample so far. :meth:`report` gives the same figures as one pass over the
    whole recording would.
    """

    def __init__(self, linkage: Linkage, trays,
                 settings: CrankStreamSettings = CrankStreamSettings(), carry: float = 10.0,
                 drive: DriveModel | None = None):
        self.linkage, self.trays, self.warm_up = linkage, tuple(trays), settings.window
        #: recomputes the drive loads, for the recorded drive wrenches (None: not compared)
        self.drive = drive
        self._replay = CrankReplay(settings)
        # outputs are received after their crank sample, by seconds where a recorder lagged
        # (5 s was seen across three hosts over UDP): 10 s of crank samples is 10,000 at 1 kHz
        self._carry_ns = int(carry * 1e9)
        self._crank = None        # stamps, angle, speed, acceleration of the carried samples
        self._motion = {}         # tray -> (position, velocity, acceleration), each (N, 2)
        self._loads = None        # (N, 4) crank torque, frame force x and z, frame moment
        self.crank_count, self.dropped, self._speed_sum = 0, 0, 0.0
        self.first_stamp = None
        self._errors = {tray: {} for tray in self.trays}
        self._drive_errors = {}
        self._pending = {}
        # peak |x|, |z| and downward z: from recorded outputs where the bag has them
        self._levels = {tray: [0.0, 0.0, -math.inf] for tray in self.trays}
        self._model_levels = {tray: [0.0, 0.0, -math.inf] for tray in self.trays}
        self._level_source = {}
        self._fits = {tray: HarmonicFit() for tray in self.trays}
        self._orientation_from: dict[str, str] = {}
        #: (seconds, (position, velocity, acceleration) per tray, overlays) of the last window,
        #: for the plots
        self.last_window = None

    @property
    def crank_frequency_hz(self) -> float:
        """Return the mean crank frequency of the accepted samples so far [Hz]."""
        return self._speed_sum / self.crank_count / (2 * math.pi) if self.crank_count else 0.0

    def add(self, data: dict, orientations: dict) -> None:
        """Add one window: arrays per relative topic (as Bag.read_windows yields them).

        ``orientations`` maps a tray to the quaternion to use for its accelerometer when the
        messages mark theirs unknown.
        """
        raw = data.get('crank/joint_state')
        block = self._replay.accept(raw['stamps'], raw['position'], raw['velocity']) if raw \
            else None
        if block is not None:
            self.dropped += block.dropped
        if block is not None and len(block.stamps):
            new_stamps = block.stamps
            new = np.column_stack([block.stamps, block.angle, block.speed, block.acceleration])
            self.first_stamp = self.first_stamp if self.first_stamp is not None \
                else int(new_stamps[0])
            self.crank_count += len(new_stamps)
            self._speed_sum += float(np.sum(new[:, 2]))
            motion = self.linkage.solve(new[:, 1], new[:, 2], new[:, 3])
            new_motion = {tray: (motion.tray(tray).position, motion.tray(tray).velocity,
                                 motion.tray(tray).acceleration) for tray in self.trays}
            for tray in self.trays:
                acceleration = new_motion[tray][2]
                self._note_levels(self._model_levels[tray], acceleration[:, 0],
                                  acceleration[:, 1])
            new_loads = self._drive_loads(new) if self.drive is not None else None
            if self._crank is None:
                self._crank_stamps, self._crank = new_stamps, new[:, 1:]
                self._motion, self._loads = new_motion, new_loads
            else:
                self._crank_stamps = np.concatenate([self._crank_stamps, new_stamps])
                self._crank = np.concatenate([self._crank, new[:, 1:]])
                self._motion = {tray: tuple(np.concatenate([old, fresh]) for old, fresh in
                                            zip(self._motion[tray], new_motion[tray]))
                                for tray in self.trays}
                if new_loads is not None:
                    self._loads = np.concatenate([self._loads, new_loads])
        if self._crank is None:
            return
        crank = CrankSamples(self._crank_stamps, self._crank[:, 0], self._crank[:, 1],
                             self._crank[:, 2], 0)
        overlays = {}
        for tray in self.trays:
            for kind, field, index in (('pose', 'position', 0), ('accel', 'linear', 2)):
                self._compare_outputs(tray, kind, data.get(f'trays/{tray}/{kind}'), field,
                                      index, crank)
            imu = data.get(f'rig/{tray}/imu')
            if imu is not None and len(imu['stamps']):
                unknown = orientation_unknown(imu)
                measured = machine_acceleration(
                    imu['linear_acceleration'],
                    orientations[tray] if unknown else imu['orientation'])
                self._orientation_from[tray] = 'mounting' if unknown else 'message'
                overlay = self._compare_imu(tray, imu['stamps'], measured, crank)
                if overlay is not None:
                    overlays[tray] = overlay
        if self.drive is not None:
            self._compare_drive(data, crank)
        seconds = (self._crank_stamps - self.first_stamp) * 1e-9
        self.last_window = (seconds, {tray: self._motion[tray] for tray in self.trays},
                            overlays)
        # keep the last `carry` seconds for the next window
        keep = self._crank_stamps >= self._crank_stamps[-1] - self._carry_ns
        self._crank_stamps, self._crank = self._crank_stamps[keep], self._crank[keep]
        self._motion = {tray: tuple(array[keep] for array in self._motion[tray])
                        for tray in self.trays}
        if self._loads is not None:
            self._loads = self._loads[keep]

    def _drive_loads(self, crank: np.ndarray) -> np.ndarray:
        """Return the (N, 4) drive loads at crank samples (stamp, angle, speed, acceleration)."""
        loads = self.drive.loads(crank[:, 1], crank[:, 2], crank[:, 3])
        return np.column_stack([loads.crank_torque, loads.shaking_force,
                                loads.shaking_moment])

    def _split_pending(self, key, stamps, values, newest):
        pending = self._pending.pop(key, None)
        if pending is not None:
            stamps, values = np.concatenate([pending[0], stamps]), np.concatenate([pending[1],
                                                                                   values])
        later = stamps > newest
        if np.any(later):
            self._pending[key] = (stamps[later], values[later])
        return stamps[~later], values[~later]

    def _compare_outputs(self, tray, kind, arrays, field, motion_index, crank) -> None:
        if arrays is None:
            return
        stamps, values = self._split_pending((tray, kind), arrays['stamps'], arrays[field],
                                             int(crank.stamps[-1]))
        if kind == 'accel' and len(values):
            self._note_levels(self._levels[tray], values[:, 0], values[:, 2])
            self._level_source[tray] = 'recorded'
        model = self._motion[tray][motion_index]
        # machine_frame x and z: the recorded y is compared with 0
        expected = np.column_stack([model[:, 0], np.zeros(len(model)), model[:, 1]])
        self._match(self._errors[tray], 'position' if kind == 'pose' else 'acceleration',
                    stamps, values, expected, crank)

    def _compare_drive(self, data: dict, crank: CrankSamples) -> None:
        # the wrenches as the kinematics node publishes them: force (x, 0, z), a planar
        # moment as -y; the crank wrench carries no force
        loads = self._loads
        zeros = np.zeros(len(loads))
        for topic, columns in (('drive/crank_wrench', (zeros, zeros, zeros, zeros, -loads[:, 0],
                                                       zeros)),
                               ('drive/frame_wrench', (loads[:, 1], zeros, loads[:, 2], zeros,
                                                       -loads[:, 3], zeros))):
            arrays = data.get(topic)
            if arrays is None:
                continue
            stamps, values = self._split_pending(('drive', topic), arrays['stamps'],
                                                 np.hstack([arrays['force'], arrays['torque']]),
                                                 int(crank.stamps[-1]))
            expected = np.column_stack(columns)
            if topic == 'drive/crank_wrench':
                self._match(self._drive_errors, 'crank_torque', stamps, values, expected,
                            crank)
            else:
                self._match(self._drive_errors, 'frame_force', stamps, values[:, :3],
                            expected[:, :3], crank)
                self._match(self._drive_errors, 'frame_moment', stamps, values[:, 3:],
                            expected[:, 3:], crank, count=False)

    def _match(self, table: dict, name: str, stamps, values, expected, crank,
               count: bool = True) -> None:
        """Compare recorded ``values`` with ``expected`` (one row per carried crank sample).

        Matched by exact stamp; what is stamped within the warm-up (the node's ε fit was still
        filling) is counted as outside, what matches no crank sample as unmatched. ``count``
        False: the same messages as another figure's, so only the largest error is kept.
        """
        errors = table.setdefault(name, {'matched': 0, 'unmatched': 0, 'outside': 0,
                                         'max': None})
        early = stamps < self.first_stamp + int(self.warm_up * 1e9)
        stamps, values = stamps[~early], values[~early]
        model_index, recorded_index = match_stamps(crank.stamps, stamps)
        error = np.abs(values[recorded_index] - expected[model_index])
        if count:
            errors['outside'] += int(np.count_nonzero(early))
            errors['matched'] += int(len(recorded_index))
            errors['unmatched'] += int(len(stamps) - len(recorded_index))
        if error.size:
            errors['max'] = max(errors['max'] or 0.0, float(error.max()))

    def _compare_imu(self, tray, stamps, measured, crank):
        stamps, measured = self._split_pending((tray, 'imu'), stamps, measured,
                                               int(crank.stamps[-1]))
        usable = stamps >= crank.stamps[0]
        stamps, measured = stamps[usable], measured[usable]
        if not len(stamps):
            return None
        inside, angle, model = model_at(self.linkage, tray, crank, stamps)
        self._fits[tray].add(angle, crank_at(crank, stamps[inside])[1], model,
                             measured[inside])
        return ((stamps[inside] - self.first_stamp) * 1e-9, model, measured[inside])

    @staticmethod
    def _note_levels(levels, x, z) -> None:
        levels[0] = max(levels[0], float(np.max(np.abs(x))))
        levels[1] = max(levels[1], float(np.max(np.abs(z))))
        levels[2] = max(levels[2], float(np.max(-z)))

    def _settle_pending(self) -> None:
        # outputs stamped after the last crank sample match none: counted as outside, once
        for (owner, kind), (stamps, _) in self._pending.items():
            if owner == 'drive':
                name = 'crank_torque' if kind == 'drive/crank_wrench' else 'frame_force'
                self._drive_errors[name]['outside'] += len(stamps)
            elif kind != 'imu':
                name = 'position' if kind == 'pose' else 'acceleration'
                self._errors[owner][name]['outside'] += len(stamps)
        self._pending = {key: value for key, value in self._pending.items() if key[1] == 'imu'}

    def drive_report(self) -> dict | None:
        """Return the recorded drive wrenches against the recomputed loads (None: none seen).

        ``crank_torque_*`` counts the crank wrenches matched, unmatched and outside, with the
        largest torque error [N m]; ``frame_*`` the frame wrenches, with the largest force
        component error [N] and moment error [N m].
        """
        self._settle_pending()
        if not self._drive_errors:
            return None
        report = {}
        # (key prefix, the figure whose counts these are, the figures with their units)
        groups = (('crank_torque', 'crank_torque', [('crank_torque', 'nm')]),
                  ('frame', 'frame_force', [('frame_force', 'n'), ('frame_moment', 'nm')]))
        for prefix, counted, figures in groups:
            counts = self._drive_errors.get(counted)
            if counts is None:
                continue
            report.update({f'{prefix}_matched': counts['matched'],
                           f'{prefix}_unmatched': counts['unmatched'],
                           f'{prefix}_outside': counts['outside']})
            for figure, unit in figures:
                report[f'max_{figure}_error_{unit}'] = self._drive_errors[figure]['max']
        return report

    def report(self) -> dict:
        """Return the per-tray figures: ``model``, ``measured``, ``g_levels``."""
        self._settle_pending()
        trays = {}
        for tray in self.trays:
            entry = {}
            errors = self._errors[tray]
            if errors:
                entry['model'] = {}
                for name, unit in (('position', 'm'), ('acceleration', 'mps2')):
                    if name in errors:
                        figures = errors[name]
                        entry['model'].update({
                            f'{name}_matched': figures['matched'],
                            f'{name}_unmatched': figures['unmatched'],
                            f'{name}_outside': figures['outside'],
                            f'max_{name}_error_{unit}': figures['max']})
            if tray in self._orientation_from:
                entry['measured'] = {**self._fits[tray].result(),
                                     'orientation_from': self._orientation_from[tray]}
            if entry:
                x, z, down = self._levels[tray] if self._level_source.get(tray) == 'recorded' \
                    else self._model_levels[tray]
                entry['g_levels'] = {'peak_horizontal_g': x / STANDARD_GRAVITY,
                                     'peak_vertical_g': z / STANDARD_GRAVITY,
                                     'throw_number': down / STANDARD_GRAVITY}
                trays[tray] = entry
        return trays
