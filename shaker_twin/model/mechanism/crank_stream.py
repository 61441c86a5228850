# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A stream of crank samples: which to drop, and the angular acceleration they imply.

A crank state message carries the angle phi and the speed omega but no angular acceleration,
while the tray accelerations need it (``epsilon * B'``). :class:`CrankStream` estimates epsilon
as the least-squares slope of omega over the samples of the last ``window`` seconds (at most
``max_samples`` of them), ending at the sample itself, so it uses no future data:

- at a constant speed it is exactly 0, and for a speed that changes linearly it is exact;
- on the drive's half-cosine ramps it lags the true value by about half a window: on the
  default 2 s ramp to 10 Hz, sampled at 1 kHz, it stays within 2 % of the peak epsilon, and the
  upper tray's acceleration within 6 mm/s^2 of the exact one (0.02 % of its 28 m/s^2);
- speed noise sigma on n samples spread over the window w gives a slope noise of about
  sigma * sqrt(12 / n) / w.

A sample faster than ``max_speed`` (default 100 turns a second, twice the simulated drive's limit)
or with an angle beyond :data:`MAX_ANGLE` (where a double no longer resolves a milliradian) is
dropped as implausible: such a sample would otherwise sit in the fit and give the samples after it
a bogus epsilon. A gap longer than ``max_gap`` seconds (a paused stream, a restarted driver) starts
the fit afresh, so no acceleration is invented across it. A stamp not newer than the last is
dropped, unless it is older by more than ``reset_after`` seconds: then the clock itself was
restarted (a replay looping, a driver restarted under sim time, or one sample stamped far in the
future) and the stream starts again from that sample. Even a large error matters little: at the
paper's 10 Hz the epsilon term is ``epsilon / omega**2`` of the centripetal one, 0.25 % for a 10
rad/s^2 ramp.

**A real encoder** (the contract's "Rig in the loop"): the sample's angle is ``phi = direction *
position + angle_offset`` (``crank.direction``, ``crank.angle_offset``), its speed ``direction *
velocity``. Many encoder drivers publish the position only: then the positions are unwrapped
(each step taken as the shortest way round, so wrapped angles in [0, 2 pi) or [-pi, pi) are
fine) and omega and epsilon are the slope and twice the curvature, at the newest sample, of a
least-squares parabola through the unwrapped angles of the last ``position_window`` seconds
(``crank_position_window_s``, default 0.05 s, at most 256 samples): exact at a constant
speed and for a constant acceleration, causal, and, for angles quantised to encoder counts, far
less noisy than differences of successive angles (README, "Running beside a rig", has the
measured accuracy). Two rules are the encoder's own, each dropping the sample, counting it and
restarting the fit from it: a step larger than ``crank_max_frequency_hz`` allows (the encoder
jumped: re-zeroed, a lost count burst), and a step backwards against ``crank.direction`` by
more than :data:`BACKWARD_TOLERANCE` (counts dithering at a standstill are not a reversal).
The first two samples after a (re)start only start the fit (:data:`ESTIMATING`,
:data:`FIT_START_SAMPLES`).
"""

from collections import deque
from dataclasses import dataclass
import math
from typing import Any, Mapping, NamedTuple

from shaker_twin.model.schema import ParameterSpec, values_from

_STAMP_RESOLUTION = 1e-9
#: Largest crank angle magnitude accepted [rad]: a double's spacing there is 1.2e-4 rad.
MAX_ANGLE = 1e12
#: Default largest crank speed magnitude accepted [rad/s]: 100 turns a second.
DEFAULT_MAX_SPEED = 2.0 * math.pi * 100.0

#: Why a sample was dropped; the nodes count each reason.
NON_FINITE = 'non-finite angle or speed'
NOT_NEWER = 'stamp not newer than the last'
ANGLE_OUT_OF_RANGE = 'angle beyond 1e12 rad'
SPEED_OUT_OF_RANGE = 'speed beyond crank_max_frequency_hz'
ENCODER_JUMP = 'encoder jumped further than crank_max_frequency_hz allows'
ENCODER_BACKWARDS = 'encoder ran backwards against crank.direction'
#: Not a fault: a position-only stream needs three samples before it has a speed; the nodes
#: count these apart from the drops.
ESTIMATING = 'position only: estimating the speed'
#: How many samples of a position-only stream, after a (re)start, only start the speed fit
#: (no estimate, so no outputs, for them: a recorder does not count them as lost).
FIT_START_SAMPLES = 2
#: A position-only step backwards (against ``crank.direction``) smaller than this is noise
#: (a count dithering at a standstill: 6 counts of a 4096-count encoder), not a reversal [rad].
BACKWARD_TOLERANCE = 0.01


#: The stream's settings as parameters (the kinematics node's, read by validate and rig_sim
#: from the same file): the one definition of their names, defaults and ranges.
CRANK_STREAM_PARAMETERS: tuple[ParameterSpec, ...] = (
    ParameterSpec('crank_acceleration_window_s', 0.02, 's', 'window of the least-squares fit '
                  'of the crank speed that estimates its angular acceleration',
                  minimum=1e-4, maximum=10.0),
    ParameterSpec('crank_max_gap_s', 0.1, 's', 'a gap in the crank stream longer than this '
                  'restarts the angular-acceleration fit', minimum=1e-4, maximum=3600.0),
    ParameterSpec('crank_reset_after_s', 1.0, 's', 'a stamp older than the last by more than '
                  'this means the clock restarted: the stream starts again', minimum=1e-3,
                  maximum=1e9),
    ParameterSpec('crank_max_frequency_hz', 100.0, 'Hz', 'a crank sample turning faster than '
                  'this (either way) is dropped as implausible', minimum=1e-3, maximum=1e4),
    ParameterSpec('crank_position_window_s', 0.05, 's', 'window of the least-squares parabola '
                  "through a position-only encoder's angles that estimates the speed and the "
                  'angular acceleration', minimum=1e-3, maximum=1.0),
    ParameterSpec('crank.joint', 'crank', '', 'the JointState entry that is the crank (other '
                  'joints of the message are ignored)'),
    ParameterSpec('crank.direction', 1, '', 'phi = direction x position + angle_offset: 1, or '
                  '-1 for an encoder counting the other way', minimum=-1, maximum=1,
                  choices=(1, -1)),
    ParameterSpec('crank.angle_offset', 0.0, 'rad', "the paper's phi at the encoder's zero",
                  minimum=-100.0, maximum=100.0),
)
_DEFAULTS = {spec.name: spec.default for spec in CRANK_STREAM_PARAMETERS}


@dataclass(frozen=True)
class CrankStreamSettings:
    """How a crank stream is read: the fit window, the gap and reset rules, the speed limit.

    The defaults are :data:`CRANK_STREAM_PARAMETERS`'; :meth:`from_parameters` reads a node's
    (or a parameters file's) values, so the live node and the offline tools read one stream the
    same way.
    """

    window: float = _DEFAULTS['crank_acceleration_window_s']
    max_gap: float = _DEFAULTS['crank_max_gap_s']
    reset_after: float = _DEFAULTS['crank_reset_after_s']
    max_speed: float = 2.0 * math.pi * _DEFAULTS['crank_max_frequency_hz']
    position_window: float = _DEFAULTS['crank_position_window_s']
    joint: str = _DEFAULTS['crank.joint']
    direction: int = _DEFAULTS['crank.direction']
    angle_offset: float = _DEFAULTS['crank.angle_offset']

    @classmethod
    def from_parameters(cls, parameters: Mapping[str, Any]) -> 'CrankStreamSettings':
        """Return the settings of ``parameters`` (defaults where absent), checked.

        Raises ValueError naming the first parameter whose value is not acceptable.
        """
        values = values_from(CRANK_STREAM_PARAMETERS, parameters)
        return cls(values['crank_acceleration_window_s'], values['crank_max_gap_s'],
                   values['crank_reset_after_s'],
                   2.0 * math.pi * values['crank_max_frequency_hz'],
                   values['crank_position_window_s'], values['crank.joint'],
                   int(values['crank.direction']), values['crank.angle_offset'])


class CrankSample(NamedTuple):
    """One accepted crank sample: stamp, phi [rad], omega [rad/s], epsilon [rad/s^2].

    phi and omega are the paper's (the encoder's direction and offset applied; omega estimated
    where the message had no velocity). A named tuple: made once per sample on the live path,
    where a frozen dataclass costs several times more.
    """

    stamp: float
    angle: float
    speed: float
    acceleration: float


class CrankStream:
    """Accepts crank samples in stamp order and estimates the angular acceleration."""

    def __init__(self, window: float = 0.02, max_gap: float = 0.1, max_samples: int = 64,
                 reset_after: float = 1.0, max_speed: float = DEFAULT_MAX_SPEED,
                 nanoseconds: bool = False, direction: int = 1, angle_offset: float = 0.0,
                 position_window: float = 0.05, max_position_samples: int = 256):
        if not (window > 0.0 and max_gap > 0.0 and reset_after > 0.0 and max_samples >= 2
                and max_speed > 0.0):
            raise ValueError('window, max_gap, reset_after and max_speed must be positive and '
                             'max_samples at least 2')
        # stamps in integer nanoseconds (``nanoseconds``): differences are exact, so epsilon
        # does not depend on where a reader's time starts (the node's first sample or a bag's),
        # and a live node and validate agree to the last bit; or in float seconds
        self._per_second = 1_000_000_000 if nanoseconds else 1.0
        self._seconds_per_unit = 1e-9 if nanoseconds else 1.0
        self._resolution = 0 if nanoseconds else _STAMP_RESOLUTION
        self._nanoseconds = nanoseconds
        self._window_ns = round(window * 1e9)
        self.window = window * self._per_second
        self.position_window = position_window * self._per_second
        self.max_speed = max_speed
        self.max_gap = max_gap * self._per_second
        self.reset_after = reset_after * self._per_second
        if direction not in (1, -1):
            raise ValueError(f'crank.direction must be 1 or -1, got {direction}')
        self.direction, self.angle_offset = direction, angle_offset
        #: How many times the clock was seen to restart.
        self.resets = 0
        # the speeds' fit with velocities; (stamp, unwrapped phi) for positions only
        self._fit = SlopeFit(max_samples)
        self._angles: deque[tuple[float, float]] = deque(maxlen=max_position_samples)
        self.last_stamp: float | None = None
        #: position-only: the last position and its unwrapped phi; None with velocities
        self._last_position: float | None = None
        self._unwrapped = 0.0
        #: position-only: the newest speed estimate, for unwrapping across lost samples
        self._speed: float | None = None

    @classmethod
    def from_settings(cls, settings: CrankStreamSettings) -> 'CrankStream':
        """Return a stream of samples stamped in integer nanoseconds, read as ``settings`` say."""
        return cls(settings.window, settings.max_gap, reset_after=settings.reset_after,
                   max_speed=settings.max_speed, nanoseconds=True,
                   direction=settings.direction, angle_offset=settings.angle_offset,
                   position_window=settings.position_window)

    def reset(self) -> None:
        """Forget the history (the next sample starts a fresh fit, and any stamp is newer)."""
        self._fit.clear()
        self._angles.clear()
        self.last_stamp = None
        self._last_position = None
        self._speed = None

    def accept(self, stamp: float, position: float,
               velocity: float | None) -> CrankSample | str:
        """Return the sample with its phi, omega and epsilon, or why it is dropped.

        ``position`` and ``velocity`` are the encoder's (``velocity`` None: the message had
        none, and omega is estimated). ``stamp`` is in seconds, or in integer nanoseconds for a
        stream made with ``nanoseconds``. The reason is a module constant; a dropped sample
        leaves the stream as it was, except an encoder jump or reversal, which restarts the
        fit from it.
        """
        if not (math.isfinite(stamp) and math.isfinite(position)
                and (velocity is None or math.isfinite(velocity))):
            return NON_FINITE
        if abs(position) > MAX_ANGLE:
            return ANGLE_OUT_OF_RANGE
        if velocity is not None and abs(velocity) > self.max_speed:
            return SPEED_OUT_OF_RANGE
        if self.last_stamp is not None and stamp <= self.last_stamp:
            if self.last_stamp - stamp <= self.reset_after:
                return NOT_NEWER
            self.reset()
            self.resets += 1
        if self.last_stamp is not None and stamp - self.last_stamp > self.max_gap:
            self.reset()
        # a switch between velocities and positions only starts the fit afresh
        if (velocity is None) != (self._last_position is not None) and (self._fit or self._angles):
            self.reset()
        angle = self.direction * position + self.angle_offset
        if velocity is None:
            return self._accept_position(stamp, position, angle)
        self.last_stamp = stamp
        speed = self.direction * velocity
        # the fit runs in integer nanoseconds (float seconds have no finer resolution here)
        fit_time = int(stamp) if self._nanoseconds else round(stamp * 1e9)
        self._fit.add(fit_time, speed)
        # a sample exactly one window back stays in
        self._fit.trim(fit_time - self._window_ns)
        return CrankSample(stamp, angle, speed, self._fit.slope())

    def _trim(self, history: deque, stamp: float, window: float) -> None:
        # a sample exactly one window back stays in, whatever the rounding of the caller's
        # float seconds: stamps have nanosecond resolution, round-off is far below it
        oldest = stamp - window - self._resolution
        while history[0][0] < oldest:
            history.popleft()

    def _accept_position(self, stamp: float, position: float,
                         angle: float) -> CrankSample | str:
        history = self._angles
        last_stamp, last_position = self.last_stamp, self._last_position
        self.last_stamp, self._last_position = stamp, position
        if last_position is None or last_stamp is None or not history:
            self._restart_from(stamp, angle)
            return ESTIMATING
        # the shortest way round: wrapped angles, in either convention, unwrap
        step = math.remainder(position - last_position, 2.0 * math.pi) * self.direction
        elapsed = (stamp - last_stamp) * self._seconds_per_unit
        if self._speed is not None and abs(self._speed * elapsed) > 0.5 * math.pi:
            # after samples lost (a busy machine, a lossy link) the crank may have turned more
            # than half a turn: the shortest way round would run it backwards. The turns are
            # those nearest to where the speed so far puts it (within max_gap, well defined)
            predicted = self._speed * elapsed
            step = predicted + math.remainder(step - predicted, 2.0 * math.pi)
        if abs(step) > self.max_speed * elapsed:
            self._restart_from(stamp, angle)
            return ENCODER_JUMP
        if step < -BACKWARD_TOLERANCE:
            self._restart_from(stamp, angle)
            return ENCODER_BACKWARDS
        self._unwrapped += step
        history.append((stamp, self._unwrapped))
        self._trim(history, stamp, self.position_window)
        if len(history) <= FIT_START_SAMPLES:
            return ESTIMATING
        speed, acceleration = self._parabola()
        self._speed = speed
        return CrankSample(stamp, angle, speed, acceleration)

    def _restart_from(self, stamp: float, angle: float) -> None:
        self._speed = None
        self._angles.clear()
        self._unwrapped = angle
        self._angles.append((stamp, angle))

    def _parabola(self) -> tuple[float, float]:
        """Return (slope, twice the curvature) at the newest sample of a parabola fit to phi."""
        newest_time, newest_angle = self._angles[-1]
        # times relative to the newest sample and scaled by the window, angles relative to
        # the newest: small numbers, a well-conditioned 3x3 system
        scale = self.position_window * self._seconds_per_unit
        per_unit = self._seconds_per_unit / scale
        s0 = s1 = s2 = s3 = s4 = y0 = y1 = y2 = 0.0
        for time, angle in self._angles:
            u, y = (time - newest_time) * per_unit, angle - newest_angle
            uu = u * u
            s0 += 1.0
            s1 += u
            s2 += uu
            s3 += uu * u
            s4 += uu * uu
            y0 += y
            y1 += y * u
            y2 += y * uu
        # normal equations of y = a + b u + c u^2, by Cramer's rule
        det = s0 * (s2 * s4 - s3 * s3) - s1 * (s1 * s4 - s3 * s2) + s2 * (s1 * s3 - s2 * s2)
        if not det > 0.0:
            return 0.0, 0.0
        b = (s0 * (y1 * s4 - s3 * y2) - y0 * (s1 * s4 - s3 * s2) + s2 * (s1 * y2 - y1 * s2)) / det
        c = (s0 * (s2 * y2 - y1 * s3) - s1 * (s1 * y2 - y1 * s2) + y0 * (s1 * s3 - s2 * s2)) / det
        return b / scale, 2.0 * c / (scale * scale)


class SlopeFit:
    """The least-squares slope of speeds over a sliding window of integer-nanosecond stamps.

    Exact, and constant per sample: the window's sums (of t, t^2, w and t w) are kept as
    integers, each speed as the integer it is times a power of two (a double is exactly
    one), added as a sample comes and taken away as it goes. The slope is their exact
    quotient, rounded once (Python divides integers correctly rounded): a constant speed gives
    exactly 0, and the result does not depend on where the times start, so two readers of one
    stream agree to the bit wherever each started. A loop over the window would cost more the
    more samples it holds (64 at 4 kHz).

    While every speed in the window is the same (a drive at its set speed, most of the time)
    the slope is that exact 0 and no sum is kept: only the times are. The sums are made from
    the window when a different speed comes, and dropped again once the window holds one
    speed only; the result is the same to the bit.
    """

    def __init__(self, max_samples: int):
        self.max_samples = max_samples
        self._times: deque[int] = deque()
        self._speeds: deque[int] = deque()   # each speed times 2**_shift, exactly (kept sums)
        self.clear()

    def clear(self) -> None:
        """Forget every sample."""
        self._times.clear()
        self._speeds.clear()
        self._origin = 0
        self._shift = 0
        self._sum_t = self._sum_tt = self._sum_w = self._sum_tw = 0
        #: the one speed of the whole window (no sums kept), or None (sums kept)
        self._only_speed: float | None = None
        #: the last speed, and how many samples at the window's end have it
        self._last_speed = 0.0
        self._last_run = 0

    def __len__(self) -> int:
        """Return how many samples the window holds."""
        return len(self._times)

    def add(self, time: int, speed: float) -> None:
        """Add a sample: ``time`` [integer ns], newer than the last; ``speed`` finite."""
        times = self._times
        if not times:
            self._origin = time   # small integers: cheaper sums
            self._only_speed = speed
            self._last_speed, self._last_run = speed, 1
            times.append(0)
            return
        if len(times) == self.max_samples:
            self._drop_oldest()
        if speed == self._last_speed:
            self._last_run += 1
        else:
            self._last_speed, self._last_run = speed, 1
        offset = time - self._origin
        if self._only_speed is not None:
            if speed == self._only_speed:
                times.append(offset)
                return
            self._keep_sums()
        self._add_to_sums(offset, speed)
        if self._last_run >= len(times):
            self._drop_sums(speed)

    def _add_to_sums(self, offset: int, speed: float) -> None:
        numerator, denominator = speed.as_integer_ratio()
        scale = denominator.bit_length() - 1   # the denominator is a power of two
        if scale > self._shift:
            # a finer speed than any so far: every scaled speed and sum gains the bits, exactly
            grow = scale - self._shift
            self._speeds = deque(value << grow for value in self._speeds)
            self._sum_w <<= grow
            self._sum_tw <<= grow
            self._shift = scale
        scaled = numerator << (self._shift - scale)
        self._times.append(offset)
        self._speeds.append(scaled)
        self._sum_t += offset
        self._sum_tt += offset * offset
        self._sum_w += scaled
        self._sum_tw += offset * scaled

    def _keep_sums(self) -> None:
        # the window's one speed, at every time it holds, into the sums
        speed, times = self._only_speed, list(self._times)
        assert speed is not None
        self._only_speed = None
        self._times.clear()
        self._speeds.clear()
        self._shift = 0
        self._sum_t = self._sum_tt = self._sum_w = self._sum_tw = 0
        for offset in times:
            self._add_to_sums(offset, speed)

    def _drop_sums(self, speed: float) -> None:
        self._only_speed = speed
        self._speeds.clear()
        self._shift = 0
        self._sum_t = self._sum_tt = self._sum_w = self._sum_tw = 0

    def trim(self, oldest: int) -> None:
        """Take away the samples older than ``oldest`` [ns]."""
        oldest -= self._origin
        times = self._times
        if self._only_speed is not None:
            while times and times[0] < oldest:
                times.popleft()
            return
        while times and times[0] < oldest:
            self._drop_oldest()
        if times and self._last_run >= len(times):
            self._drop_sums(self._last_speed)

    def _drop_oldest(self) -> None:
        if self._only_speed is not None:
            self._times.popleft()
            return
        offset, scaled = self._times.popleft(), self._speeds.popleft()
        self._sum_t -= offset
        self._sum_tt -= offset * offset
        self._sum_w -= scaled
        self._sum_tw -= offset * scaled

    def slope(self) -> float:
        """Return the slope [speed units per second]; 0 with fewer than two distinct times."""
        if self._only_speed is not None:
            return 0.0
        count = len(self._times)
        spread = count * self._sum_tt - self._sum_t * self._sum_t
        if count < 2 or spread <= 0:
            return 0.0
        return ((count * self._sum_tw - self._sum_t * self._sum_w) * 1_000_000_000
                / (spread << self._shift))
