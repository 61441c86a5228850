# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Comparing a recording with the model, window by window of it (memory stays flat).

Everything here works on arrays (stamps in int64 nanoseconds, SI values), so it needs neither
a bag nor a ROS graph, nor topic names: the caller hands each window over as a
:class:`RecordingWindow`. The parts, each doing one thing:

- :class:`CrankWindow` runs the recorded crank states through the kinematics node's own
  :class:`~shaker_twin.model.mechanism.crank_stream.CrankStream` (so the angular acceleration,
  and every
  recomputed output, is the node's own) and carries the last seconds of crank samples, with the
  model at them, from one window to the next;
- :class:`OutputComparison` matches the twin's recorded tray poses and accelerations to crank
  samples by their exact stamps; :class:`DriveComparison` does the same for the drive wrenches;
- :class:`MeasuredComparison` turns a rig's accelerometers into machine_frame accelerations
  (:mod:`~shaker_twin.model.rig.accelerometer`) and fits their first harmonic against the model's
  (:mod:`~shaker_twin.model.rig.harmonic`);
- :class:`Validation` feeds a window to each and gathers their reports.
"""

from dataclasses import dataclass, field
import math
from typing import NamedTuple

import numpy as np

from shaker_twin.model.drive.loads import DriveModel
from shaker_twin.model.mechanism.crank_stream import CrankStream, CrankStreamSettings, ESTIMATING
from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.rig.accelerometer import machine_acceleration, orientation_unknown
from shaker_twin.model.rig.harmonic import HarmonicFit


class Stamped(NamedTuple):
    """Recorded samples: stamps [ns] (N,) and their values (N, k)."""

    stamps: np.ndarray
    values: np.ndarray


@dataclass(frozen=True)
class AccelerometerSamples:
    """sensor_msgs/Imu samples: stamps [ns], specific force (N, 3), orientation (N, 4).

    ``orientation_covariance`` (N, 9): REP 145's -1 in its first element marks the
    orientation unknown.
    """

    stamps: np.ndarray
    specific_force: np.ndarray
    orientation: np.ndarray
    orientation_covariance: np.ndarray

    @property
    def orientation_unknown(self) -> bool:
        """Return whether every message marks its orientation as not provided."""
        return bool(len(self.stamps)) and orientation_unknown(self.orientation_covariance)


@dataclass
class RecordingWindow:
    """One window of a recording, by what each stream is (not by topic name).

    ``crank``: crank states, values (N, 2) of angle [rad] and speed [rad/s] (NaN where a
    message lacks one). ``tray_positions`` and ``tray_accelerations``: the twin's recorded tray
    outputs per tray, values (N, 3) in machine_frame. ``crank_wrenches`` and ``frame_wrenches``:
    the twin's drive wrenches, values (N, 6) force then torque. ``accelerometers``: a rig's, per
    tray.
    """

    crank: Stamped | None = None
    tray_positions: dict[str, Stamped] = field(default_factory=dict)
    tray_accelerations: dict[str, Stamped] = field(default_factory=dict)
    crank_wrenches: Stamped | None = None
    frame_wrenches: Stamped | None = None
    accelerometers: dict[str, AccelerometerSamples] = field(default_factory=dict)


@dataclass(frozen=True)
class CrankSamples:
    """Accepted crank samples: stamps [ns], angle [rad], speed [rad/s], acceleration [rad/s^2]."""

    stamps: np.ndarray
    angle: np.ndarray
    speed: np.ndarray
    acceleration: np.ndarray
    dropped: int

    def extended(self, later: 'CrankSamples') -> 'CrankSamples':
        """Return these samples followed by ``later`` ones (no drops counted)."""
        return CrankSamples(np.concatenate([self.stamps, later.stamps]),
                            np.concatenate([self.angle, later.angle]),
                            np.concatenate([self.speed, later.speed]),
                            np.concatenate([self.acceleration, later.acceleration]), 0)


class CrankReplay:
    """Recorded crank states through the kinematics node's own rules, block by block.

    Keeps the node's :class:`CrankStream` state between blocks, so the accepted samples and
    their epsilon do not depend on how the recording is cut into blocks; stamps stay integer
    nanoseconds, so they do not depend on where the recording starts either.
    """

    def __init__(self, settings: CrankStreamSettings = CrankStreamSettings()):
        self._stream = CrankStream.from_settings(settings)

    def accept(self, stamps: np.ndarray, position: np.ndarray, velocity: np.ndarray,
               has_velocity: np.ndarray | None = None) -> CrankSamples:
        """Return the accepted samples with phi, omega, epsilon; ``dropped`` counts the rest.

        ``position`` and ``velocity`` are the encoder's; ``has_velocity`` (default: all) says
        which samples have a velocity (the others are a position-only encoder's). The samples
        that only start a position-only speed estimate are not counted as dropped.
        """
        kept, values = [], []
        present = [True] * len(stamps) if has_velocity is None else has_velocity.tolist()
        estimating = 0
        for index, (stamp, phi, omega, has) in enumerate(zip(
                stamps.tolist(), position.tolist(), velocity.tolist(), present)):
            sample = self._stream.accept(stamp, phi, omega if has else None)
            if sample == ESTIMATING:
                estimating += 1
            elif not isinstance(sample, str):
                kept.append(index)
                values.append((sample.angle, sample.speed, sample.acceleration))
        at = np.asarray(kept, dtype=np.int64)
        columns = np.asarray(values, dtype=np.float64).reshape(-1, 3)
        return CrankSamples(stamps[at], columns[:, 0], columns[:, 1], columns[:, 2],
                            len(stamps) - len(at) - estimating)

    def accept_recorded(self, crank: Stamped) -> CrankSamples:
        """Return :meth:`accept` of a recording window's crank stream.

        Its values are (position, velocity, whether there is one) per sample, as
        :mod:`shaker_twin.bags.recording` makes them (two columns: every velocity present).
        """
        values = crank.values
        return self.accept(crank.stamps, values[:, 0], values[:, 1],
                           values[:, 2] > 0.5 if values.shape[1] > 2 else None)


def crank_samples(stamps: np.ndarray, position: np.ndarray, velocity: np.ndarray,
                  settings: CrankStreamSettings = CrankStreamSettings(),
                  has_velocity: np.ndarray | None = None) -> CrankSamples:
    """Return the samples the kinematics node would accept, with its phi, omega and epsilon."""
    return CrankReplay(settings).accept(stamps, position, velocity, has_velocity)


def match_stamps(reference: np.ndarray, stamps: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Return (indices into ``reference``, indices into ``stamps``) of equal stamps."""
    order = np.argsort(reference, kind='stable')
    at = np.searchsorted(reference[order], stamps)
    at = np.clip(at, 0, len(reference) - 1)
    found = reference[order][at] == stamps if len(reference) else np.zeros(len(stamps), bool)
    return order[at[found]], np.flatnonzero(found)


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


class GLevels:
    """Peak |x| and |z| accelerations and the deepest downward one [m/s^2], as they arrive."""

    def __init__(self) -> None:
        self.horizontal, self.vertical, self.downward = 0.0, 0.0, -math.inf

    def add(self, x: np.ndarray, z: np.ndarray) -> None:
        """Add accelerations along machine_frame x and z."""
        if len(x):
            self.horizontal = max(self.horizontal, float(np.max(np.abs(x))))
            self.vertical = max(self.vertical, float(np.max(np.abs(z))))
            self.downward = max(self.downward, float(np.max(-z)))

    def report(self) -> dict:
        """Return peak horizontal and vertical g and the throw number."""
        return {'peak_horizontal_g': self.horizontal / STANDARD_GRAVITY,
                'peak_vertical_g': self.vertical / STANDARD_GRAVITY,
                'throw_number': self.downward / STANDARD_GRAVITY}


class CrankWindow:
    """The accepted crank samples of the last ``carry`` seconds, with the model at them.

    Outputs and accelerometer samples are received after their crank sample (by seconds where a
    recorder lagged: 5 s was seen across three hosts over UDP), so each window's comparisons see
    the carried samples as well as the window's own.
    """

    def __init__(self, linkage: Linkage, trays: tuple[str, ...],
                 settings: CrankStreamSettings, carry: float, drive: DriveModel | None):
        self.linkage, self.trays, self.drive = linkage, trays, drive
        self.warm_up_ns = int(settings.window * 1e9)
        self._replay = CrankReplay(settings)
        self._carry_ns = int(carry * 1e9)
        #: the carried samples (None before the first accepted one)
        self.samples: CrankSamples | None = None
        #: tray -> model (position, velocity, acceleration), each (N, 2), at ``samples``
        self.motion: dict[str, tuple[np.ndarray, ...]] = {}
        #: (N, 4) crank torque, frame force x and z, frame moment at ``samples`` (with a drive)
        self.loads: np.ndarray | None = None
        self.count, self.dropped = 0, 0
        self.first_stamp: int | None = None
        self._speed_sum = 0.0
        #: the model's g-levels over every accepted sample, per tray
        self.model_levels = {tray: GLevels() for tray in trays}

    @property
    def frequency_hz(self) -> float:
        """Return the mean crank frequency of the accepted samples so far [Hz]."""
        return self._speed_sum / self.count / (2 * math.pi) if self.count else 0.0

    @property
    def newest_stamp(self) -> int:
        """Return the newest accepted crank stamp [ns] (only once a sample was accepted)."""
        assert self.samples is not None
        return int(self.samples.stamps[-1])

    def add(self, crank: Stamped | None) -> None:
        """Accept a window's crank states and compute the model at the accepted ones."""
        if crank is None:
            return
        block = self._replay.accept_recorded(crank)
        self.dropped += block.dropped
        if not len(block.stamps):
            return
        if self.first_stamp is None:
            self.first_stamp = int(block.stamps[0])
        self.count += len(block.stamps)
        self._speed_sum += float(np.sum(block.speed))
        motion = self.linkage.solve(block.angle, block.speed, block.acceleration)
        new_motion: dict[str, tuple[np.ndarray, ...]] = {}
        for tray in self.trays:
            at = motion.tray(tray)
            new_motion[tray] = (at.position, at.velocity, at.acceleration)
            self.model_levels[tray].add(at.acceleration[:, 0], at.acceleration[:, 1])
        new_loads = None
        if self.drive is not None:
            loads = self.drive.loads(block.angle, block.speed, block.acceleration)
            new_loads = np.column_stack([loads.crank_torque, loads.shaking_force,
                                         loads.shaking_moment])
        if self.samples is None:
            self.samples, self.motion, self.loads = block, new_motion, new_loads
            return
        self.samples = self.samples.extended(block)
        self.motion = {tray: tuple(np.concatenate([before, after]) for before, after in
                                   zip(self.motion[tray], new_motion[tray]))
                       for tray in self.trays}
        if self.loads is not None and new_loads is not None:
            self.loads = np.concatenate([self.loads, new_loads])

    def trim(self) -> None:
        """Keep only the last ``carry`` seconds, for the next window."""
        if self.samples is None:
            return
        keep = self.samples.stamps >= self.samples.stamps[-1] - self._carry_ns
        old = self.samples
        self.samples = CrankSamples(old.stamps[keep], old.angle[keep], old.speed[keep],
                                    old.acceleration[keep], 0)
        self.motion = {tray: tuple(array[keep] for array in self.motion[tray])
                       for tray in self.trays}
        if self.loads is not None:
            self.loads = self.loads[keep]


class LateSamples:
    """Samples of one stream stamped after the newest crank sample, held for the next window."""

    def __init__(self) -> None:
        self._held: Stamped | None = None

    def split(self, samples: Stamped, newest: int) -> Stamped:
        """Return the held and new samples up to ``newest`` [ns]; hold the later ones."""
        if self._held is not None:
            samples = Stamped(np.concatenate([self._held.stamps, samples.stamps]),
                              np.concatenate([self._held.values, samples.values]))
        later = samples.stamps > newest
        self._held = Stamped(samples.stamps[later], samples.values[later]) \
            if np.any(later) else None
        return Stamped(samples.stamps[~later], samples.values[~later])

    def release(self) -> int:
        """Forget the held samples (the recording ended); return how many there were."""
        count = 0 if self._held is None else len(self._held.stamps)
        self._held = None
        return count


class StampMatch:
    """One figure compared at exact stamps: matched, unmatched and outside counts, largest error.

    What is stamped within the warm-up (the node's epsilon fit was still filling) or after the
    last crank sample is counted as outside, what matches no crank sample as unmatched.
    """

    def __init__(self) -> None:
        self.matched, self.unmatched, self.outside = 0, 0, 0
        self.largest: float | None = None

    def add(self, crank: CrankWindow, samples: Stamped, expected: np.ndarray,
            count: bool = True) -> None:
        """Compare ``samples`` with ``expected`` (one row per carried crank sample).

        ``count`` False: the same messages as another figure's, so only the largest error is
        kept.
        """
        assert crank.samples is not None and crank.first_stamp is not None
        early = samples.stamps < crank.first_stamp + crank.warm_up_ns
        stamps, values = samples.stamps[~early], samples.values[~early]
        model_index, recorded_index = match_stamps(crank.samples.stamps, stamps)
        error = np.abs(values[recorded_index] - expected[model_index])
        if count:
            self.outside += int(np.count_nonzero(early))
            self.matched += int(len(recorded_index))
            self.unmatched += int(len(stamps) - len(recorded_index))
        if error.size:
            self.largest = max(self.largest or 0.0, float(error.max()))

    def counts(self, prefix: str) -> dict:
        """Return the counts under ``<prefix>_matched`` and so on."""
        return {f'{prefix}_matched': self.matched, f'{prefix}_unmatched': self.unmatched,
                f'{prefix}_outside': self.outside}


class _Compared:
    """One recorded stream against the model: its late samples and its figure."""

    def __init__(self) -> None:
        self.late = LateSamples()
        self.match = StampMatch()

    def on_time(self, crank: CrankWindow, samples: Stamped) -> Stamped:
        """Return the held and new samples up to the newest crank sample; hold the rest."""
        return self.late.split(samples, crank.newest_stamp)

    def settle(self) -> None:
        self.match.outside += self.late.release()


class OutputComparison:
    """The twin's recorded tray positions and accelerations against the recomputed model."""

    #: (figure, the model's motion index, the report's unit)
    FIGURES = (('position', 0, 'm'), ('acceleration', 2, 'mps2'))

    def __init__(self, trays: tuple[str, ...]):
        self.trays = trays
        self._compared: dict[tuple[str, str], _Compared] = {}
        #: the recorded g-levels, per tray with recorded accelerations
        self.levels: dict[str, GLevels] = {}

    def add(self, crank: CrankWindow, window: RecordingWindow) -> None:
        """Compare the window's recorded outputs (the carried crank samples must exist)."""
        for figure, motion_index, _ in self.FIGURES:
            streams = window.tray_positions if figure == 'position' else \
                window.tray_accelerations
            for tray in self.trays:
                if tray not in streams:
                    continue
                compared = self._compared.setdefault((tray, figure), _Compared())
                samples = compared.on_time(crank, streams[tray])
                if figure == 'acceleration' and len(samples.stamps):
                    self.levels.setdefault(tray, GLevels()).add(samples.values[:, 0],
                                                                samples.values[:, 2])
                model = crank.motion[tray][motion_index]
                # machine_frame x and z: the recorded y is compared with 0
                expected = np.column_stack([model[:, 0], np.zeros(len(model)), model[:, 1]])
                compared.match.add(crank, samples, expected)

    def report(self, tray: str) -> dict:
        """Return the tray's counts and largest errors (empty: no outputs were recorded)."""
        report = {}
        for figure, _, unit in self.FIGURES:
            compared = self._compared.get((tray, figure))
            if compared is not None:
                compared.settle()
                report.update(compared.match.counts(figure))
                report[f'max_{figure}_error_{unit}'] = compared.match.largest
        return report


class DriveComparison:
    """The twin's recorded drive wrenches against the loads recomputed with the drive model.

    The wrenches as the kinematics node publishes them: force (x, 0, z), a planar moment as -y;
    the crank wrench carries no force.
    """

    def __init__(self) -> None:
        self._crank_torque: _Compared | None = None
        self._frame: _Compared | None = None
        self._frame_moment = StampMatch()

    def add(self, crank: CrankWindow, window: RecordingWindow) -> None:
        """Compare the window's recorded wrenches (the carried crank samples must exist)."""
        loads = crank.loads
        assert loads is not None
        zeros = np.zeros(len(loads))
        if window.crank_wrenches is not None:
            self._crank_torque = self._crank_torque or _Compared()
            samples = self._crank_torque.on_time(crank, window.crank_wrenches)
            expected = np.column_stack([zeros, zeros, zeros, zeros, -loads[:, 0], zeros])
            self._crank_torque.match.add(crank, samples, expected)
        if window.frame_wrenches is not None:
            self._frame = self._frame or _Compared()
            samples = self._frame.on_time(crank, window.frame_wrenches)
            self._frame.match.add(crank, Stamped(samples.stamps, samples.values[:, :3]),
                                  np.column_stack([loads[:, 1], zeros, loads[:, 2]]))
            self._frame_moment.add(crank, Stamped(samples.stamps, samples.values[:, 3:]),
                                   np.column_stack([zeros, -loads[:, 3], zeros]), count=False)

    def report(self) -> dict | None:
        """Return counts and largest errors (None: no drive wrench was recorded).

        ``crank_torque_*`` counts the crank wrenches matched, unmatched and outside, with the
        largest torque error [N m]; ``frame_*`` the frame wrenches, with the largest force
        component error [N] and moment error [N m].
        """
        if self._crank_torque is None and self._frame is None:
            return None
        report: dict = {}
        if self._crank_torque is not None:
            self._crank_torque.settle()
            report.update(self._crank_torque.match.counts('crank_torque'))
            report['max_crank_torque_error_nm'] = self._crank_torque.match.largest
        if self._frame is not None:
            self._frame.settle()
            report.update(self._frame.match.counts('frame'))
            report['max_frame_force_error_n'] = self._frame.match.largest
            report['max_frame_moment_error_nm'] = self._frame_moment.largest
        return report


class MeasuredComparison:
    """A rig's accelerometers against the model: the first harmonic, per tray.

    ``mountings`` maps a tray to the (x, y, z, w) orientation of its accelerometer in
    machine_frame, used where the messages mark theirs unknown.
    """

    def __init__(self, linkage: Linkage, trays: tuple[str, ...],
                 mountings: dict[str, np.ndarray]):
        self.linkage, self.trays, self.mountings = linkage, trays, mountings
        self._late = {tray: LateSamples() for tray in trays}
        self._fits = {tray: HarmonicFit() for tray in trays}
        self.orientation_from: dict[str, str] = {}

    def without_mounting(self, window: RecordingWindow) -> list[str]:
        """Return the trays whose accelerometer marks its orientation unknown, with no mounting."""
        return [tray for tray in self.trays if tray in window.accelerometers
                and window.accelerometers[tray].orientation_unknown
                and tray not in self.mountings]

    def add(self, crank: CrankWindow, window: RecordingWindow) -> dict:
        """Fit the window's accelerometer samples; return the overlays for the plots.

        The overlays map a tray to (seconds since the first crank sample, model (N, 2),
        measured (N, 3) accelerations). Raises ValueError naming the trays of
        :meth:`without_mounting`.
        """
        assert crank.samples is not None and crank.first_stamp is not None
        missing = self.without_mounting(window)
        if missing:
            raise ValueError(f'the accelerometers of the {", ".join(missing)} trays mark their '
                             'orientation unknown and no mounting was given')
        overlays = {}
        for tray in self.trays:
            imu = window.accelerometers.get(tray)
            if imu is None or not len(imu.stamps):
                continue
            if imu.orientation_unknown:
                orientation = self.mountings[tray]
                self.orientation_from[tray] = 'mounting'
            else:
                orientation = imu.orientation
                self.orientation_from[tray] = 'message'
            measured = machine_acceleration(imu.specific_force, orientation)
            samples = self._late[tray].split(Stamped(imu.stamps, measured), crank.newest_stamp)
            usable = samples.stamps >= crank.samples.stamps[0]
            stamps, measured = samples.stamps[usable], samples.values[usable]
            if not len(stamps):
                continue
            inside, angle, model = model_at(self.linkage, tray, crank.samples, stamps)
            speed = crank_at(crank.samples, stamps[inside])[1]
            self._fits[tray].add(angle, speed, model, measured[inside])
            overlays[tray] = ((stamps[inside] - crank.first_stamp) * 1e-9, model,
                              measured[inside])
        return overlays

    def report(self, tray: str) -> dict | None:
        """Return the tray's fit and where its orientation came from (None: no samples)."""
        if tray not in self.orientation_from:
            return None
        return {**self._fits[tray].result(), 'orientation_from': self.orientation_from[tray]}


class Validation:
    """The whole comparison of a recording, fed window by window of it (memory stays flat).

    :meth:`report` gives the same figures as one pass over the whole recording would.
    ``drive`` recomputes the loads, for the recorded drive wrenches (None: not compared).
    """

    def __init__(self, linkage: Linkage, trays, settings: CrankStreamSettings =
                 CrankStreamSettings(), carry: float = 10.0, drive: DriveModel | None = None,
                 mountings: dict[str, np.ndarray] | None = None):
        self.trays = tuple(trays)
        self.crank = CrankWindow(linkage, self.trays, settings, carry, drive)
        self.outputs = OutputComparison(self.trays)
        self.drive = DriveComparison() if drive is not None else None
        self.measured = MeasuredComparison(linkage, self.trays, mountings or {})
        #: (seconds, (position, velocity, acceleration) per tray, overlays) of the last window,
        #: for the plots
        self.last_window: tuple | None = None

    @property
    def crank_count(self) -> int:
        """Return how many crank samples were accepted."""
        return self.crank.count

    @property
    def dropped(self) -> int:
        """Return how many crank samples the kinematics node's rules dropped."""
        return self.crank.dropped

    @property
    def crank_frequency_hz(self) -> float:
        """Return the mean crank frequency of the accepted samples so far [Hz]."""
        return self.crank.frequency_hz

    def add(self, window: RecordingWindow) -> None:
        """Add one window of the recording."""
        self.crank.add(window.crank)
        if self.crank.samples is None:
            return
        self.outputs.add(self.crank, window)
        overlays = self.measured.add(self.crank, window)
        if self.drive is not None:
            self.drive.add(self.crank, window)
        assert self.crank.first_stamp is not None
        seconds = (self.crank.samples.stamps - self.crank.first_stamp) * 1e-9
        self.last_window = (seconds, dict(self.crank.motion), overlays)
        self.crank.trim()

    def drive_report(self) -> dict | None:
        """Return the drive wrenches' figures (None: none recorded or no drive model)."""
        return self.drive.report() if self.drive is not None else None

    def report(self) -> dict:
        """Return the per-tray figures: ``model``, ``measured``, ``g_levels``."""
        trays = {}
        for tray in self.trays:
            entry = {}
            model = self.outputs.report(tray)
            if model:
                entry['model'] = model
            measured = self.measured.report(tray)
            if measured is not None:
                entry['measured'] = measured
            if entry:
                levels = self.outputs.levels.get(tray, self.crank.model_levels[tray])
                entry['g_levels'] = levels.report()
                trays[tray] = entry
        return trays
