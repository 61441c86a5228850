# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``monitor``: tray accelerations in, one g-level diagnostic per tray out on ``/diagnostics``.

The rules are :mod:`shaker_twin.model.monitoring.limits` (peaks over the last crank cycle, bands
with
hysteresis, STALE after ``stale_timeout_s`` without data); this node only feeds them and
publishes what they say: about once a second, and at once when a tray's level changes (levels
are evaluated every :data:`CHECK_PERIOD`). Every time it uses is the node clock's, so it follows
``/clock`` under ``use_sim_time``.

Each tray's status also carries what its motion means for the material
(:mod:`shaker_twin.model.material.conveying`): the vibration angle (the principal axis of its
recent
accelerations), the regime, and the ideal-adhesion conveying speed at the crank's
frequency. Once ``drive/crank_wrench`` has been heard, a ``monitor: drive`` status judges the
peak crank torque and drive power (torque times the latest crank speed) against
``limits.drive.*``; a monitor watching only a rig's trays publishes none.

Once the crank and a tray have been heard, a ``monitor: twin`` status says whether the twin
keeps up (:class:`~shaker_twin.model.monitoring.limits.TwinRule`): how far the trays'
accelerations trail the crank, how late the monitor's own checks come. A twin that falls
behind (a busy machine, a stopped process) is WARN there, and the trays' and the rig's
statuses, judged on what has arrived, say so in their messages: its lag is never a fault of
the machine or the rig.

Its five streams (three trays, the crank, the torque) and the rig's accelerometers are taken
raw, by polling at each check from a hidden reader node no executor spins (no wake-up per
message, and what has arrived by a check is judged at it), and read with the fixed-layout
decoders of :mod:`shaker_twin.bags.cdr`; a payload those do not read (another encapsulation)
goes through rclpy's own decoder.
"""

from collections import Counter
import math
import sys
import time
from typing import Iterable

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from shaker_twin import topics
from shaker_twin.bags.cdr import fixed_sample, FrameEncoder
from shaker_twin.bags.errors import BagError
from shaker_twin.bags.sequence import SequenceGaps

from shaker_twin.model.material.conveying import ideal_speed, ONE_HOP_LIMIT, regime
from shaker_twin.model.mechanism.crank_stream import CrankStream
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import (bands_from_parameters, cycle_window,
                                                 drive_bands_from_parameters, DriveRule, OK,
                                                 PeakRule, RunUp, STALE, TrayRule,
                                                 twin_bands_from_parameters, TwinRule, Verdict)
from shaker_twin.model.monitoring.rig_watch import RigWatch
from shaker_twin.model.rig.accelerometer import mounting_quaternion
from shaker_twin.nodes.clock import tick_timer
from shaker_twin.nodes.declare import declare
from shaker_twin.nodes.messages import (bytes_sender, crank_sample, diagnostic_array,
                                        diagnostic_status, imu_rows)
from shaker_twin.nodes.qos import LATCHED, STATUS, STREAM_PUBLISHER, STREAM_SUBSCRIBER
from shaker_twin.nodes.queued import (polled_node, polled_subscription, take_queued,
                                      take_queued_with_info)
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'monitor'
#: A crank stamp this far behind the newest one [s] is time that went back (not reordering).
TIME_JUMP_S = 0.001
ACCEL = 'geometry_msgs/msg/AccelStamped'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
#: Where the fields the monitor reads lie among each layout's doubles (shaker_twin.bags.cdr).
LINEAR_X, LINEAR_Z, TORQUE_Y = 0, 2, 4
#: How often levels and staleness are evaluated [s]; the diagnostics go out about once a
#: second, and at once (within this period) on a level change.
CHECK_PERIOD = 0.05
#: Most messages of a stream taken at one check (5 s at 1 kHz: the streams' depth).
DRAIN_LIMIT = 5000
PUBLISH_PERIOD = 1.0


class MonitorNode(Node):
    """Per-tray g-level diagnostics from ``trays/<tray>/accel``."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        #: What its status names start with: the node's name with its namespace (``monitor``;
        #: ``line2/monitor``), so two twins in two namespaces never publish the same names
        self._status_prefix = topics.status_prefix(self.get_fully_qualified_name())
        self._values = declare(self, NODE_PARAMETERS[NAME])
        bands = bands_from_parameters(self._values)
        self._rules = {tray: TrayRule(tray, bands[tray],
                                      self._values[f'trays.{tray}.deck_angle'],
                                      self._values['limits.hysteresis']) for tray in TRAYS}
        self._drive_rule = DriveRule(*drive_bands_from_parameters(self._values))
        #: whether the twin keeps up (``monitor: twin``): its lag is said there, as its own
        self._twin_rule = TwinRule(*twin_bands_from_parameters(self._values))
        # a rig's accelerometers, watched once heard (module docstring, "Rig in the loop")
        self._rig = {tray: RigWatch(tray, bands[tray], self._values[f'trays.{tray}.deck_angle'],
                                    self._values['limits.hysteresis'], self._values,
                                    tuple(mounting_quaternion(self._values, tray).tolist()))
                     for tray in TRAYS}
        self._rig_heard: set[str] = set()
        self._rig_encoder = FrameEncoder('machine_frame')
        # the crank's speed, estimated as the kinematics node does for a position-only encoder;
        # a short parabola (5 ms): the monitor needs the period, not the twin's precision
        self._crank_stream = CrankStream(nanoseconds=True, position_window=0.005)
        self._joint = self._values['crank.joint']
        self._verdicts = {}
        #: samples refused per subject (tray or drive): non-finite, or overflowing
        self._dropped: Counter[str] = Counter()
        self._crank_speed: float | None = None
        #: the newest crank stamp heard [s]: a step back is a jump of time, said once
        self._newest_crank: float | None = None
        #: where the drive is commanded to (crank/target_speed): a run-up is no fault
        self._run_up = RunUp()
        #: crank torques heard before the first crank speed (nothing to judge power by yet)
        self._early_torques = 0
        self._last_published = -math.inf
        #: The node clock at the last check: what a sample counts as received at, for
        #: staleness (to CHECK_PERIOD; reading the clock per callback cost more than the rule).
        self._checked_at = self._now()
        #: the steady clock at the last check: staleness must hold on it too (PeakRule.stale)
        self._checked_steady = time.monotonic()
        # a subscriber that has just matched (bringup's table, rqt) gets the statuses at once,
        # not at the next second: /diagnostics is volatile, so it missed the earlier ones
        self._publisher = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS, STATUS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched))
        # the tray and drive streams' sequence numbers: samples a busy machine's best-effort
        # link dropped leave their window judged by its maxima (PeakRule.note_lost)
        self._sequences = {subject: SequenceGaps() for subject in (*TRAYS, 'drive')}
        self.create_subscription(Float64, topics.CRANK_TARGET, self._on_target, LATCHED)
        # every stream is taken in batches at each check (CHECK_PERIOD), not message by
        # message: the subscriptions are on a reader node that no executor spins, so a message
        # costs its decoding and not an executor wake-up (which at 3 kHz of accelerometers cost
        # more than all the rest of the rig watching: BENCHMARKS.md, "rig"), and what has
        # arrived by a check is judged at that check, however busy the machine
        self._reader = polled_node(self, f'{NAME}_reader')
        self._accel_subscriptions = {tray: polled_subscription(
            self._reader, AccelStamped, topics.TRAY_ACCELERATIONS[tray], STREAM_SUBSCRIBER)
            for tray in TRAYS}
        self._crank_subscription = polled_subscription(self._reader, JointState, topics.CRANK,
                                                       STREAM_SUBSCRIBER)
        self._wrench_subscription = polled_subscription(
            self._reader, WrenchStamped, topics.CRANK_WRENCH, STREAM_SUBSCRIBER)
        self._imu_sequences = {tray: SequenceGaps() for tray in TRAYS}
        self._imu_subscriptions = {tray: polled_subscription(
            self._reader, Imu, topics.rig_imu(tray), STREAM_SUBSCRIBER) for tray in TRAYS}
        self._rig_accels = {tray: self.create_publisher(AccelStamped, topics.rig_accel(tray),
                                                        STREAM_PUBLISHER) for tray in TRAYS}
        self._send_rig_accels = {tray: bytes_sender(publisher)
                                 for tray, publisher in self._rig_accels.items()}
        tick_timer(self, CHECK_PERIOD, self._check)

    def _on_matched(self, status) -> None:
        if status.current_count_change > 0 and self._verdicts:
            self._publish()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_cranks(self, payloads: tuple[bytes, ...]) -> None:
        """Take crank samples, oldest first: the crank's speed and the run-up's."""
        # with velocities only the newest speed matters: the last usable one, decoded first
        for newest in range(len(payloads) - 1, -1, -1):
            state = crank_sample(payloads[newest], self._joint)
            if not isinstance(state, str):
                break
        else:
            return
        stamp = state[0] + state[1] * 1e-9
        if self._newest_crank is not None and stamp < self._newest_crank - TIME_JUMP_S:
            # each window restarts by itself when its stamps go back (limits, rig_watch): said
            # once here, for the crank's
            self.get_logger().warning(
                f'time went back {self._newest_crank - stamp:.3g} s (a looping replay, a '
                'restarted clock): the peak windows, the run-up and the rig watch start again')
        self._newest_crank = stamp
        if state[3] is not None:
            self._crank_speed = state[3]
            self._run_up.speed(stamp, state[3])
            return
        # positions only: every sample through the estimator, in order (each decoded once)
        for state in [*(crank_sample(p, self._joint) for p in payloads[:newest]), state]:
            if isinstance(state, str):
                continue
            sample = self._crank_stream.accept(state[0] * 1_000_000_000 + state[1], state[2],
                                               state[3])
            if not isinstance(sample, str):
                self._crank_speed = sample.speed
                self._run_up.speed(state[0] + state[1] * 1e-9, sample.speed)

    def _on_target(self, message: Float64) -> None:
        speed = message.data
        if not math.isfinite(speed):
            self.get_logger().warning(f'{topics.CRANK_TARGET}: ignored a non-finite command')
            return
        self._run_up.command(speed)
        self.get_logger().info(f'the drive is commanded to {abs(speed) / (2 * math.pi):.3g} '
                               'Hz: the trays are judged once the crank is there')

    @staticmethod
    def _sample(msgtype: str, message_class, payload: bytes) -> tuple[int, tuple] | None:
        """Return (stamp [ns], the layout's doubles) of a serialized message, or None.

        Integer nanoseconds: a stamp through float seconds is off by up to 256 ns at today's
        epoch, and the rig watching matches the twin's samples to the accelerometer's by stamp.
        """
        try:
            stamp_ns, doubles = fixed_sample(msgtype, payload)
        except BagError:
            try:
                message = deserialize_message(payload, message_class)
            except Exception:  # noqa: B902 - rclpy raises several types for bad bytes
                return None
            stamp = message.header.stamp
            stamp_ns = stamp.sec * 1_000_000_000 + stamp.nanosec
            first, second = (message.accel.linear, message.accel.angular) \
                if msgtype == ACCEL else (message.wrench.force, message.wrench.torque)
            doubles = (first.x, first.y, first.z, second.x, second.y, second.z)
        return stamp_ns, doubles

    def _lost_before(self, subject: str, rule: PeakRule, info: dict | None) -> None:
        """Count a sample's sequence number; tell the rule of samples lost before it."""
        sequence = self._sequences[subject]
        lost = sequence.lost
        sequence.take(None if info is None else info.get('publication_sequence_number'))
        if sequence.countable and sequence.lost > lost:
            rule.note_lost(sequence.lost - lost)

    def _on_accels(self, tray: str, taken: Iterable[tuple[bytes, dict | None]]) -> None:
        """Take a tray's accelerations from the twin (with their infos), oldest first."""
        rule, now = self._rules[tray], self._checked_at
        for queued, info in taken:
            self._lost_before(tray, rule, info)
            sample = self._sample(ACCEL, AccelStamped, queued)
            if sample is not None and tray in self._rig_heard:
                self._rig[tray].add_twin(sample[0], sample[1][LINEAR_X], sample[1][LINEAR_Z])
            if sample is None or not rule.add(sample[0] * 1e-9, sample[1][LINEAR_X],
                                              sample[1][LINEAR_Z], received=now):
                self._dropped[tray] += 1
                self.get_logger().warning(f'{tray} tray: dropped an unreadable or non-finite '
                                          f'acceleration ({self._dropped[tray]} so far)',
                                          throttle_duration_sec=1.0)

    def _take_imus(self) -> None:
        """Take and process what each accelerometer has queued since the last check."""
        for tray, subscription in self._imu_subscriptions.items():
            taken = list(take_queued_with_info(subscription, DRAIN_LIMIT))
            if not taken:
                continue
            # what the accelerometer sent that never got here: the gaps in its numbers
            sequence = self._imu_sequences[tray]
            sequence.publishers_seen(subscription.get_publisher_count())
            lost = sequence.lost
            for _, info in taken:
                sequence.take(info.get('publication_sequence_number'))
            self._rig[tray].note_losses(len(taken), sequence.lost - lost if sequence.countable
                                        else 0, self._checked_at)
            self._on_imu(tray, [payload for payload, _ in taken])

    def _on_imu(self, tray: str, payloads: list[bytes]) -> None:
        """Judge one accelerometer's batch; publish its accelerations where someone listens."""
        watch = self._rig[tray]
        self._rig_heard.add(tray)
        stamps, frame_ok, orientation, unknown, force, unreadable = imu_rows(
            watch.frame_id, payloads)
        if unreadable:
            watch.received += unreadable
            watch.dropped['unreadable'] += unreadable
        dropped = sum(watch.dropped.values())
        accepted, acceleration = watch.add_imus(stamps, frame_ok, orientation, unknown, force,
                                                self._checked_at)
        if sum(watch.dropped.values()) > dropped or unreadable:
            self.get_logger().warning(
                f'{tray} rig: dropped accelerometer messages ({sum(watch.dropped.values())} so '
                f'far: ' + ', '.join(f'{count} {why}' for why, count in watch.dropped.items())
                + ')', throttle_duration_sec=1.0)
        # published where someone listens (a viewer, a recorder): at 1 kHz a publish nobody
        # takes would be most of what the rig watching costs
        if len(accepted) and self._rig_accels[tray].get_subscription_count() > 0:
            send = self._send_rig_accels[tray]
            for stamp, (x, y, z) in zip(stamps[accepted].tolist(), acceleration.tolist()):
                sec, nanosec = divmod(stamp, 1_000_000_000)
                send(self._rig_encoder.accel(sec, nanosec, x, z, y))
        watch.match(self._crank_speed)

    def _on_wrenches(self, taken: Iterable[tuple[bytes, dict | None]]) -> None:
        """Take crank wrenches from the twin (with their infos), oldest first."""
        now = self._checked_at
        for queued, info in taken:
            self._lost_before('drive', self._drive_rule, info)
            sample = self._sample(WRENCH, WrenchStamped, queued)
            if sample is not None and self._crank_speed is None:
                # the kinematics' first torques can come before the crank's first speed here:
                # the start, not a fault; counted in the drive status
                self._early_torques += 1
                continue
            # the torque driving the crank is a planar moment from x towards z: -y
            if sample is None or not self._drive_rule.add(
                    sample[0] * 1e-9, -sample[1][TORQUE_Y], self._crank_speed, received=now):
                self._dropped['drive'] += 1
                self.get_logger().warning('drive: dropped a crank torque (unreadable or '
                                          'non-finite)', throttle_duration_sec=1.0)

    def _subjects(self) -> dict[str, tuple[PeakRule | RigWatch, str]]:
        # what is judged: every tray, the drive once it has been heard, each rig sensor heard
        subjects: dict[str, tuple[PeakRule | RigWatch, str]] = {}
        if self._twin_rule.samples:
            # first: the trays' and the rig's statuses say when the twin is behind
            subjects['twin'] = (self._twin_rule, 'twin')
        subjects.update({tray: (rule, f'{tray} tray') for tray, rule in self._rules.items()})
        if self._drive_rule.samples:
            subjects['drive'] = (self._drive_rule, 'drive')
        for tray in TRAYS:
            if tray in self._rig_heard:
                subjects[f'{tray} rig'] = (self._rig[tray], f'{tray} rig')
        return subjects

    def _evaluate(self, subject: str, rule: PeakRule | RigWatch, label: str) -> bool:
        """Update the subject's verdict; publish at once if its level changed."""
        window = cycle_window(self._crank_speed, self._values['window_s'])
        if isinstance(rule, TwinRule):
            window = PUBLISH_PERIOD        # the worst lag of the last second
        running_up = None
        if isinstance(rule, (TrayRule, RigWatch)):
            if isinstance(rule, TrayRule) and rule.samples:
                self._run_up.heard_motion(self._now())
            running_up = self._run_up.state(window, self._now())
        # on the way up or down, below a band is where the drive is; above one is a fault
        verdict = rule.verdict(self._now(), window, self._values['stale_timeout_s'],
                               minima=running_up is None, steady_now=self._checked_steady)
        if running_up is not None and verdict.level != STALE:
            verdict = Verdict(verdict.level, running_up if verdict.level == OK else
                              f'{verdict.message} ({running_up})', verdict.values)
        twin = self._verdicts.get('twin')
        if isinstance(rule, (TrayRule, RigWatch)) and twin is not None and twin.level > OK:
            # what it is judged on came late or not at all: the twin's fault, said so
            verdict = Verdict(verdict.level, f'{verdict.message} (the twin is behind: '
                              f'{topics.twin_status(self._status_prefix)})', verdict.values)
        previous = self._verdicts.get(subject)
        self._verdicts[subject] = verdict
        if previous is not None and previous.level == verdict.level:
            return False
        before = 'none' if previous is None else previous.level_name
        change = f'{label}: {before} -> {verdict.level_name}: {verdict.message}'
        # rclpy wants one severity per call site; waiting for the first data is no fault
        if verdict.level == OK or previous is None:
            self.get_logger().info(change)
        else:
            self.get_logger().warning(change)
        self._publish()
        return True

    def _check(self) -> None:
        self._checked_at, self._checked_steady = self._now(), time.monotonic()
        # what has arrived by now is judged now (the streams are polled: __init__)
        payloads = tuple(take_queued(self._crank_subscription, DRAIN_LIMIT))
        if payloads:
            self._on_cranks(payloads)
        for tray, subscription in self._accel_subscriptions.items():
            self._sequences[tray].publishers_seen(subscription.get_publisher_count())
            self._on_accels(tray, take_queued_with_info(subscription, DRAIN_LIMIT))
        self._sequences['drive'].publishers_seen(self._wrench_subscription.get_publisher_count())
        self._on_wrenches(take_queued_with_info(self._wrench_subscription, DRAIN_LIMIT))
        self._take_imus()
        self._twin_rule.check(self._checked_at, self._checked_steady, CHECK_PERIOD,
                              self._newest_crank, [rule.last_stamp for rule in
                                                   self._rules.values()
                                                   if rule.last_stamp is not None])
        changed = False
        for subject, (rule, label) in self._subjects().items():
            rule.heard(self._checked_steady)
            changed |= self._evaluate(subject, rule, label)
        since = self._now() - self._last_published
        # a clock gone back (a stepped wall clock, a looping /clock) is a second's end too
        if not changed and (since >= PUBLISH_PERIOD or since < 0.0):
            self._publish()

    def _publish(self) -> None:
        now = self.get_clock().now()
        window = cycle_window(self._crank_speed, self._values['window_s'])
        frequency = None if self._crank_speed is None else self._crank_speed / (2 * math.pi)
        statuses = []
        for subject, (rule, label) in self._subjects().items():
            verdict = self._verdicts.get(subject)
            if verdict is None:
                continue
            if isinstance(rule, RigWatch):
                values = dict(verdict.values)
                values.update({'received': rule.received, 'orientation_from':
                               rule.orientation_from, 'crank_frequency_hz': frequency,
                               'dropped': sum(rule.dropped.values()),
                               **{f'dropped: {why}': count
                                  for why, count in rule.dropped.items()},
                               **{f'cycles not compared: {why}': count
                                  for why, count in rule.cycles_refused.items()}})
                statuses.append(diagnostic_status(
                    topics.rig_status(self._status_prefix, rule.tray),
                    f'shaker_twin/{rule.tray}_rig', verdict.level, verdict.message, values))
                continue
            if subject == 'twin':
                values = {'trays_behind_s': verdict.values.get('trays_behind_s'),
                          'check_late_s': verdict.values.get('check_late_s'),
                          'rig_waiting_for_twin': sum(self._rig[tray].waiting
                                                      for tray in self._rig_heard),
                          'window_s': PUBLISH_PERIOD, 'samples': rule.samples}
                statuses.append(diagnostic_status(topics.twin_status(self._status_prefix),
                                                  'shaker_twin/twin', verdict.level,
                                                  verdict.message, values))
                continue
            if subject == 'drive':
                values = {'peak_crank_torque_nm': verdict.values.get('crank_torque'),
                          'peak_drive_power_w': verdict.values.get('drive_power'),
                          'torques before the first crank speed': self._early_torques}
            else:
                values = {'peak_horizontal_g': verdict.values.get('horizontal_g'),
                          'peak_vertical_g': verdict.values.get('vertical_g'),
                          'throw_number': verdict.values.get('throw_number'),
                          **(self._conveying(rule, verdict.values.get('throw_number'),
                                             None if frequency is None else abs(frequency),
                                             window) if isinstance(rule, TrayRule) else {})}
            if isinstance(rule, TrayRule):
                # on its way to the commanded speed (the message says where), else ''
                values['run_up'] = self._run_up.state(window, self._now()) or ''
            values.update({'window_s': window, 'samples': rule.samples,
                           'dropped': self._dropped[subject], 'not_taken': rule.lost,
                           'crank_frequency_hz': frequency})
            hardware = 'drive' if subject == 'drive' else f'{subject}_tray'
            name = topics.drive_status(self._status_prefix) if subject == 'drive' else \
                topics.tray_status(self._status_prefix, subject)
            statuses.append(diagnostic_status(name, f'shaker_twin/{hardware}',
                                              verdict.level, verdict.message, values))
        self._publisher.publish(diagnostic_array(now.to_msg(), statuses))
        self._last_published = now.nanoseconds * 1e-9

    @staticmethod
    def _conveying(rule: TrayRule, throw_number: float | None, frequency: float | None,
                   window: float) -> dict[str, object]:
        """Return the tray's vibration angle, regime and ideal-adhesion speed, where known."""
        if throw_number is None:
            return {}
        # the principal axis over a whole number of cycles: one period when it is known
        angle = rule.vibration_angle(1.0 / frequency if frequency else window)
        values: dict[str, object] = {
            'regime': regime(throw_number),
            'vibration_angle_deg': None if angle is None else math.degrees(angle)}
        speed = None
        if angle is not None and frequency and throw_number <= ONE_HOP_LIMIT:
            speed = float(ideal_speed(throw_number, angle, rule.deck_angle, frequency)[0])
        values['ideal_conveying_speed_mps'] = speed
        return values

    def destroy_node(self) -> None:
        """Destroy the streams' reader node with this one."""
        self._reader.destroy_node()
        super().destroy_node()


def main(args=None) -> int:
    """Run the monitor node (``ros2 run shaker_twin monitor``)."""
    return spin_node(NAME, MonitorNode, args)


if __name__ == '__main__':
    sys.exit(main())
