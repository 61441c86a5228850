# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``rig``: a simulated test rig, publishing what its hardware would (for demos and tests).

Its crank runs as ``crank_driver``'s does (``frequency_hz``, reached by a ramp of
``ramp_time_s``) with the geometry of its own parameters (the rig as built), and every
``1 / publish_rate_hz`` it publishes:

- the encoder on ``crank/joint_state``: joint ``crank.joint``, mounted as ``crank.direction``
  and ``crank.angle_offset`` say, wrapped to one turn and in whole ``encoder_counts``, the
  position only unless ``encoder_velocity``;
- each tray's accelerometer on ``rig/<tray>/imu`` (sensor_msgs/Imu, frame ``<tray>_imu``): REP
  145 specific force in the sensor frame that ``rig.<tray>.mounting.*`` rotates, with
  ``imu_noise_mps2`` of noise, its orientation in the message unless ``unknown_orientation``.

While ``hold`` is true the rig is at rest and publishes nothing; set false, it starts from rest,
as the crank driver does (``bringup --record --rig-sim`` holds it until the recorder hears every
topic, so the bag begins with the rig's first sample).

The faults may be set while it runs (``ros2 param set /rig fault.upper.amplitude_error 0.08``):
``fault.<tray>.amplitude_error`` (the sensor reads (1 + e) x the tray's acceleration) and
``fault.<tray>.lag_ms``. The readings are :mod:`shaker_twin.model.rig.simulation`'s, as
``rig_sim``'s are:
one rig, live or in a bag. The encoder and accelerometer samples share their stamps, as a rig
sampling them on one clock does.
"""

import math
import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from shaker_twin import topics
from shaker_twin.bags.cdr import imu_bytes, joint_state_bytes
from shaker_twin.model.mechanism.frames import imu_frame, twin_frames
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.mechanism.speed_law import DriveProfile, SampleGrid
from shaker_twin.model.rig.accelerometer import mounting_quaternion
from shaker_twin.model.rig.simulation import encoder_positions, sensor_readings
from shaker_twin.nodes.clock import steady_now_ns, tick_timer
from shaker_twin.nodes.declare import checker, declare
from shaker_twin.nodes.messages import bytes_sender, tf_message
from shaker_twin.nodes.qos import LATCHED, STREAM_PUBLISHER, TF_STATIC
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'rig'
#: Highest rate of the publishing timer [Hz] (several samples a tick, as crank_driver).
TICK_RATE_HZ = 200.0
#: Most sample time published in one tick [s]; further behind, the rig skips ahead.
MAX_CATCH_UP_S = 0.5


class RigNode(Node):
    """The simulated rig: encoder and three accelerometers, with faults set at run time."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self._values = declare(self, NODE_PARAMETERS[NAME])
        values = self._values
        self._linkage = Linkage(Geometry.from_parameters(
            {k: v for k, v in values.items() if k.startswith('geometry.')}))
        self._mountings = {tray: mounting_quaternion(values, tray) for tray in TRAYS}
        self._rng = np.random.default_rng()
        self._crank = self.create_publisher(JointState, topics.CRANK, STREAM_PUBLISHER)
        self._target = self.create_publisher(Float64, topics.CRANK_TARGET, LATCHED)
        self._imus = {tray: self.create_publisher(Imu, topics.rig_imu(tray), STREAM_PUBLISHER)
                      for tray in TRAYS}
        self._send_crank = bytes_sender(self._crank)
        self._send_imus = {tray: bytes_sender(publisher) for tray, publisher in self._imus.items()}
        # the stamps it samples on, as crank_driver's (a stepped clock moves them)
        self._grid = SampleGrid(max(1, round(1e9 / values['publish_rate_hz'])), MAX_CATCH_UP_S)
        self._profile: DriveProfile | None = None
        self.add_on_set_parameters_callback(checker(NODE_PARAMETERS[NAME]))
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._static = self._publish_static_frames()
        tick_timer(self, 1.0 / min(values['publish_rate_hz'], TICK_RATE_HZ), self._tick)

    def _publish_static_frames(self):
        """Publish the sensors' frames on /tf_static (the trays' are the kinematics node's)."""
        frames = [frame for frame in twin_frames(self._linkage, mountings=self._mountings)
                  if frame.child in {imu_frame(tray) for tray in TRAYS}]
        try:
            message = tf_message(frames, self.get_clock().now().to_msg())
        except LookupError:
            return None     # no tf2_msgs here (no ROS install)
        publisher = self.create_publisher(type(message), topics.TF_STATIC, TF_STATIC)
        publisher.publish(message)
        return publisher

    def _tick(self) -> None:
        if self._values['hold']:
            self._profile = None   # released, it starts from rest
            return
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return   # use_sim_time and no /clock yet
        steady_ns = steady_now_ns(self)
        if self._profile is None:
            self._grid.start(now_ns, steady_ns)
            self._profile = DriveProfile()
            self._profile.ramp_to(0.0, self._values['frequency_hz'], self._values['ramp_time_s'])
            self._command()
        stamps, note = self._grid.due(now_ns, steady_ns)
        if note:
            self.get_logger().warning(note, throttle_duration_sec=1.0)
        if stamps:
            self._publish(stamps)

    def _crank_at(self, times) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        profile = self._profile
        assert profile is not None
        angle, speed = np.array([profile.angle_and_speed(t) for t in times]).T
        return angle, speed, np.array([profile.angular_acceleration(t) for t in times])

    def _publish(self, stamps: list[int]) -> None:
        values = self._values
        times = [self._grid.seconds(stamp) for stamp in stamps]
        crank = self._crank_at(times)
        angle, speed, _ = crank
        positions = encoder_positions(angle, int(values['encoder_counts']),
                                      int(values['crank.direction']),
                                      values['crank.angle_offset'])
        seconds = [divmod(stamp, 1_000_000_000) for stamp in stamps]
        joint = values['crank.joint']
        for (sec, nanosec), position, rate in zip(seconds, positions.tolist(), speed.tolist()):
            self._send_crank(joint_state_bytes(
                sec, nanosec, joint, position,
                int(values['crank.direction']) * rate if values['encoder_velocity'] else None))
        known = not values['unknown_orientation']
        # one linkage solution for every sensor that sees the same crank state (no lag, most)
        motions = {}
        for tray, send in self._send_imus.items():
            lag = values[f'fault.{tray}.lag_ms'] * 1e-3
            if lag not in motions:
                # the sensor sees the crank lag seconds ago (at rest before the start)
                seen = self._crank_at([max(t - lag, 0.0) for t in times]) if lag else crank
                motions[lag] = self._linkage.solve(*seen)
            forces = sensor_readings(
                motions[lag].tray(tray).acceleration, self._mountings[tray],
                values[f'fault.{tray}.amplitude_error'], values['imu_noise_mps2'], self._rng)
            frame = imu_frame(tray)
            for (sec, nanosec), force in zip(seconds, forces):
                send(imu_bytes(sec, nanosec, frame, self._mountings[tray], force, known))

    def _on_parameters_set(self, parameters) -> None:
        for parameter in parameters:
            self._values[parameter.name] = parameter.value
            if parameter.name.startswith('fault.'):
                self.get_logger().info(f'fault: {parameter.name} = {parameter.value:g}')
        changed = {parameter.name for parameter in parameters}
        if self._profile is not None and changed & {'frequency_hz', 'ramp_time_s'}:
            time = self._grid.seconds(self._grid.next_ns)
            self._profile.ramp_to(time, float(self._values['frequency_hz']),
                                  float(self._values['ramp_time_s']))
            self._command()

    def _command(self) -> None:
        """Say where the rig's drive is going (as crank_driver does)."""
        self._target.publish(Float64(data=2.0 * math.pi * float(self._values['frequency_hz'])))


def main(args=None) -> int:
    """Run the rig node (``ros2 run shaker_twin rig``)."""
    return spin_node(NAME, RigNode, args)


if __name__ == '__main__':
    sys.exit(main())
