# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The monitor's rules: peak g-levels per crank cycle, bands with hysteresis, stale data.

Fed with numbers only (stamps in seconds, accelerations in m/s^2), so the live monitor and the
offline tools reach the same verdicts. Per tray it tracks, over the last full crank cycle (a
window of :data:`CYCLE_MARGIN` periods, or a fixed window when the crank is slow, stopped or
unknown), the peak horizontal and vertical
acceleration in g and the throw number (peak downward deck-normal acceleration over
``g0 cos(deck angle)``), and compares each with its bands.

Default bands, and why (the paper's 10 Hz point gives the upper tray 2.9 g horizontal, 1.38 g
vertical and a throw number of 1.19; every figure grows as f**2):

- upper tray: it screens by throwing material, which needs a throw number of at least 1
  (WARN below; 6 Hz gives 0.43). Horizontal 4 g (WARN) and 6 g (ERROR) bound the inertial loads
  on the trays and links at 1.4 and 2 times the design point; vertical 2 g (WARN) and 3 g (ERROR)
  bound the throw, which leaves the one-hop regime near a throw number of 3.3 and disrupts the
  bed well before. So 13 Hz (4.9 g, 2.3 g) is WARN and 15 Hz (6.5 g, 3.1 g) ERROR.
- lower and intermediate trays: they convey without throwing at the design point (throw
  numbers 0.35 and 0.38), so no minimum; horizontal 2.5 / 4 g and vertical 1.5 / 2.5 g.

A level, once reached, is left only when the value is back inside its band by the hysteresis
(0.05 g or 0.05 of throw number by default), so a value near a limit does not flap.
"""

from collections import deque
from dataclasses import dataclass, field
import math

from shaker_twin.model.mechanism.figures import STANDARD_GRAVITY
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.schema import ParameterSpec

OK, WARN, ERROR, STALE = 0, 1, 2, 3
LEVEL_NAMES = {OK: 'OK', WARN: 'WARN', ERROR: 'ERROR', STALE: 'STALE'}
#: What the monitor measures per tray, with the unit it is in.
QUANTITIES = {'horizontal_g': 'g', 'vertical_g': 'g', 'throw_number': ''}
_LABELS = {'horizontal_g': 'horizontal', 'vertical_g': 'vertical', 'throw_number': 'throw number'}
#: What the twin's own status measures (how far the twin is behind), with unit and label.
TWIN_QUANTITIES = {'trays_behind_s': ('s', "the trays' accelerations behind the crank by"),
                   'check_late_s': ('s', "the monitor's checks late by")}
#: What the drive rule measures, with its unit and label.
DRIVE_QUANTITIES = {'crank_torque': ('N m', 'peak crank torque'),
                    'drive_power': ('W', 'peak drive power')}
BOUNDS = ('warn_min', 'warn_max', 'error_min', 'error_max')
_NO_LIMIT = {'warn_min': 0.0, 'error_min': 0.0, 'warn_max': math.inf, 'error_max': math.inf}
DEFAULT_BANDS = {
    'upper': {'horizontal_g': {'warn_max': 4.0, 'error_max': 6.0},
              'vertical_g': {'warn_max': 2.0, 'error_max': 3.0},
              'throw_number': {'warn_min': 1.0}},
    'intermediate': {'horizontal_g': {'warn_max': 2.5, 'error_max': 4.0},
                     'vertical_g': {'warn_max': 1.5, 'error_max': 2.5}},
    'lower': {'horizontal_g': {'warn_max': 2.5, 'error_max': 4.0},
              'vertical_g': {'warn_max': 1.5, 'error_max': 2.5}},
}

#: The monitor's parameters: the bands (0 means no minimum, .inf no maximum), the hysteresis,
#: the window used when the crank is slow or unknown, and the stale timeout.
LIMIT_PARAMETERS: tuple[ParameterSpec, ...] = tuple(
    ParameterSpec(f'limits.{tray}.{quantity}.{bound}',
                  float(DEFAULT_BANDS[tray].get(quantity, {}).get(bound, _NO_LIMIT[bound])),
                  unit, f'{bound.replace("_", " ")} of the {tray} tray\'s {_LABELS[quantity]}',
                  minimum=0.0)
    for tray in TRAYS for quantity, unit in QUANTITIES.items() for bound in BOUNDS) + (
    ParameterSpec('limits.hysteresis', 0.05, 'g',
                  'how far back inside a band a value must come to leave a level', minimum=0.0),
    ParameterSpec('window_s', 1.0, 's', 'peak window when the crank is slower than 1/window_s '
                  'or its speed unknown; otherwise one crank cycle', minimum=0.001),
    ParameterSpec('stale_timeout_s', 0.5, 's', 'a tray with no data for this long is STALE',
                  minimum=0.001),
) + tuple(
    # the drive: no limits by default (the masses are examples); the values are reported
    ParameterSpec(f'limits.drive.{quantity}.{bound}', math.inf, unit,
                  f'{bound.replace("_", " ")} of the {label} (inf: none)', minimum=0.0)
    for quantity, (unit, label) in DRIVE_QUANTITIES.items()
    for bound in ('warn_max', 'error_max')) + (
    ParameterSpec('limits.drive.crank_torque.hysteresis', 0.01, 'N m',
                  'how far back below a torque limit the peak must come to leave a level',
                  minimum=0.0),
    ParameterSpec('limits.drive.drive_power.hysteresis', 0.5, 'W',
                  'how far back below a power limit the peak must come to leave a level',
                  minimum=0.0),
    # the twin falling behind is the twin's fault, never the machine's: WARN on a status of
    # its own (TwinRule), no ERROR unless asked for. 0.5 s: the stale timeout's default, where
    # the trays' statuses start to be judged on old data
    ParameterSpec('limits.twin.trays_behind_s.warn_max', 0.5, 's', 'warn limit of how far '
                  "the trays' accelerations trail the crank (the twin behind)", minimum=0.0),
    ParameterSpec('limits.twin.trays_behind_s.error_max', math.inf, 's', 'error limit of how '
                  "far the trays' accelerations trail the crank (inf: none)", minimum=0.0),
    ParameterSpec('limits.twin.check_late_s.warn_max', 0.5, 's', 'warn limit of how late the '
                  "monitor's own checks come (the monitor behind)", minimum=0.0),
    ParameterSpec('limits.twin.check_late_s.error_max', math.inf, 's', 'error limit of how '
                  "late the monitor's own checks come (inf: none)", minimum=0.0),
    ParameterSpec('limits.twin.hysteresis', 0.1, 's', 'how far back below a limit of the '
                  "twin's lag it must come to leave a level", minimum=0.0),
)


@dataclass(frozen=True)
class Band:
    """The limits of one quantity; 0 as a minimum and inf as a maximum mean no limit."""

    warn_min: float = 0.0
    warn_max: float = math.inf
    error_min: float = 0.0
    error_max: float = math.inf

    def level(self, value: float, margin: float = 0.0,
              minima: bool = True) -> tuple[int, str]:
        """Return the level of ``value`` with every limit tightened by ``margin``, and why.

        ``minima`` False judges the maxima only (a run-up: below a minimum is no fault yet).
        """
        for level, low, high, name in ((ERROR, self.error_min, self.error_max, 'error'),
                                       (WARN, self.warn_min, self.warn_max, 'warn')):
            low = low if minima else 0.0
            if value > high - margin:
                if value <= high:   # held by the hysteresis: inside, but not by enough yet
                    return level, (f'not yet {margin:.2f} below the {name} limit {high:.2f} '
                                   '(hysteresis)')
                return level, f'above the {name} limit {high:.2f} by {value - high:.2f}'
            if low > 0.0 and value < low + margin:
                if value >= low:
                    return level, (f'not yet {margin:.2f} above the {name} limit {low:.2f} '
                                   '(hysteresis)')
                return level, f'below the {name} limit {low:.2f} by {low - value:.2f}'
        return OK, ''


@dataclass
class Verdict:
    """A tray's level, what it says, and the figures behind it."""

    level: int
    message: str
    values: dict = field(default_factory=dict)

    @property
    def level_name(self) -> str:
        """Return OK, WARN, ERROR or STALE."""
        return LEVEL_NAMES[self.level]


#: A step of the stamps longer than this [s], and than :data:`HOLE_SPACINGS` times the one
#: before it, is a hole in the stream, not its sampling: a window over it is not full.
HOLE_S = 0.1
HOLE_SPACINGS = 10.0


class _WindowPeak:
    """The largest value of a stamped stream over a trailing window (a monotonic deque)."""

    def __init__(self):
        self._queue: deque[tuple[float, float]] = deque()

    def add(self, stamp: float, value: float) -> None:
        queue = self._queue
        while queue and queue[-1][1] <= value:
            queue.pop()
        queue.append((stamp, value))

    def peak(self, since: float) -> float | None:
        queue = self._queue
        while queue and queue[0][0] < since:
            queue.popleft()
        return queue[0][1] if queue else None

    def clear(self) -> None:
        self._queue.clear()


class PeakRule:
    """Peaks of stamped quantities over a trailing window, judged against bands.

    Feed values with :meth:`add_values`, ask for :meth:`verdict`. ``quantities`` maps each
    quantity to its unit and its label in messages; ``hysteresis`` is how far back inside a
    band (in the quantity's unit) a value must come to leave a level.
    """

    def __init__(self, quantities: dict[str, tuple[str, str]], bands: dict[str, Band],
                 hysteresis: dict[str, float]):
        self.quantities = quantities
        self.bands = bands
        self.hysteresis = hysteresis
        self._peaks = {quantity: _WindowPeak() for quantity in quantities}
        # the peaks' add methods in the order of ``quantities``, for add_values' hot path
        self._adders = tuple(peak.add for peak in self._peaks.values())
        self._levels = {quantity: OK for quantity in quantities}
        self.last_stamp: float | None = None
        self.last_received: float | None = None
        #: the stamp of the first sample since the start, the last restart or the last hole
        #: in the stamps [s]
        self.first_stamp: float | None = None
        #: the spacing of the last two samples' stamps [s] (inf: not known yet)
        self._spacing = math.inf
        self.samples = 0
        #: the steady (monotonic) time at which :meth:`heard` last found new samples [s];
        #: None: not tracked (offline, where the stamps are the only clock)
        self.last_heard: float | None = None
        self._heard_samples = 0
        #: samples the stream sent that never arrived, so far (:meth:`note_lost`)
        self.lost = 0
        self._lost_pending = False

    def add_values(self, stamp: float, values: tuple[float, ...],
                   received: float | None = None) -> None:
        """Feed one sample: ``values`` are finite, one per quantity, in their order.

        ``received`` is the clock time of arrival, for staleness (default: the stamp).
        """
        last = self.last_stamp
        if last is not None:
            if stamp < last:
                # time went backwards (a replay restarted, a driver restarted): start over
                self.restart()
            else:
                if self._lost_pending or (stamp - last > HOLE_S
                                          and stamp - last > HOLE_SPACINGS * self._spacing):
                    # a hole in the stream (samples lost, a pause, a wall clock stepped
                    # forward): the window holds only what came since, until it is a window
                    # long again
                    self.first_stamp = stamp
                self._spacing = stamp - last
        self._lost_pending = False
        for add, value in zip(self._adders, values):
            add(stamp, value)
        if self.first_stamp is None:
            self.first_stamp = stamp
        self.last_stamp = stamp
        self.last_received = stamp if received is None else received
        self.samples += 1

    def note_lost(self, count: int) -> None:
        """Note that ``count`` samples were sent but never arrived, just before the next one.

        A live node knows it from the publisher's sequence numbers: a best-effort link drops
        samples on a saturated machine (a trough's few milliseconds lost read as a throw
        number short of its minimum, a false WARN). The window then judges its maxima only
        until it is a window long again past the gap, as after any hole.
        """
        if count > 0:
            self.lost += count
            self._lost_pending = True

    def heard(self, steady: float) -> None:
        """Note at steady time ``steady`` [s] whether samples came since the last call.

        A live node calls it at each check. :meth:`verdict` then tells silence from a clock that
        leapt ahead of the data: a replay catching up after a stall runs ``/clock`` through
        seconds of bag time in a fraction of a second, and a wall clock can be stepped forward;
        in either, the data kept coming in real time and are not stale.
        """
        if self.samples != self._heard_samples:
            self._heard_samples = self.samples
            self.last_heard = steady

    def restart(self) -> None:
        """Forget the samples so far (time went back)."""
        for peak in self._peaks.values():
            peak.clear()
        self.first_stamp = None
        self._spacing = math.inf

    def reset_levels(self) -> None:
        """Judge the next verdict afresh: no level is held by the hysteresis."""
        self._levels = {quantity: OK for quantity in self.quantities}

    def peak(self, quantity: str, window: float) -> float | None:
        """Return the peak of ``quantity`` over the trailing ``window`` [s], or None."""
        if self.last_stamp is None:
            return None
        return self._peaks[quantity].peak(self.last_stamp - window)

    def stale(self, now: float, stale_timeout: float, steady_now: float | None = None) -> bool:
        """Return whether no sample came for ``stale_timeout`` [s] before clock time ``now``.

        With ``steady_now`` (the steady time of :meth:`heard`'s calls), silence must also hold
        on the steady clock: a clock that leapt ahead of data still arriving is no silence,
        and a paused one (a paused replay) none either.
        """
        if self.last_received is None:
            return True
        if now - self.last_received <= stale_timeout:
            return False
        return steady_now is None or self.last_heard is None or \
            steady_now - self.last_heard > stale_timeout

    def verdict(self, now: float, window: float, stale_timeout: float,
                minima: bool = True, steady_now: float | None = None) -> Verdict:
        """Return the verdict at clock time ``now`` over the trailing ``window`` [s].

        ``minima`` False: the maxima only (:class:`RunUp`: on the way up or down, a value below
        its band is where the drive is, not a fault; one above it is a fault whatever the
        reason). ``steady_now``: see :meth:`stale`.
        """
        if self.stale(now, stale_timeout, steady_now):
            age = 'no data yet' if self.last_received is None else \
                f'no data for {now - self.last_received:.1f} s'
            # fresh data is judged afresh, not held at the level it had before the gap
            self.reset_levels()
            return Verdict(STALE, age, {})
        values = {quantity: self.peak(quantity, window) for quantity in self.quantities}
        if self.first_stamp is None or self.last_stamp is None or \
                self.last_stamp - self.first_stamp < window:
            # a window not full yet (since the start, a hole, or time going back) holds a lower
            # bound of each peak: its maxima tell, a value short of a minimum does not
            minima = False
        worst, reasons = OK, []
        for quantity, value in values.items():
            if value is None:
                continue
            band = self.bands.get(quantity, Band())
            current = self._levels[quantity]
            level, why = band.level(value, minima=minima)
            if level < current:
                # leaving a level needs the value back inside by the hysteresis
                held, held_why = band.level(value, self.hysteresis.get(quantity, 0.0), minima)
                if held > level:
                    level, why = min(held, current), held_why
            self._levels[quantity] = level
            if level > OK:
                unit, label = self.quantities[quantity]
                reasons.append(f'{label} {value:.2f}{" " + unit if unit else ""} {why}')
            worst = max(worst, level)
        return Verdict(worst, '; '.join(reasons) if reasons else 'within limits', values)


#: How much acceleration history a tray rule keeps for the vibration line [s].
VIBRATION_HORIZON_S = 1.0


class TrayRule(PeakRule):
    """One tray's peak g-levels and throw number: feed accelerations, ask for the verdict.

    It also keeps the last :data:`VIBRATION_HORIZON_S` of accelerations, whose principal axis
    is the vibration line (:meth:`vibration_angle`).
    """

    def __init__(self, tray: str, bands: dict[str, Band], deck_angle: float = 0.0,
                 hysteresis: float = 0.05, keep_recent: bool = True):
        super().__init__({q: (unit, _LABELS[q]) for q, unit in QUANTITIES.items()}, bands,
                         {quantity: hysteresis for quantity in QUANTITIES})
        self.tray = tray
        self.deck_angle = deck_angle
        self._normal = (-math.sin(deck_angle), math.cos(deck_angle))
        self._tangent = (math.cos(deck_angle), math.sin(deck_angle))
        self._throw_scale = 1.0 / (STANDARD_GRAVITY * math.cos(deck_angle))
        self._recent: deque[tuple[float, float, float]] = deque()
        #: whether to keep the history :meth:`vibration_angle` needs (a rig's sensor: no)
        self._keep_recent = keep_recent

    def add(self, stamp: float, acceleration_x: float, acceleration_z: float,
            received: float | None = None) -> bool:
        """Feed one acceleration sample [m/s^2] at ``stamp`` [s]; False if it is unusable.

        ``received`` is the clock time of arrival, for staleness (default: the stamp).
        """
        if not (math.isfinite(stamp) and math.isfinite(acceleration_x)
                and math.isfinite(acceleration_z)):
            return False
        normal = acceleration_x * self._normal[0] + acceleration_z * self._normal[1]
        if not math.isfinite(normal):  # finite parts near the float limit can overflow
            return False
        # in the order of QUANTITIES: horizontal_g, vertical_g, throw_number
        self.add_values(stamp, (abs(acceleration_x) / STANDARD_GRAVITY,
                                abs(acceleration_z) / STANDARD_GRAVITY,
                                -normal * self._throw_scale), received)
        if not self._keep_recent:
            return True
        recent = self._recent
        recent.append((stamp, acceleration_x, acceleration_z))
        while recent[0][0] < stamp - VIBRATION_HORIZON_S:
            recent.popleft()
        return True

    def restart(self) -> None:
        """Forget the samples so far (time went back)."""
        super().restart()
        self._recent.clear()

    def vibration_angle(self, window: float) -> float | None:
        """Return the vibration line's angle from the deck [rad, 0..pi], or None.

        The line is the principal axis of the accelerations over the trailing ``window`` (at
        most :data:`VIBRATION_HORIZON_S`), the same as the path's for a sinusoid (for the
        linkage's hinges within 0.02 deg), taken in its upward-pointing sense.
        """
        if self.last_stamp is None:
            return None
        samples = [(x, z) for stamp, x, z in self._recent if stamp >= self.last_stamp - window]
        if len(samples) < 3:
            return None
        count = len(samples)
        mean_x = sum(x for x, _ in samples) / count
        mean_z = sum(z for _, z in samples) / count
        # products, not powers: a float power raises on overflow, a product gives inf
        spread_xx = sum((x - mean_x) * (x - mean_x) for x, _ in samples)
        spread_zz = sum((z - mean_z) * (z - mean_z) for _, z in samples)
        spread_xz = sum((x - mean_x) * (z - mean_z) for x, z in samples)
        if spread_xx + spread_zz == 0.0 or not math.isfinite(spread_xx + spread_zz + spread_xz):
            return None
        axis = 0.5 * math.atan2(2.0 * spread_xz, spread_xx - spread_zz)
        line_x, line_z = math.cos(axis), math.sin(axis)
        if line_z < 0.0 or (line_z == 0.0 and line_x < 0.0):
            line_x, line_z = -line_x, -line_z
        return math.atan2(line_x * self._normal[0] + line_z * self._normal[1],
                          line_x * self._tangent[0] + line_z * self._tangent[1])


class DriveRule(PeakRule):
    """The drive's peak torque and power magnitude over the window, against bands."""

    def __init__(self, bands: dict[str, Band], hysteresis: dict[str, float]):
        super().__init__(DRIVE_QUANTITIES, bands, hysteresis)

    def add(self, stamp: float, crank_torque: float, crank_speed: float,
            received: float | None = None) -> bool:
        """Feed one torque [N m] with the crank speed [rad/s]; False if unusable."""
        if not (math.isfinite(stamp) and math.isfinite(crank_torque)
                and math.isfinite(crank_speed) and math.isfinite(crank_torque * crank_speed)):
            return False
        # in the order of DRIVE_QUANTITIES: crank_torque, drive_power
        self.add_values(stamp, (abs(crank_torque), abs(crank_torque * crank_speed)), received)
        return True


class TwinRule(PeakRule):
    """Whether the twin keeps up: its own status, so that its lag is never the machine's fault.

    At each of the monitor's checks (:meth:`check`) it takes how far the newest tray
    acceleration the monitor holds trails the newest crank sample (the kinematics node behind
    the crank: starved of CPU, stopped, its queue long), and how late the check itself came
    on the steady clock (the monitor behind). Judged as peaks over the last second against
    ``limits.twin.*``. A lag is said where it is, not charged to a tray or the rig: their
    statuses are judged on what has arrived, and say that the twin is behind.
    """

    def __init__(self, bands: dict[str, Band], hysteresis: float):
        super().__init__(TWIN_QUANTITIES, bands, {quantity: hysteresis
                                                  for quantity in TWIN_QUANTITIES})
        self._last_check: float | None = None

    def check(self, now: float, steady: float, period: float, crank_stamp: float | None,
              tray_stamps: list[float]) -> bool:
        """Take one check's figures; False (nothing taken) before crank and trays are heard.

        ``now`` the node clock [s], ``steady`` the steady clock [s], ``period`` how often the
        checks are meant to come [s], ``crank_stamp`` the newest crank stamp heard [s],
        ``tray_stamps`` each heard tray's newest acceleration stamp [s].
        """
        late = 0.0 if self._last_check is None else max(0.0, steady - self._last_check - period)
        self._last_check = steady
        if crank_stamp is None or not tray_stamps:
            return False
        # a tray ahead of the crank: taken after it in the check, or the clock went back
        behind = max(0.0, crank_stamp - min(tray_stamps))
        self.add_values(now, (behind, late), received=now)
        return True

    def verdict(self, now: float, window: float, stale_timeout: float,
                minima: bool = True, steady_now: float | None = None) -> Verdict:
        """Return whether the twin keeps up, over the last ``window`` [s]; never STALE."""
        verdict = super().verdict(now, window, math.inf)
        behind = verdict.values.get('trays_behind_s')
        if verdict.level == OK:
            return Verdict(OK, 'keeping up' + ('' if behind is None else
                                               f': the trays {behind * 1e3:.0f} ms behind the '
                                               'crank'), verdict.values)
        return Verdict(verdict.level, f'behind: {verdict.message}; the trays and the rig are '
                       'judged on what has arrived', verdict.values)


def twin_bands_from_parameters(parameters: dict) -> tuple[dict[str, Band], float]:
    """Return the twin rule's bands and hysteresis the ``limits.twin.*`` parameters describe."""
    return ({quantity: Band(warn_max=float(parameters[f'limits.twin.{quantity}.warn_max']),
                            error_max=float(parameters[f'limits.twin.{quantity}.error_max']))
             for quantity in TWIN_QUANTITIES}, float(parameters['limits.twin.hysteresis']))


def bands_from_parameters(parameters: dict) -> dict[str, dict[str, Band]]:
    """Return per tray and quantity the :class:`Band` the ``limits.*`` parameters describe."""
    return {tray: {quantity: Band(**{bound: float(parameters[f'limits.{tray}.{quantity}.{bound}'])
                                     for bound in BOUNDS})
                   for quantity in QUANTITIES} for tray in TRAYS}


def drive_bands_from_parameters(parameters: dict) -> tuple[dict[str, Band], dict[str, float]]:
    """Return the drive's bands and hystereses the ``limits.drive.*`` parameters describe."""
    bands = {quantity: Band(warn_max=float(parameters[f'limits.drive.{quantity}.warn_max']),
                            error_max=float(parameters[f'limits.drive.{quantity}.error_max']))
             for quantity in DRIVE_QUANTITIES}
    return bands, {quantity: float(parameters[f'limits.drive.{quantity}.hysteresis'])
                   for quantity in DRIVE_QUANTITIES}


#: The peak window spans this many crank periods, so that one full cycle always lies inside it
#: even when the speed it is computed from is a few samples newer than the accelerations
#: (the crank stream runs ahead of the tray stream by the kinematics' latency).
CYCLE_MARGIN = 1.25


def cycle_window(crank_speed: float | None, fallback_window: float) -> float:
    """Return the peak window for ``crank_speed`` [rad/s]: a full cycle, or the fallback.

    The fallback applies when the crank is slower than one cycle per fallback window, stopped
    or unknown.
    """
    if crank_speed is None or not math.isfinite(crank_speed) or crank_speed == 0.0:
        return fallback_window
    return min(CYCLE_MARGIN * 2.0 * math.pi / abs(crank_speed), fallback_window)


#: The crank is at its commanded speed within this share of it (the drive's ramp ends on it).
AT_SPEED_SHARE = 0.02
#: Below this speed [rad/s] a crank commanded to rest is at rest.
AT_REST_SPEED = 0.05
#: How long trays moving with no crank speed heard is taken for the start (a subscription
#: that matched later than the trays') rather than judged without knowing the drive [s].
CRANK_GRACE_S = 5.0


class RunUp:
    """Whether the crank runs steadily at its commanded speed, or is on its way somewhere.

    A run-up or run-down (a ramp, a sweep, a stop) is a state of its own, not a fault of the
    g-levels: on the way, a value below its band (a throw number still short of its minimum)
    is where the drive is, and the status says so (``running up, 4.2 of 10 Hz``); a value
    above its band is a fault whatever the reason, and is flagged as ever. Feed the drive's
    commanded speed with :meth:`command`, where it is known (crank_driver's
    ``crank/target_speed``), and the crank's measured speed with :meth:`speed`. :meth:`state`
    says the state until the crank's speed has stayed within :data:`AT_SPEED_SHARE` of the
    command for a whole peak window (the ramp has left the peaks); from then on the trays are
    judged in full at once. Without a command (a rig's own drive,
    or before the command is heard) the crank's speed over the window is its own reference:
    a speed that changes by more than that share within a window is on its way.
    """

    def __init__(self):
        self.target: float | None = None
        self._motion_since: float | None = None
        self._fastest = _WindowPeak()
        self._slowest = _WindowPeak()     # of the negated speeds
        self._speed: float | None = None
        self._last: float | None = None
        self._first: float | None = None

    def command(self, target_speed: float | None) -> None:
        """Set the commanded crank speed [rad/s] (None: unknown)."""
        if target_speed is not None and not math.isfinite(target_speed):
            return
        self.target = None if target_speed is None else abs(target_speed)

    def heard_motion(self, now: float) -> None:
        """Note that the trays move (clock time ``now`` [s]); the first call counts."""
        if self._motion_since is None or now < self._motion_since:
            self._motion_since = now

    def restart(self) -> None:
        """Forget the speeds seen (time went back)."""
        self._fastest.clear()
        self._slowest.clear()
        self._speed = self._last = self._first = None

    def speed(self, stamp: float, crank_speed: float) -> None:
        """Feed the crank's speed [rad/s] at ``stamp`` [s]."""
        if not math.isfinite(crank_speed):
            return
        if self._last is not None and stamp < self._last:
            self.restart()
        speed = abs(crank_speed)
        self._fastest.add(stamp, speed)
        self._slowest.add(stamp, -speed)
        self._speed, self._last = speed, stamp
        self._first = stamp if self._first is None else self._first

    @staticmethod
    def _near(speed: float, reference: float) -> bool:
        if reference < AT_REST_SPEED:
            return speed < AT_REST_SPEED
        return abs(speed - reference) <= AT_SPEED_SHARE * reference

    def state(self, window: float, now: float | None = None) -> str | None:
        """Return the run-up's message, or None when the crank runs steadily at its command.

        ``window``: the peak window [s] the trays are judged over; ``now``: the clock time [s]
        (for :data:`CRANK_GRACE_S`).
        """
        if self._speed is None or self._last is None or self._first is None:
            # the trays' motion can be heard before the crank (its subscription matched
            # later): where the drive is on its way is not known, so the levels wait; for
            # ever where a drive has said where it goes, else for a start's grace
            if self.target is not None:
                return (f'the drive is commanded to {self.target / (2.0 * math.pi):.3g} Hz; '
                        'its speed not heard yet')
            if now is not None and self._motion_since is not None and \
                    now - self._motion_since < CRANK_GRACE_S:
                return "the crank's speed not heard yet"
            return None
        since = self._last - window
        fastest = self._fastest.peak(since)
        slowest = self._slowest.peak(since)
        assert fastest is not None and slowest is not None
        slowest = -slowest
        hertz = self._speed / (2.0 * math.pi)
        target = self.target
        if target is not None and target < AT_REST_SPEED and self._near(self._speed, target):
            return 'at rest, as commanded'
        reference = self._speed if target is None else target
        if target is None and self._last - self._first < window:
            # heard for less than a window, without a command: not yet known to be steady
            return f'the crank heard for {self._last - self._first:.2f} s, at {hertz:.1f} Hz'
        steady = self._near(fastest, reference) and self._near(slowest, reference)
        if steady:
            return None
        if target is None:
            how = 'running up' if self._speed >= fastest else (
                'running down' if self._speed <= slowest else 'changing speed')
            return f'{how}, {hertz:.1f} Hz'
        target_hz = target / (2.0 * math.pi)
        if target < AT_REST_SPEED:
            return f'stopping, {hertz:.1f} Hz'
        if self._near(self._speed, target):
            return f'at the commanded {target_hz:.3g} Hz, settling'
        how = 'running up' if self._speed < target else 'running down'
        return f'{how}, {hertz:.1f} of {target_hz:.3g} Hz'
