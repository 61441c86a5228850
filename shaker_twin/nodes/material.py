# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``material``: what the trays deliver, live, from the trays' motion.

It follows the trays' motion at the crank's speed (``crank/joint_state``): the twin's trays
move as the linkage does; with ``motion_source: rig`` each tray's motion is scaled to what the
rig's accelerometers read (``rig/<tray>/imu``, turned into machine_frame as the monitor turns
them: ``rig.<tray>.frame_id`` and ``rig.<tray>.mounting.*``), so a degraded rig shows
degraded screening (:mod:`shaker_twin.model.material.live`). The material model
(:mod:`shaker_twin.model.material`) steps the material on the three decks in time
(:class:`~shaker_twin.model.material.flow.FlowState`): a change of feed or crank speed reaches
the products after the trays' residence times, and a steady state is exactly what
``screening`` prints. At ``update_rate_hz`` it publishes each tray's figures and each
product's flow (std_msgs/Float64, a plotter's numbers) and one ``/diagnostics`` status per
tray, ``material: <tray> tray``: OK while the tray conveys and screens as designed; WARN when
its screen is overloaded or near-size particles can seat in its holes; ERROR when it does not
convey; STALE when the crank (or, on a rig, the tray's accelerometer) is not heard for
``motion_timeout_s``. ``feed.rate`` may be set at run time. Every time it uses is the node
clock's (``use_sim_time`` follows ``/clock``).

Its inputs are taken at each update from a reader node that no executor spins, from shallow
histories: the crank's latest 20 samples, a rig tray's latest 0.4 s (``nodes/qos.py``); the
rest of a 1 kHz stream never reaches Python. It reads the accelerometers themselves, not the
monitor's ``rig/<tray>/accel``: the monitor then publishes that 3 kHz stream only for a viewer
or a recorder that asks for it.
"""

import math
import sys
import threading

from diagnostic_msgs.msg import DiagnosticArray
import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Float64

from shaker_twin import topics
from shaker_twin.model.material.flow import FlowState
from shaker_twin.model.material.live import (amplitude_scale, ConveyingTable, crank_frequency,
                                             MotionEstimate)
from shaker_twin.model.material.prediction import MaterialModel, seating_sizes, tray_verdict
from shaker_twin.model.material.properties import (decks_from_parameters,
                                                   material_from_parameters, MaterialError)
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.monitoring.limits import STALE
from shaker_twin.model.rig.accelerometer import (machine_acceleration, mounting_quaternion,
                                                 sensor_orientations, usable_readings)
from shaker_twin.nodes.clock import tick_timer
from shaker_twin.nodes.declare import checker, declare, ParameterError
from shaker_twin.nodes.messages import (crank_sample, diagnostic_array, diagnostic_status,
                                        imu_rows)
from shaker_twin.nodes.qos import MATERIAL_CRANK, MATERIAL_RIG, STATUS, STREAM_PUBLISHER
from shaker_twin.nodes.queued import polled_node, polled_subscription, take_queued
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'material'


class MaterialNode(Node):
    """The material on the three decks, following the trays' motion (module doc)."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self._status_prefix = topics.status_prefix(self.get_fully_qualified_name())
        specs = NODE_PARAMETERS[NAME]
        self._values = declare(self, specs)
        try:
            geometry = Geometry.from_parameters(
                {k: v for k, v in self._values.items() if k.startswith('geometry.')})
            self._model = MaterialModel(
                Linkage(geometry),
                {tray: self._values[f'trays.{tray}.deck_angle'] for tray in TRAYS},
                material_from_parameters(self._values), decks_from_parameters(self._values))
        except MaterialError as error:
            raise ParameterError(str(error), error.parameter) from None
        # the point mass over frequency and amplitude, once, beside the spinning node (a few
        # seconds; live.py says why): until it is done the statuses say so (STALE)
        self._table: ConveyingTable | None = None
        self._bed_table: ConveyingTable | None = None
        self._table_thread = threading.Thread(target=self._build_table, daemon=True)
        self._table_thread.start()
        self._flow_state = FlowState(self._model.flow)
        self._heard_at: dict[str, float] = {}
        self._frequency: float | None = None
        # the twin's trays move as the linkage (scale 1); a rig's are measured before use
        self._scales: dict[str, float | None] = dict.fromkeys(
            TRAYS, None if self._values['motion_source'] == 'rig' else 1.0)
        self._joint = self._values['crank.joint']
        self._feed_rate = self._values['feed.rate']
        self._source = self._values['motion_source']
        self._timeout = self._values['motion_timeout_s']
        self.add_on_set_parameters_callback(checker(specs))
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._reader = polled_node(self, f'{NAME}_reader')
        self._crank_reader = polled_subscription(self._reader, JointState, topics.CRANK,
                                                 MATERIAL_CRANK)
        self._accel_readers = {} if self._source != 'rig' else {
            tray: polled_subscription(self._reader, Imu, topics.rig_imu(tray), MATERIAL_RIG)
            for tray in TRAYS}
        self._mountings = {tray: mounting_quaternion(self._values, tray) for tray in TRAYS}
        self._figure_publishers = {(tray, figure): self.create_publisher(
            Float64, topics.material_figure(tray, figure), STREAM_PUBLISHER)
            for tray in TRAYS for figure in topics.MATERIAL_TRAY_FIGURES}
        self._product_publishers = {
            tray: self.create_publisher(Float64, topics.product_rate(tray), STREAM_PUBLISHER)
            for tray in TRAYS}
        self._status_publisher = self.create_publisher(DiagnosticArray, topics.DIAGNOSTICS, STATUS)
        self._last_update = self._now()
        self._dropped = 0
        tick_timer(self, 1.0 / self._values['update_rate_hz'], self._update)
        self.get_logger().info(
            f'following the {"rig" if self._source == "rig" else "twin"}\'s tray motion; feed '
            f'{self._feed_rate * 3600:.1f} kg/h; publishing at '
            f'{self._values["update_rate_hz"]:g} Hz')

    def _build_table(self) -> None:
        # a material that rolls or bounces conveys otherwise as a bed: a second table, blended
        # at each update by each deck's depth now (as screening blends by its steady depth);
        # built first, since the layer's table being there is what says the node is ready
        if self._model.rolls_or_bounces:
            self._bed_table = ConveyingTable(
                lambda frequencies, scales: self._model.conveying(frequencies, scales, bed=True))
        self._table = ConveyingTable(self._model.conveying)

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _on_parameters_set(self, parameters) -> None:
        for parameter in parameters:
            if parameter.name == 'feed.rate':
                self._feed_rate = float(parameter.value)
                self.get_logger().info(f'feed rate now {self._feed_rate * 3600:.1f} kg/h')

    def _take_crank(self) -> None:
        samples = [crank_sample(payload, self._joint)
                   for payload in take_queued(self._crank_reader, MATERIAL_CRANK.depth)]
        usable = [sample for sample in samples if not isinstance(sample, str)]
        if len(usable) < len(samples):
            self._dropped += len(samples) - len(usable)
            self.get_logger().warning(f'dropped {len(samples) - len(usable)} crank samples '
                                      f'without a usable {self._joint!r} joint',
                                      throttle_duration_sec=5.0)
        if not usable:
            return
        stamps = np.array([sec * 1_000_000_000 + nanosec for sec, nanosec, _, _ in usable])
        position = np.array([angle for _, _, angle, _ in usable], dtype=float)
        velocity = np.array([np.nan if speed is None else speed for *_, speed in usable],
                            dtype=float)
        frequency = crank_frequency(stamps, position, velocity)
        if frequency is not None and math.isfinite(frequency):
            self._frequency = frequency
            self._heard_at['crank'] = self._now()

    def _take_accel(self, tray: str) -> None:
        payloads = list(take_queued(self._accel_readers[tray], MATERIAL_RIG.depth))
        if not payloads or self._frequency is None:
            return
        _, named, orientation, unknown, force, _ = imu_rows(
            self._values[f'rig.{tray}.frame_id'], payloads)
        usable = usable_readings(named, orientation, unknown, force)[0]
        dropped = len(payloads) - int(np.count_nonzero(usable))
        if dropped:
            self._dropped += dropped
            self.get_logger().warning(
                f'{tray}: dropped {dropped} accelerometer messages (unreadable, non-finite, '
                f'another frame than rig.{tray}.frame_id, or no orientation)',
                throttle_duration_sec=5.0)
        if np.count_nonzero(usable) >= 8:
            acceleration = machine_acceleration(force[usable], sensor_orientations(
                orientation[usable], unknown[usable], self._mountings[tray]))
            self._scales[tray] = amplitude_scale(self._model.motions[tray], self._frequency,
                                                 acceleration[:, [0, 2]])
            self._heard_at[tray] = self._now()

    def _update(self) -> None:
        now = self._now()
        elapsed = now - self._last_update
        self._last_update = now
        if elapsed <= 0.0 or elapsed > 10.0:
            # the clock went back or jumped ahead (a replay looping, a suspended machine):
            # the flows go on from here without a step of that length
            elapsed = 0.0
        self._take_crank()
        for tray in self._accel_readers:
            self._take_accel(tray)
        crank_heard = now - self._heard_at.get('crank', -math.inf) <= self._timeout
        heard = {tray: crank_heard and (self._source != 'rig' or now - self._heard_at.get(
            tray, -math.inf) <= self._timeout) for tray in TRAYS}
        estimates: dict[str, MotionEstimate | None] = {}
        for tray in TRAYS:
            scale = self._scales[tray]
            estimates[tray] = MotionEstimate(self._frequency, scale) if heard[tray] \
                and self._frequency is not None and scale is not None else None
        if self._table is None:
            self._publish_starting()
            return
        conveying = self._table.lookup(estimates)
        if self._bed_table is not None:
            bed = self._bed_table.lookup(estimates)
            for tray in TRAYS:
                conveying[tray] = conveying[tray].blend(bed[tray],
                                                        self._flow_state.layer_share(tray))
        if elapsed > 0.0:
            self._flow_state.step(elapsed, self._feed_rate, conveying)
        statuses = []
        for tray in TRAYS:
            snapshot = self._flow_state.snapshot(tray, conveying[tray])
            deck = self._model.decks[tray]
            estimate = estimates[tray]
            if not heard[tray]:
                unheard = 'the crank' if not crank_heard else f"the {tray} tray's accelerometer"
                level, message = STALE, f'{unheard} not heard for {self._timeout:g} s'
            else:
                level, message = tray_verdict(
                    tray, snapshot, 0, deck, None,
                    seating_sizes(deck, conveying[tray], 0, self._model.material.friction),
                    self._model.material.sizes)
            rates = self._flow_state.rates[tray]
            figures = {'speed_m_s': float(conveying[tray].speed[0]),
                       'bed_depth_m': float(snapshot.bed_depth[0]),
                       'rate_in_kg_s': float(rates['in'].sum()),
                       'rate_through_kg_s': float(rates['through'].sum()),
                       'rate_over_end_kg_s': float(rates['over_end'].sum())}
            for figure, value in figures.items():
                self._figure_publishers[(tray, figure)].publish(Float64(data=value))
            self._product_publishers[tray].publish(Float64(data=figures['rate_over_end_kg_s']))
            statuses.append(diagnostic_status(
                topics.tray_status(self._status_prefix, tray), f'shaker_twin/{tray}_material',
                level, message, {
                    **figures,
                    'residence_s': float(snapshot.residence[0]) if snapshot.conveyed[0]
                    else None,
                    'held_kg': self._flow_state.held(tray),
                    'frequency_hz': None if estimate is None else estimate.frequency_hz,
                    'amplitude_scale': None if estimate is None else estimate.scale,
                    'feed_rate_kg_s': self._feed_rate if tray == 'upper' else None,
                    'dropped': self._dropped,
                    'motion_source': self._source}))
        self._status_publisher.publish(diagnostic_array(self.get_clock().now().to_msg(), statuses))

    def _publish_starting(self) -> None:
        self._status_publisher.publish(diagnostic_array(self.get_clock().now().to_msg(), [
            diagnostic_status(topics.tray_status(self._status_prefix, tray),
                              f'shaker_twin/{tray}_material', STALE,
                              'starting: computing the conveying over frequency and amplitude',
                              {'motion_source': self._source}) for tray in TRAYS]))

    def destroy_node(self) -> None:
        """Destroy the accelerations' reader node with this one."""
        self._reader.destroy_node()
        super().destroy_node()


def main(args=None) -> int:
    """Run the material node (``ros2 run shaker_twin material``)."""
    return spin_node(NAME, MaterialNode, args)


if __name__ == '__main__':
    sys.exit(main())
