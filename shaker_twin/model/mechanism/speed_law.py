# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The simulated drive: crank frequency ramps and sweeps, with the exact angle they integrate to.

A :class:`DriveProfile` is a chain of segments, each taking the crank frequency from one value to
another over a duration: a *ramp* along half a cosine (speed and angular acceleration both
continuous, the acceleration zero at both ends), or a *sweep* along a straight line (a linear
chirp for run-up tests). After the last segment the frequency holds. The crank angle is the
integral of the speed in closed form, so it stays continuous through every change and does not
drift with the caller's timing; it is not wrapped (it grows by 2 pi a turn).
"""

from dataclasses import dataclass
import math

from shaker_twin.model.schema import ParameterSpec

#: Highest crank frequency the drive accepts [Hz]; the paper runs at 10 Hz, and above this the
#: twin's tray accelerations (about 2.9 g horizontal at 10 Hz, growing as f**2) leave any
#: plausible design.
MAX_FREQUENCY_HZ = 50.0
RAMP, SWEEP = 'ramp', 'sweep'

#: The crank driver's parameters.
DRIVE_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('frequency_hz', 10.0, 'Hz', 'crank frequency to run at; a change is reached '
                  'by a ramp over ramp_time_s', minimum=0.0, maximum=MAX_FREQUENCY_HZ,
                  read_only=False),
    ParameterSpec('ramp_time_s', 2.0, 's', 'duration of the half-cosine ramp to a new '
                  'frequency (also from rest at start)', minimum=0.0, maximum=600.0,
                  read_only=False),
    ParameterSpec('publish_rate_hz', 1000.0, 'Hz', 'rate of crank/joint_state samples',
                  minimum=1.0, maximum=20000.0),
    ParameterSpec('sweep.start_hz', 0.0, 'Hz', 'run-up sweep: frequency it starts from (the '
                  'drive ramps there first)', minimum=0.0, maximum=MAX_FREQUENCY_HZ),
    ParameterSpec('sweep.stop_hz', 0.0, 'Hz', 'run-up sweep: frequency it ends and holds at',
                  minimum=0.0, maximum=MAX_FREQUENCY_HZ),
    ParameterSpec('sweep.duration_s', 0.0, 's', 'run-up sweep: its duration; 0 runs at '
                  'frequency_hz instead', minimum=0.0, maximum=86400.0),
    ParameterSpec('hold', False, '', 'while true the drive stays at rest and publishes '
                  'nothing; on release it starts from rest (bringup --record releases it once '
                  'the recorder hears every topic)', read_only=False),
)


@dataclass(frozen=True)
class Segment:
    """Frequency from ``start_hz`` to ``stop_hz`` over ``duration`` s from ``start_time`` s."""

    start_time: float
    duration: float
    start_hz: float
    stop_hz: float
    shape: str = RAMP
    start_angle: float = 0.0

    @property
    def end_time(self) -> float:
        """Return the time the segment ends [s]."""
        return self.start_time + self.duration

    def _progress(self, time: float) -> float:
        if self.duration <= 0.0:
            return 1.0
        return min(max((time - self.start_time) / self.duration, 0.0), 1.0)

    def frequency(self, time: float) -> float:
        """Return the crank frequency at ``time`` [Hz]."""
        s = self._progress(time)
        shape = 0.5 * (1.0 - math.cos(math.pi * s)) if self.shape == RAMP else s
        return self.start_hz + (self.stop_hz - self.start_hz) * shape

    def angular_acceleration(self, time: float) -> float:
        """Return d(omega)/dt at ``time`` [rad/s^2]."""
        if self.duration <= 0.0 or not self.start_time <= time <= self.end_time:
            return 0.0
        rate = 2.0 * math.pi * (self.stop_hz - self.start_hz) / self.duration
        if self.shape == RAMP:
            return rate * 0.5 * math.pi * math.sin(math.pi * self._progress(time))
        return rate

    def _cycles(self, elapsed: float) -> float:
        # the turns made ``elapsed`` s (0..duration) into the segment
        span = self.stop_hz - self.start_hz
        if self.duration <= 0.0:
            return 0.0
        if self.shape == RAMP:
            return self.start_hz * elapsed + 0.5 * span * (
                elapsed - self.duration / math.pi * math.sin(math.pi * elapsed / self.duration))
        return self.start_hz * elapsed + 0.5 * span * elapsed * elapsed / self.duration

    def angle(self, time: float) -> float:
        """Return the crank angle at ``time`` [rad]: the exact integral of 2 pi f."""
        cycles = self._cycles(min(max(time - self.start_time, 0.0), self.duration))
        hold = max(time - self.end_time, 0.0) * self.stop_hz
        return self.start_angle + 2.0 * math.pi * (cycles + hold)

    def holding(self) -> tuple[float, float, float, float]:
        """Return (end time [s], turns by then, start angle [rad], frequency [Hz]) of the hold.

        After ``end_time`` the frequency holds: :meth:`DriveProfile.angle_and_speed` adds the
        held turns to these, the same arithmetic as :meth:`angle`, so the same bits.
        """
        return self.end_time, self._cycles(self.duration), self.start_angle, self.stop_hz


class DriveProfile:
    """The crank's speed law over time: start at rest, then ramps and sweeps on request."""

    def __init__(self, start_time: float = 0.0, start_angle: float = 0.0):
        self._segment = Segment(start_time, 0.0, 0.0, 0.0, RAMP, start_angle)
        self._holding = self._segment.holding()

    @property
    def segment(self) -> Segment:
        """Return the segment in force (the last one requested)."""
        return self._segment

    def _start(self, time: float, duration: float, stop_hz: float, shape: str,
               start_hz: float | None = None) -> None:
        for name, value in (('frequency', stop_hz), ('duration', duration)):
            if not math.isfinite(value) or value < 0.0:
                raise ValueError(f'{name} must be a finite, non-negative number, got {value!r}')
        if stop_hz > MAX_FREQUENCY_HZ:
            raise ValueError(f'frequency {stop_hz:g} Hz is above the maximum of '
                             f'{MAX_FREQUENCY_HZ:g} Hz')
        current = self.frequency(time) if start_hz is None else start_hz
        self._segment = Segment(time, duration, current, stop_hz, shape, self.angle(time))
        self._holding = self._segment.holding()

    def ramp_to(self, time: float, frequency_hz: float, ramp_time: float) -> None:
        """From ``time`` on, ramp smoothly from the present frequency to ``frequency_hz``."""
        self._start(time, ramp_time, frequency_hz, RAMP)

    def sweep(self, time: float, start_hz: float, stop_hz: float, duration: float) -> None:
        """From ``time`` on, sweep linearly from ``start_hz`` to ``stop_hz`` in ``duration``.

        The frequency jumps to ``start_hz``; ramp there first for a smooth start.
        """
        if not math.isfinite(start_hz) or not 0.0 <= start_hz <= MAX_FREQUENCY_HZ:
            raise ValueError(f'sweep start {start_hz!r} Hz is outside 0..{MAX_FREQUENCY_HZ:g}')
        self._start(time, duration, stop_hz, SWEEP, start_hz)

    def frequency(self, time: float) -> float:
        """Return the crank frequency at ``time`` [Hz]."""
        return self._segment.frequency(time)

    def speed(self, time: float) -> float:
        """Return the crank speed omega at ``time`` [rad/s]."""
        return 2.0 * math.pi * self._segment.frequency(time)

    def angular_acceleration(self, time: float) -> float:
        """Return the crank's angular acceleration epsilon at ``time`` [rad/s^2]."""
        return self._segment.angular_acceleration(time)

    def angle(self, time: float) -> float:
        """Return the crank angle phi at ``time`` [rad], continuous and unwrapped."""
        return self._segment.angle(time)

    def angle_and_speed(self, time: float) -> tuple[float, float]:
        """Return :meth:`angle` and :meth:`speed` at ``time``, the same bits, in one call.

        Once the last change is complete only the held turns are added: the crank driver asks
        this for every sample it publishes.
        """
        end_time, cycles, start_angle, stop_hz = self._holding
        if time >= end_time:
            return (start_angle + 2.0 * math.pi * (cycles + (time - end_time) * stop_hz),
                    2.0 * math.pi * stop_hz)
        segment = self._segment
        return segment.angle(time), 2.0 * math.pi * segment.frequency(time)

    def settled(self, time: float) -> bool:
        """Return whether the last requested change is complete at ``time``."""
        return time >= self._segment.end_time


#: A clock that moves more than this against the steady clock between two ticks was stepped,
#: or a ``/clock`` jumped back (a looping replay) [ns]: not a source falling behind.
CLOCK_STEP_NS = 1_000_000_000


class SampleGrid:
    """The stamps a simulated source (the crank driver, the rig) publishes: a grid from its start.

    Each tick asks :meth:`due` for the stamps that are due on the node clock; the profile's time
    of a stamp is :meth:`seconds` since the start. A source fallen further than ``max_catch_up_s``
    behind (starved) skips ahead, so its drive time follows the clock. A clock that was stepped
    (a wall clock set back or forward, told by the steady clock beside it, or a ``/clock``
    gone back) moves the grid with it instead: the drive goes on where it was, with stamps
    shifted by the step, no skipped samples, no five-second wait for the clock to come back.
    """

    def __init__(self, period_ns: int, max_catch_up_s: float):
        self.period_ns = period_ns
        self.max_catch_up_ns = round(max_catch_up_s * 1e9)
        self.origin_ns = 0
        self.next_ns = 0
        self._last: tuple[int, int | None] | None = None

    def start(self, now_ns: int, steady_ns: int | None = None) -> None:
        """Start the grid at ``now_ns`` (the profile's time 0)."""
        self.origin_ns = self.next_ns = now_ns
        self._last = (now_ns, steady_ns)

    def seconds(self, stamp_ns: int) -> float:
        """Return the profile's time of ``stamp_ns`` [s] (no rounding)."""
        return (stamp_ns - self.origin_ns) * 1e-9

    def due(self, now_ns: int, steady_ns: int | None = None) -> tuple[list[int], str]:
        """Return the stamps due by ``now_ns`` [ns], oldest first, and what to log ('' if none).

        ``steady_ns``: the steady clock at the same moment, to tell a stepped clock from a
        starved source; None on ``/clock`` (sim time), where a pause is no step and only a
        jump back is one.
        """
        note = ''
        step = 0
        if self._last is not None:
            last_now, last_steady = self._last
            if steady_ns is not None and last_steady is not None:
                excess = (now_ns - last_now) - (steady_ns - last_steady)
                step = excess if abs(excess) > CLOCK_STEP_NS else 0
            elif now_ns < self.next_ns - CLOCK_STEP_NS:
                step = now_ns - self.next_ns
        self._last = (now_ns, steady_ns)
        if step:
            self.origin_ns += step
            self.next_ns += step
            note = (f'the clock was stepped {"back" if step < 0 else "forward"} by '
                    f'{abs(step) * 1e-9:.3g} s: the drive goes on where it was, its stamps '
                    'moved with the clock')
        behind = now_ns - self.next_ns
        if behind > self.max_catch_up_ns:
            skipped = behind // self.period_ns
            self.next_ns += skipped * self.period_ns
            note = (f'fell {behind * 1e-9:.2f} s behind the clock: skipped {skipped} samples')
        stamps = []
        while self.next_ns <= now_ns:
            stamps.append(self.next_ns)
            self.next_ns += self.period_ns
        return stamps, note
