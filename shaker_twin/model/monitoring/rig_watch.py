# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Watching a real tray's accelerometer beside the twin's tray, live (the monitor's rig status).

Per tray, :class:`RigWatch` takes the accelerometer's messages (REP 145: specific force in the
sensor frame; the orientation from the message, or the ``rig.<tray>.mounting`` angles when the
message marks it unknown), turns them into the tray's acceleration in machine_frame (gravity
removed: :func:`shaker_twin.model.rig.accelerometer.machine_acceleration`), and judges:

- the measured g-levels and throw number against the tray's own bands (a
  :class:`~shaker_twin.model.monitoring.limits.TrayRule` fed with the measurement);
- the residual against the twin: first-harmonic amplitude ratios (x, z) and the phase lag of
  the measurement behind the twin's tray acceleration at the same stamps (interpolated between
  the twin's samples where the stamps differ), over the last ``window_cycles`` crank cycles.
  Each cycle's harmonics are fitted on their own (the least squares of
  :mod:`shaker_twin.model.rig.harmonic`, on the cycle's own time origin) and kept in a deque of
  ``window_cycles``: nothing grows with the run. The ratio is ``sqrt(sum |H_rig|^2 / sum
  |H_twin|^2)``, the lag ``-arg(sum H_rig conj(H_twin)) / omega``, as ``validate`` has them.

The level is the worst of the two, each with its hysteresis, STALE when the sensor is silent.
Unusable messages are dropped and counted by reason; nothing non-finite comes out.
"""

from collections import Counter, deque
import math

import numpy as np

from shaker_twin.model.monitoring.limits import Band, OK, PeakRule, STALE, TrayRule, Verdict, WARN
from shaker_twin.model.rig.accelerometer import (machine_acceleration, sensor_orientations,
                                                 usable_readings)
from shaker_twin.model.schema import ParameterSpec

#: Why an accelerometer message was dropped; the monitor counts each reason.
NON_FINITE = 'non-finite reading'
WRONG_FRAME = 'frame_id is not rig.<tray>.frame_id'
NOT_NEWER = 'stamp not newer than the last'
ZERO_QUATERNION = 'orientation quaternion of length 0'
#: Twin samples kept for matching [ns]: the twin runs behind the sensor by its latency.
TWIN_HORIZON_NS = 2_000_000_000
#: The widest gap between two of the twin's samples that a measurement is interpolated across
#: [ns]: across a longer one (the twin lost samples) it is dropped, not guessed.
INTERPOLATION_GAP_NS = 5_000_000
#: Measured samples waiting for the twin's at their stamp, at most.
PENDING_LIMIT = 5000
#: A stamp older than the last by more than this is a restarted clock: start again [ns].
RESET_AFTER_NS = 1_000_000_000
#: Most a crank cycle's speed may change, start to end (a share of it), for the cycle to be
#: compared: each cycle is fitted at one frequency, and on a run-up (the rig's 2 s ramp) the
#: first slow cycles compared that way showed a lag of 140-360 ms and an amplitude error of
#: 0.06-0.10 on all three trays at once, for one check (a 500 Hz soak, 2026-12-22).
STEADY_SPEED_CHANGE = 0.03
#: Fewest stamp spacings the rate is said from (:meth:`RigWatch.rate`).
RATE_MINIMUM_SPACINGS = 20
#: Over how long [s] the share of messages sent but never taken is judged (:meth:`loss_share`).
LOSS_WINDOW_S = 1.0
#: Above this share of messages not taken, the measured levels are judged on their maxima
#: only: a missing sample can hide a peak, never make one.
LOSS_SHARE_LIMIT = 0.01
#: Why a closed crank cycle was not compared with the twin; the rig status counts each reason.
SPEED_CHANGED = 'the crank speed changed'
SAMPLES_MISSING = 'samples missing'
RESIDUAL_QUANTITIES = {'amplitude_error': ('', 'amplitude error |rig/twin - 1|'),
                       'phase_lag_ms': ('ms', 'phase lag |rig behind twin|')}


def rig_parameters(trays) -> tuple[ParameterSpec, ...]:
    """Return the monitor's parameters for watching a rig's accelerometers on ``trays``."""
    return (
        ParameterSpec('rig.window_cycles', 4, '', "crank cycles the rig's first harmonic is "
                      'compared with the twin over', minimum=1, maximum=100),
        ParameterSpec('rig.expected_rate_hz', 1000.0, 'Hz', "the accelerometers' rate: under "
                      'half or over twice it is reported (0: not checked)', minimum=0.0,
                      maximum=1e5),
        ParameterSpec('limits.rig.amplitude_error.warn_max', 0.05, '', 'warn limit of |rig/twin '
                      '- 1| of the first harmonic, x or z', minimum=0.0),
        ParameterSpec('limits.rig.amplitude_error.error_max', 0.10, '', 'error limit of '
                      '|rig/twin - 1| of the first harmonic, x or z', minimum=0.0),
        ParameterSpec('limits.rig.amplitude_error.hysteresis', 0.01, '', 'how far back below '
                      'an amplitude limit the error must come to leave a level', minimum=0.0),
        ParameterSpec('limits.rig.phase_lag_ms.warn_max', 2.0, 'ms', "warn limit of the rig's "
                      '|phase lag| behind the twin', minimum=0.0),
        ParameterSpec('limits.rig.phase_lag_ms.error_max', 5.0, 'ms', 'error limit of the '
                      "rig's |phase lag| behind the twin", minimum=0.0),
        ParameterSpec('limits.rig.phase_lag_ms.hysteresis', 0.3, 'ms', 'how far back below a '
                      'lag limit the lag must come to leave a level', minimum=0.0),
        *(spec for tray in trays for spec in (
            ParameterSpec(f'rig.{tray}.frame_id', f'{tray}_imu', '', f'the frame the {tray} '
                          "tray's accelerometer names (other frames are dropped)"),
            *(ParameterSpec(f'rig.{tray}.mounting.{angle}', 0.0, 'rad', f'{angle} of the {tray} '
                            "tray's accelerometer in machine_frame, where its messages mark the "
                            'orientation unknown', minimum=-math.pi, maximum=math.pi)
              for angle in ('roll', 'pitch', 'yaw')))),
    )


class _Cycle:
    """One crank cycle's matched samples of the rig and the twin, fitted when it closes.

    At most one cycle of samples (a hundred at 1 kHz and 10 Hz): numpy once per cycle, not
    per message, which at the monitor's few messages per callback cost more than the rest.
    """

    def __init__(self, start: int, speed: float):
        self.start, self.speed = start, speed
        self.stamps: list[int] = []
        self.values: list[tuple[float, float, float, float]] = []   # rig x, z; twin x, z

    def harmonics(self, end: int) -> np.ndarray | None:
        """Return the cycle's complex first harmonics: rig x, rig z, twin x, twin z (or None).

        None for a cycle with a hole in it (up to ``end`` [ns]): samples missing on either
        side (the twin fell behind and lost some, the rig's link dropped some). Over part of a
        cycle the tray's higher harmonics leak into the first one's fit, and the residual would
        charge the rig with what is missing.
        """
        if len(self.stamps) < 10:
            return None
        stamps = np.asarray(self.stamps, np.int64)
        spacing = np.diff(stamps)
        hole = max(INTERPOLATION_GAP_NS, 3 * int(np.median(spacing)))
        if np.max(np.diff(np.concatenate([[self.start], stamps, [end]]))) > hole:
            return None
        phase = self.speed * (stamps - self.start) * 1e-9
        basis = np.column_stack([np.ones(len(phase)), np.cos(phase), np.sin(phase)])
        gram = basis.T @ basis
        if abs(np.linalg.det(gram)) < 1e-9 * gram[0, 0] ** 3:
            return None
        _, cos, sin = np.linalg.solve(gram, basis.T @ np.asarray(self.values))
        return cos - 1j * sin


class RigWatch:
    """One tray's accelerometer against its bands and against the twin (module docstring)."""

    def __init__(self, tray: str, bands: dict[str, Band], deck_angle: float, hysteresis: float,
                 parameters: dict, mounting: np.ndarray):
        self.tray = tray
        self.frame_id = parameters[f'rig.{tray}.frame_id']
        self.mounting = mounting
        self.window_cycles = int(parameters['rig.window_cycles'])
        self.expected_rate = float(parameters['rig.expected_rate_hz'])
        self.measured = TrayRule(tray, bands, deck_angle, hysteresis, keep_recent=False)
        self.residual = PeakRule(
            RESIDUAL_QUANTITIES,
            {quantity: Band(warn_max=parameters[f'limits.rig.{quantity}.warn_max'],
                            error_max=parameters[f'limits.rig.{quantity}.error_max'])
             for quantity in RESIDUAL_QUANTITIES},
            {quantity: parameters[f'limits.rig.{quantity}.hysteresis']
             for quantity in RESIDUAL_QUANTITIES})
        self.dropped: Counter[str] = Counter()
        #: closed cycles not compared, by reason (SPEED_CHANGED, SAMPLES_MISSING): a status
        #: that stays "comparing with the twin" says why
        self.cycles_refused: Counter[str] = Counter()
        self._refused_since_compared: Counter[str] = Counter()
        self.received = 0
        self.orientation_from = ''
        self._last_stamp: int | None = None
        self._twin: deque[tuple[int, float, float]] = deque()
        self._pending: deque[tuple[int, float, float]] = deque()
        self._cycle: _Cycle | None = None
        self._cycles: deque[np.ndarray] = deque(maxlen=self.window_cycles)
        self._speeds: deque[float] = deque(maxlen=self.window_cycles)
        #: spacings of the accepted messages' stamps since the rate was last said [ns]
        self._spacings: list[np.ndarray] = []
        self._last_rate: float | None = None
        #: messages the accelerometer sent that never reached the monitor (None: not known)
        self.not_taken: int | None = None
        #: (clock time, messages taken, messages sent but not taken) per batch, recent ones
        self._losses: deque[tuple[float, int, int]] = deque()

    # -- input ----------------------------------------------------------------------------

    def add_twin(self, stamp: int, acceleration_x: float, acceleration_z: float) -> None:
        """Feed one of the twin's tray accelerations (its stamp in ns)."""
        if self._twin and stamp <= self._twin[-1][0]:
            if self._twin[-1][0] - stamp > RESET_AFTER_NS:
                self._twin.clear()       # its clock restarted
            else:
                return
        self._twin.append((stamp, acceleration_x, acceleration_z))
        while self._twin[0][0] < stamp - TWIN_HORIZON_NS:
            self._twin.popleft()

    def add_imus(self, stamps: np.ndarray, frame_ok: np.ndarray, orientation: np.ndarray,
                 orientation_unknown: np.ndarray, specific_force: np.ndarray,
                 received: float) -> tuple[np.ndarray, np.ndarray]:
        """Feed a batch of accelerometer messages, in arrival order.

        ``stamps`` (N,) [ns], ``frame_ok`` (N,) whether each names ``frame_id``, orientation (N,
        4), its unknown flags (N,), specific force (N, 3); ``received`` is the clock time of
        arrival [s], for staleness and the rate. Returns (the accepted messages' index, their
        accelerations (M, 3) in machine_frame). The others are dropped and counted by reason.
        """
        usable, finite, zero = usable_readings(frame_ok, orientation, orientation_unknown,
                                               specific_force)
        named = frame_ok & finite
        # not newer than the newest accepted before it (the running maximum)
        lowest = np.iinfo(np.int64).min
        candidates = np.where(usable, stamps, lowest)
        previous = np.maximum.accumulate(np.concatenate([
            [self._last_stamp if self._last_stamp is not None else lowest], candidates]))[:-1]
        older = usable & (stamps <= previous)
        restarts = older & (previous - stamps > RESET_AFTER_NS)
        if np.any(restarts):
            # a restarted clock (a looping replay): what came before it, then start again
            first = int(np.argmax(restarts))
            parts = [(stamps[:first], frame_ok[:first], orientation[:first],
                      orientation_unknown[:first], specific_force[:first]),
                     (stamps[first:], frame_ok[first:], orientation[first:],
                      orientation_unknown[first:], specific_force[first:])]
            before = self.add_imus(*parts[0], received)
            self._restart()
            after = self.add_imus(*parts[1], received)
            return (np.concatenate([before[0], after[0] + first]),
                    np.vstack([before[1], after[1]]))
        self.received += len(stamps)
        for reason, mask in ((NON_FINITE, ~finite), (WRONG_FRAME, finite & ~frame_ok),
                             (ZERO_QUATERNION, named & zero), (NOT_NEWER, older)):
            dropped = int(np.count_nonzero(mask))
            if dropped:
                self.dropped[reason] += dropped
        keep = np.flatnonzero(usable & ~older)
        if not len(keep):
            return keep, np.empty((0, 3))
        rotation = sensor_orientations(orientation[keep], orientation_unknown[keep],
                                       self.mounting)
        self.orientation_from = 'mounting' if orientation_unknown[keep[-1]] else 'message'
        acceleration = machine_acceleration(specific_force[keep], rotation)
        kept_stamps = stamps[keep].tolist()
        add = self.measured.add
        x_values, z_values = acceleration[:, 0].tolist(), acceleration[:, 2].tolist()
        for stamp, x, z in zip(kept_stamps, x_values, z_values):
            add(stamp * 1e-9, x, z, received=received)
        self._pending.extend(zip(kept_stamps, x_values, z_values))
        while len(self._pending) > PENDING_LIMIT:
            self._pending.popleft()
            self.dropped['no twin sample at its stamp'] += 1
        # the rate by the stamps, not by arrival: a starved rig or monitor delivers a second's
        # messages in a burst, or none for a while, and the sensor's rate is the same
        spaced = stamps[keep] if self._last_stamp is None else \
            np.concatenate([[self._last_stamp], stamps[keep]])
        if len(spaced) > 1:
            self._spacings.append(np.diff(spaced))
        self._last_stamp = kept_stamps[-1]
        return keep, acceleration

    def note_losses(self, taken: int, lost: int, now: float) -> None:
        """Count a batch of ``taken`` messages and ``lost`` ones, at clock time ``now``.

        ``lost``: the messages the publisher sent before them that the monitor never took (gaps
        in its sequence numbers), lost while the monitor was behind (its queue overflowed) or
        on the link. Above
        :data:`LOSS_SHARE_LIMIT` of the last :data:`LOSS_WINDOW_S` the verdict says so instead
        of judging the rig's troughs on the rest.
        """
        self.not_taken = (self.not_taken or 0) + lost
        losses = self._losses
        losses.append((now, taken, lost))
        while losses and (losses[0][0] < now - LOSS_WINDOW_S or losses[0][0] > now):
            losses.popleft()          # old, or from before the clock went back

    @property
    def waiting(self) -> int:
        """Return how many measurements wait for the twin's samples at their stamps."""
        return len(self._pending)

    def loss_share(self) -> float:
        """Return the share of the recent messages sent that the monitor never took."""
        taken = sum(entry[1] for entry in self._losses)
        lost = sum(entry[2] for entry in self._losses)
        return lost / (taken + lost) if lost else 0.0

    def _restart(self) -> None:
        self._last_stamp = None
        self._spacings.clear()
        self.measured.restart()
        self._pending.clear()
        self._twin.clear()
        self._cycle = None
        self._cycles.clear()
        self._speeds.clear()
        self._refused_since_compared.clear()

    # -- the residual -----------------------------------------------------------------------

    def match(self, crank_speed: float | None) -> None:
        """Pair the waiting measurements with the twin at their stamps; close finished cycles.

        ``crank_speed`` [rad/s] sets a new cycle's period and phase (None: no fit yet).
        """
        twin, pending = self._twin, self._pending
        stamps, values = [], []
        while pending and twin:
            stamp, rig_x, rig_z = pending[0]
            while len(twin) > 1 and twin[1][0] <= stamp:
                twin.popleft()
            if twin[0][0] > stamp:
                pending.popleft()          # before anything the twin still has
                self.dropped['no twin sample at its stamp'] += 1
                continue
            if twin[0][0] == stamp:
                twin_x, twin_z = twin[0][1], twin[0][2]
            elif len(twin) > 1:
                (t0, x0, z0), (t1, x1, z1) = twin[0], twin[1]
                if t1 - t0 > INTERPOLATION_GAP_NS:
                    pending.popleft()
                    self.dropped['no twin sample at its stamp'] += 1
                    continue
                share = (stamp - t0) / (t1 - t0)
                twin_x, twin_z = x0 + share * (x1 - x0), z0 + share * (z1 - z0)
            else:
                break                      # the twin's sample after it has not come yet
            pending.popleft()
            stamps.append(stamp)
            values.append((rig_x, rig_z, twin_x, twin_z))
        if not stamps or not crank_speed or not math.isfinite(crank_speed):
            return
        speed = abs(crank_speed)
        for stamp, value in zip(stamps, values):
            if self._cycle is not None and stamp >= self._cycle.start + 2e9 * math.pi / \
                    self._cycle.speed:
                self._close_cycle(int(self._cycle.start + 2e9 * math.pi / self._cycle.speed),
                                  speed)
            if self._cycle is None:
                self._cycle = _Cycle(stamp, speed)
            self._cycle.stamps.append(stamp)
            self._cycle.values.append(value)

    def _close_cycle(self, end: int, speed: float) -> None:
        """Fit the cycle that ends at ``end`` [ns], the crank at ``speed`` [rad/s] by then.

        A cycle over which the speed changed by more than :data:`STEADY_SPEED_CHANGE` (a
        run-up, a run-down) is not compared: one frequency does not describe it.
        """
        assert self._cycle is not None
        steady = abs(speed - self._cycle.speed) <= STEADY_SPEED_CHANGE * self._cycle.speed
        harmonics = self._cycle.harmonics(end) if steady else None
        refused = SPEED_CHANGED if not steady else SAMPLES_MISSING if harmonics is None else None
        if refused:
            self.cycles_refused[refused] += 1
            self._refused_since_compared[refused] += 1
        if harmonics is not None and abs(harmonics[2]) > 0 and abs(harmonics[3]) > 0:
            self._refused_since_compared.clear()
            self._cycles.append(harmonics)
            self._speeds.append(self._cycle.speed)
            figures = self.figures()
            if figures:
                self.residual.add_values(end * 1e-9, (
                    max(abs(figures['amplitude_ratio_x'] - 1),
                        abs(figures['amplitude_ratio_z'] - 1)),
                    abs(figures['phase_lag_ms'])), received=self.measured.last_received)
        self._cycle = None

    def figures(self) -> dict:
        """Return the windowed amplitude ratios, phase lag [ms] and the cycles behind them."""
        if not self._cycles:
            return {}
        harmonics = np.array(self._cycles)
        power = np.sum(np.abs(harmonics) ** 2, axis=0)
        cross = np.sum(harmonics[:, 0] * np.conj(harmonics[:, 2])
                       + harmonics[:, 1] * np.conj(harmonics[:, 3]))
        speed = float(np.mean(self._speeds))
        return {'amplitude_ratio_x': math.sqrt(power[0] / power[2]),
                'amplitude_ratio_z': math.sqrt(power[1] / power[3]),
                'phase_lag_ms': -math.atan2(cross.imag, cross.real) / speed * 1e3,
                'cycles': len(self._cycles)}

    # -- the verdict ------------------------------------------------------------------------

    def rate(self) -> float | None:
        """Return the messages' rate by their stamps since the last call [Hz] (None: too few).

        One over the median spacing of consecutive stamps: what the sensor samples at, however
        its messages arrive (a burst after a stall, a pause, some lost on the way: a lost
        message makes one spacing longer, and the median passes over it).
        """
        count = sum(len(spacing) for spacing in self._spacings)
        if count < RATE_MINIMUM_SPACINGS:
            return None
        median = float(np.median(np.concatenate(self._spacings)))
        self._spacings.clear()
        return 1e9 / median if median > 0 else None

    def heard(self, steady: float) -> None:
        """Note whether accelerometer samples came since the last call (PeakRule.heard)."""
        self.measured.heard(steady)

    def verdict(self, now: float, window: float, stale_timeout: float,
                minima: bool = True, steady_now: float | None = None) -> Verdict:
        """Return the rig status's verdict at clock time ``now`` (the worst of both judgements).

        ``minima`` False judges the measured levels' maxima only (a run-up, as the trays');
        ``steady_now`` as for PeakRule.verdict.
        """
        share = self.loss_share()
        # with messages missing, a trough may be a hole in the data: the maxima still hold
        measured = self.measured.verdict(now, window, stale_timeout,
                                         minima and share <= LOSS_SHARE_LIMIT, steady_now)
        values = {'measured_peak_horizontal_g': measured.values.get('horizontal_g'),
                  'measured_peak_vertical_g': measured.values.get('vertical_g'),
                  'measured_throw_number': measured.values.get('throw_number'),
                  'amplitude_ratio_x': None, 'amplitude_ratio_z': None,
                  'phase_lag_ms': None, 'cycles': 0}
        if measured.level == STALE:
            self._cycles.clear()
            return Verdict(STALE, measured.message, values)
        figures = self.figures()
        values.update(figures)
        level, messages = measured.level, [] if measured.level == OK else [measured.message]
        rate = self.rate()
        if rate is not None:
            self._last_rate = rate
        values['rate_hz'] = self._last_rate
        if self.expected_rate and self._last_rate is not None and not (
                0.5 * self.expected_rate <= self._last_rate <= 2.0 * self.expected_rate):
            level = max(level, WARN)
            messages.append(f'{self._last_rate:.0f} messages a second, expected '
                            f'{self.expected_rate:g} (rig.expected_rate_hz)')
        refused = self._refused_since_compared
        left_out = sum(refused.values())
        # why the closed cycles since the last one compared were left out, if any were
        reasons = f'{left_out} cycles not compared (' + ', '.join(
            f'{why}: {count}' for why, count in sorted(refused.items())) + ')'
        # a window's worth of cycles left out in a row since the last one compared: the
        # comparison cannot judge now (the twin or the link losing samples), so its figures,
        # that old, are said but no fault (a fault mended meanwhile would still show)
        judging = left_out < self.window_cycles
        if figures and self.residual.last_stamp is not None and judging:
            residual = self.residual.verdict(now, 0.0, math.inf)
            level = max(level, residual.level)
            if residual.level > OK:
                messages.append(residual.message)
        values['not_taken'] = self.not_taken
        if share > LOSS_SHARE_LIMIT:
            # not the rig's fault: said, and the levels judged on what can still be told
            messages.append(f'{share:.0%} of the accelerometer messages of the last '
                            f'{LOSS_WINDOW_S:g} s were sent but not taken (the monitor or the '
                            'link fell behind): maxima judged only')
        if figures and not judging:
            if not messages:
                messages.append('within limits')
            messages.append(f'the last {reasons}')
        if messages:
            message = '; '.join(messages)
        elif figures:
            message = 'within limits, matching the twin'
        else:
            # no cycle compared yet: say what kept the closed ones out, so that a status that
            # stays here (a starved twin losing samples) is told from one still filling
            message = 'within limits; comparing with the twin' + (
                f'; {reasons}' if refused else '')
        return Verdict(level, message, values)
