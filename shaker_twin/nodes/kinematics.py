# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``kinematics``: crank state in, tray poses, twists and accelerations out.

For every usable sample on ``crank/joint_state`` it publishes ``trays/<tray>/pose``, ``twist``
and ``accel`` for the three trays, and the drive's loads (:mod:`shaker_twin.model.drive.loads`):
``drive/crank_wrench`` (the torque driving the crank) and ``drive/frame_wrench`` (the shaking
force and moment on the frame at O), all stamped with the sample's own stamp and computed by the
pure model; the angular acceleration comes from the stream
(:class:`shaker_twin.model.mechanism.crank_stream.CrankStream`). ``linkage/markers`` shows the
mechanism
at ``marker_rate_hz``, and ``/tf_static`` places the trays' frames
(:mod:`shaker_twin.model.mechanism.frames`) where tf2_msgs is installed. Unusable samples are
dropped,
counted and reported (a throttled warning, and the ``kinematics: crank input`` status on
``/diagnostics``); nothing non-finite is ever published. A geometry that cannot assemble ends
the node at start-up (exit code 2).

The crank stream is taken raw (serialized bytes) and read with the fixed-layout decoder of
:mod:`shaker_twin.bags.cdr`, several times cheaper than rclpy's typed deserialization; a message
that decoder does not read (another encapsulation, say big-endian) goes through rclpy's own
decoder instead, so every JointState is understood. Per sample the work is then a few
microseconds of model: the node's cost is that of rclpy's publishing, measured against a node
that computes nothing in BENCHMARKS.md ("kinematics-node").
"""

from collections import Counter
import math
import sys

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import AccelStamped, PoseStamped, TwistStamped, WrenchStamped
from rclpy.node import Node
from sensor_msgs.msg import JointState
from visualization_msgs.msg import MarkerArray

from shaker_twin import topics
from shaker_twin.model.drive.loads import DriveModel, MassModel
from shaker_twin.model.mechanism.crank_stream import CrankStream, CrankStreamSettings, ESTIMATING
from shaker_twin.model.mechanism.frames import twin_frames
from shaker_twin.model.mechanism.geometry import Geometry, TRAY_HINGES, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import OK, STALE, WARN
from shaker_twin.nodes.clock import tick_timer
from shaker_twin.nodes.declare import declare
from shaker_twin.nodes.messages import (bytes_sender, crank_sample, diagnostic_array,
                                        diagnostic_status, FrameEncoder, LinkageMarkers,
                                        tf_message)
from shaker_twin.nodes.qos import STATUS, STREAM_PUBLISHER, STREAM_SUBSCRIBER, TF_STATIC
from shaker_twin.nodes.queued import take_queued
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'kinematics'
NON_FINITE_RESULT = 'model gave a non-finite result'
#: Most queued crank samples processed in one callback (see shaker_twin.nodes.queued).
DRAIN_LIMIT = 200


class KinematicsNode(Node):
    """The twin's kinematics: one crank sample in, nine tray and two drive messages out."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        #: What its status names start with: the node's name with its namespace (``monitor``;
        #: ``line2/monitor``), so two twins in two namespaces never publish the same names
        self._status_prefix = topics.status_prefix(self.get_fully_qualified_name())
        values = declare(self, NODE_PARAMETERS[NAME])
        geometry_values = {k: v for k, v in values.items() if k.startswith('geometry.')}
        self._values = values
        self._linkage = Linkage(Geometry.from_parameters(geometry_values))
        self._drive = DriveModel(self._linkage, MassModel.from_parameters(self._values))
        settings = CrankStreamSettings.from_parameters(values)
        self._stream = CrankStream.from_settings(settings)
        #: the JointState entry that is the crank (crank.joint)
        self._joint = settings.joint
        #: position-only samples that only (re)started the speed estimate: not drops
        self.estimating = 0
        frame_id = self._values['frame_id']
        self._deck_angles = {tray: self._values[f'trays.{tray}.deck_angle'] for tray in TRAYS}
        self._encoders = [FrameEncoder(frame_id, self._deck_angles[tray]) for tray in TRAYS]
        self._tray_publishers = [
            tuple(self.create_publisher(kind, topics.tray(tray, name), STREAM_PUBLISHER)
                  for kind, name in zip((PoseStamped, TwistStamped, AccelStamped),
                                        topics.TRAY_KINDS))
            for tray in TRAYS]
        self._wrench_encoder = FrameEncoder(frame_id)
        self._crank_wrench = self.create_publisher(WrenchStamped, topics.CRANK_WRENCH,
                                                   STREAM_PUBLISHER)
        self._frame_wrench = self.create_publisher(WrenchStamped, topics.FRAME_WRENCH,
                                                   STREAM_PUBLISHER)
        self._latest = None
        self.received = 0
        self.published = 0
        self.dropped: Counter[str] = Counter()
        self._dropped_reported: Counter[str] = Counter()
        self._received_reported = 0
        self._crank_subscription = self.create_subscription(
            JointState, topics.CRANK, self._on_crank, STREAM_SUBSCRIBER, raw=True)
        self._diagnostics = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, STATUS)
        self._output_publishers = [*(p for trio in self._tray_publishers for p in trio),
                                   self._crank_wrench, self._frame_wrench]
        # per tray: its encoder's pose, twist and accel packers, each with its sender
        self._tray_outputs = [
            ((encoder.pose, bytes_sender(pose)), (encoder.twist, bytes_sender(twist)),
             (encoder.accel, bytes_sender(accel)))
            for encoder, (pose, twist, accel) in zip(self._encoders, self._tray_publishers)]
        self._send_crank_wrench = bytes_sender(self._crank_wrench)
        self._send_frame_wrench = bytes_sender(self._frame_wrench)
        tick_timer(self, 1.0, self._report)
        if self._values['marker_rate_hz'] > 0.0:
            self._markers = self.create_publisher(MarkerArray, topics.MARKERS, STATUS)
            g = self._linkage.geometry
            self._marker_array = LinkageMarkers(
                {'O': (0.0, 0.0), 'F': (g.x_f, g.y_f), 'L': (g.x_l, g.y_l)}, frame_id,
                self._deck_angles, TRAY_HINGES)
            self._send_markers = bytes_sender(self._markers)
            tick_timer(self, 1.0 / self._values['marker_rate_hz'], self._publish_markers)
        self._static_frames = self._publish_static_frames(frame_id)
        margin = self._linkage.assembly.transmission_margin
        self.get_logger().info(f'geometry assembles (closest to a toggle by {margin * 1e3:.1f} '
                               f'mm), branch {self._linkage.geometry.branch}')

    def _publish_static_frames(self, frame_id: str):
        """Publish the trays' static frames on /tf_static, latched; None without tf2_msgs."""
        frames = twin_frames(self._linkage, frame_id, self._deck_angles)
        try:
            message = tf_message(frames, self.get_clock().now().to_msg())
        except LookupError:
            self.get_logger().info('tf2_msgs is not installed here: no /tf_static (the bags '
                                   'record writes carry the frames)')
            return None
        publisher = self.create_publisher(type(message), topics.TF_STATIC, TF_STATIC)
        publisher.publish(message)
        return publisher

    def _drop(self, reason: str) -> None:
        self.dropped[reason] += 1
        self.get_logger().warning(f'dropped a crank sample: {reason} '
                                  f'({sum(self.dropped.values())} dropped so far)',
                                  throttle_duration_sec=1.0)

    def _on_crank(self, payload: bytes) -> None:
        self._process(payload)
        self.drain()

    def drain(self) -> int:
        """Process the crank samples already queued (see shaker_twin.nodes.queued); count them."""
        taken = 0
        for queued in take_queued(self._crank_subscription, DRAIN_LIMIT):
            self._process(queued)
            taken += 1
        return taken

    def _process(self, payload: bytes) -> None:
        self.received += 1
        state = crank_sample(payload, self._joint)
        if isinstance(state, str):
            self._drop(state)
            return
        sec, nanosec, position, velocity = state
        resets = self._stream.resets
        # integer nanoseconds: exact differences, the same epsilon as validate's to the bit
        sample = self._stream.accept(sec * 1_000_000_000 + nanosec, position, velocity)
        if sample == ESTIMATING:
            self.estimating += 1
            return
        if isinstance(sample, str):
            self._drop(sample)
            return
        if self._stream.resets != resets:
            self.get_logger().warning('crank stamps jumped back: the clock restarted, '
                                      'starting the stream again')
        # the paper's phi and omega: the encoder's direction and offset applied, omega
        # estimated for a position-only encoder
        angle, speed, acceleration = sample.angle, sample.speed, sample.acceleration
        coefficients = self._linkage.sample_coefficients(angle)
        values = self._linkage.motion_from_coefficients(coefficients, speed, acceleration)
        torque, _, force_x, force_z, moment = self._drive.loads_from_coefficients(
            coefficients, speed, acceleration)
        # one sum for all 22 outputs: any NaN or infinity makes it non-finite (finite outputs
        # are far below where their sum could overflow: the speed is bounded)
        if not math.isfinite(sum(values) + torque + force_x + force_z + moment):
            self._drop(NON_FINITE_RESULT)
            return
        index = 0
        for (pose, send_pose), (twist, send_twist), (accel, send_accel) in self._tray_outputs:
            x, z, vx, vz, ax, az = values[index:index + 6]
            index += 6
            send_pose(pose(sec, nanosec, x, z))
            send_twist(twist(sec, nanosec, vx, vz))
            send_accel(accel(sec, nanosec, ax, az))
        self._send_crank_wrench(self._wrench_encoder.wrench(sec, nanosec, 0.0, 0.0, torque))
        self._send_frame_wrench(self._wrench_encoder.wrench(sec, nanosec, force_x, force_z,
                                                            moment))
        self.published += 1
        self._latest = (sec, nanosec, coefficients, values)

    def _publish_markers(self) -> None:
        if self._latest is None:
            return
        # the hinges of the latest sample, as computed for it: no second solve
        sec, nanosec, coefficients, values = self._latest
        hinges = {'A': coefficients[:2], 'B': values[0:2],
                  'C': (values[0] - self._linkage.geometry.l_bc, values[1]),
                  'K': values[6:8], 'Q': values[12:14]}
        self._send_markers(self._marker_array.encoded(hinges, sec, nanosec))

    def _report(self) -> None:
        new_drops = self.dropped - self._dropped_reported
        new_samples = self.received - self._received_reported
        self._dropped_reported = Counter(self.dropped)
        self._received_reported = self.received
        if new_samples == 0:
            level, message = STALE, 'no crank samples in the last second'
        elif new_drops:
            level = WARN
            message = 'dropped ' + ', '.join(f'{count} ({reason})'
                                             for reason, count in new_drops.items())
        else:
            level, message = OK, f'{new_samples} samples in the last second'
        values = {'received': self.received, 'published': self.published,
                  'dropped': sum(self.dropped.values()), 'clock_restarts': self._stream.resets,
                  'speed_estimate_starts': self.estimating,
                  # matched on this node's side: the crank's publishers, and the fewest
                  # subscribers any output has (bringup --record starts the crank on these)
                  'crank_publishers': self._crank_subscription.get_publisher_count(),
                  'output_subscribers_min': min(publisher.get_subscription_count()
                                                for publisher in self._output_publishers)}
        values.update({f'dropped: {reason}': count for reason, count in self.dropped.items()})
        status = diagnostic_status(topics.crank_input_status(self._status_prefix),
                                   'shaker_twin/kinematics', level, message, values)
        self._diagnostics.publish(diagnostic_array(self.get_clock().now().to_msg(), [status]))


def main(args=None) -> int:
    """Run the kinematics node (``ros2 run shaker_twin kinematics``)."""
    return spin_node(NAME, KinematicsNode, args)


if __name__ == '__main__':
    sys.exit(main())
