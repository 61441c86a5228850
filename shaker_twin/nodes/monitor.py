# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``monitor``: tray accelerations in, one g-level diagnostic per tray out on ``/diagnostics``.

The rules are :mod:`shaker_twin.model.limits` (peaks over the last crank cycle, bands with
hysteresis, STALE after ``stale_timeout_s`` without data); this node only feeds them and
publishes what they say: about once a second, and at once when a tray's level changes (levels
are evaluated every :data:`CHECK_PERIOD`). Every time it uses is the node clock's, so it follows
``/clock`` under ``use_sim_time``.

Each tray's status also carries what its motion means for the material
(:mod:`shaker_twin.model.conveying`): the vibration angle (the principal axis of its recent
accelerations), the regime, and the ideal-adhesion conveying speed at the crank's
frequency. Once ``drive/crank_wrench`` has been heard, a ``monitor: drive`` status judges the
peak crank torque and drive power (torque times the latest crank speed) against
``limits.drive.*``; a monitor watching only a rig's trays publishes none.

Its five streams (three trays, the crank, the torque) are taken raw and read with the
fixed-layout decoders of :mod:`shaker_twin.bags.cdr`; a payload those do not read (another
encapsulation) goes through rclpy's own decoder.
"""

from collections import Counter
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, WrenchStamped
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.serialization import deserialize_message
from sensor_msgs.msg import JointState

from shaker_twin import topics
from shaker_twin.bags.cdr import fixed_sample
from shaker_twin.bags.errors import BagError

from shaker_twin.model.conveying import ideal_speed, ONE_HOP_LIMIT, regime
from shaker_twin.model.geometry import TRAYS
from shaker_twin.model.limits import (bands_from_parameters, cycle_window,
                                      drive_bands_from_parameters, DriveRule, OK, PeakRule,
                                      TrayRule)
from shaker_twin.nodes.declare import declare
from shaker_twin.nodes.messages import crank_sample, diagnostic_array, diagnostic_status
from shaker_twin.nodes.qos import STATUS, STREAM_SUBSCRIBER
from shaker_twin.nodes.queued import take_queued
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'monitor'
ACCEL = 'geometry_msgs/msg/AccelStamped'
WRENCH = 'geometry_msgs/msg/WrenchStamped'
#: Where the fields the monitor reads lie among each layout's doubles (shaker_twin.bags.cdr).
LINEAR_X, LINEAR_Z, TORQUE_Y = 0, 2, 4
#: How often levels and staleness are evaluated [s]; the diagnostics go out about once a
#: second, and at once (within this period) on a level change.
CHECK_PERIOD = 0.05
#: Most queued messages processed in one callback (see shaker_twin.nodes.queued).
DRAIN_LIMIT = 200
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
        self._verdicts = {}
        #: samples refused per subject (tray or drive): non-finite, or overflowing
        self._dropped: Counter[str] = Counter()
        self._crank_speed: float | None = None
        self._last_published = -math.inf
        #: The node clock at the last check: what a sample counts as received at, for
        #: staleness (to CHECK_PERIOD; reading the clock per callback cost more than the rule).
        self._checked_at = self._now()
        # a subscriber that has just matched (bringup's table, rqt) gets the statuses at once,
        # not at the next second: /diagnostics is volatile, so it missed the earlier ones
        self._publisher = self.create_publisher(
            DiagnosticArray, topics.DIAGNOSTICS, STATUS,
            event_callbacks=PublisherEventCallbacks(matched=self._on_matched))
        self._accel_subscriptions = {}
        for tray in TRAYS:
            self._accel_subscriptions[tray] = self.create_subscription(
                AccelStamped, topics.TRAY_ACCELERATIONS[tray],
                lambda message, tray=tray: self._on_accel(tray, message), STREAM_SUBSCRIBER,
                raw=True)
        self._crank_subscription = self.create_subscription(
            JointState, topics.CRANK, self._on_crank, STREAM_SUBSCRIBER, raw=True)
        self._wrench_subscription = self.create_subscription(
            WrenchStamped, topics.CRANK_WRENCH, self._on_wrench, STREAM_SUBSCRIBER, raw=True)
        self.create_timer(CHECK_PERIOD, self._check)

    def _on_matched(self, status) -> None:
        if status.current_count_change > 0 and self._verdicts:
            self._publish()

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_crank(self, payload: bytes) -> None:
        # only the newest speed matters: take what is queued, keep the last usable one
        for latest in reversed((payload, *take_queued(self._crank_subscription, DRAIN_LIMIT))):
            state = crank_sample(latest)
            if not isinstance(state, str):
                self._crank_speed = state[3]
                return

    @staticmethod
    def _sample(msgtype: str, message_class, payload: bytes) -> tuple[float, tuple] | None:
        """Return (stamp [s], the layout's doubles) of a serialized message, or None."""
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
        return stamp_ns * 1e-9, doubles

    def _on_accel(self, tray: str, payload: bytes) -> None:
        rule, now = self._rules[tray], self._checked_at
        for queued in (payload, *take_queued(self._accel_subscriptions[tray], DRAIN_LIMIT)):
            sample = self._sample(ACCEL, AccelStamped, queued)
            if sample is None or not rule.add(sample[0], sample[1][LINEAR_X],
                                              sample[1][LINEAR_Z], received=now):
                self._dropped[tray] += 1
                self.get_logger().warning(f'{tray} tray: dropped an unreadable or non-finite '
                                          f'acceleration ({self._dropped[tray]} so far)',
                                          throttle_duration_sec=1.0)

    def _on_wrench(self, payload: bytes) -> None:
        now = self._checked_at
        for queued in (payload, *take_queued(self._wrench_subscription, DRAIN_LIMIT)):
            sample = self._sample(WRENCH, WrenchStamped, queued)
            # the torque driving the crank is a planar moment from x towards z: -y
            if sample is None or self._crank_speed is None or not self._drive_rule.add(
                    sample[0], -sample[1][TORQUE_Y], self._crank_speed, received=now):
                self._dropped['drive'] += 1
                self.get_logger().warning('drive: dropped a crank torque (unreadable, '
                                          'non-finite, or no crank speed yet)',
                                          throttle_duration_sec=1.0)

    def _subjects(self) -> dict[str, tuple[PeakRule, str]]:
        # what is judged: every tray, and the drive once it has been heard
        subjects = {tray: (rule, f'{tray} tray') for tray, rule in self._rules.items()}
        if self._drive_rule.samples:
            subjects['drive'] = (self._drive_rule, 'drive')
        return subjects

    def _evaluate(self, subject: str, rule: PeakRule, label: str) -> bool:
        """Update the subject's verdict; publish at once if its level changed."""
        verdict = rule.verdict(
            self._now(), cycle_window(self._crank_speed, self._values['window_s']),
            self._values['stale_timeout_s'])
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
        self._checked_at = self._now()
        changed = False
        for subject, (rule, label) in self._subjects().items():
            changed |= self._evaluate(subject, rule, label)
        if not changed and self._now() - self._last_published >= PUBLISH_PERIOD:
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
            if subject == 'drive':
                values = {'peak_crank_torque_nm': verdict.values.get('crank_torque'),
                          'peak_drive_power_w': verdict.values.get('drive_power')}
            else:
                values = {'peak_horizontal_g': verdict.values.get('horizontal_g'),
                          'peak_vertical_g': verdict.values.get('vertical_g'),
                          'throw_number': verdict.values.get('throw_number'),
                          **(self._conveying(rule, verdict.values.get('throw_number'),
                                             None if frequency is None else abs(frequency),
                                             window) if isinstance(rule, TrayRule) else {})}
            values.update({'window_s': window, 'samples': rule.samples,
                           'dropped': self._dropped[subject], 'crank_frequency_hz': frequency})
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


def main(args=None) -> int:
    """Run the monitor node (``ros2 run shaker_twin monitor``)."""
    return spin_node(NAME, MonitorNode, args)


if __name__ == '__main__':
    sys.exit(main())
