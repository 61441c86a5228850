# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``crank_driver``: the simulated drive, publishing the crank state on ``crank/joint_state``.

The speed law is :class:`shaker_twin.model.mechanism.speed_law.DriveProfile`: from rest it ramps to
``frequency_hz`` over ``ramp_time_s``; a run-time change of ``frequency_hz`` (or of
``ramp_time_s``) ramps from the present speed. With ``sweep.duration_s`` > 0 it ramps to
``sweep.start_hz``, sweeps linearly to ``sweep.stop_hz`` and holds there. The angle is the exact
integral of the speed at each sample's stamp (node clock, so ``use_sim_time`` works); it is not
wrapped.

Samples lie on an exact grid of ``1 / publish_rate_hz`` in node-clock time, as an encoder
sampled at a fixed rate would give them. A timer at up to :data:`TICK_RATE_HZ` publishes every
sample that has come due, each stamped with its own grid time, so a late timer delays samples
but never loses or bunches their stamps; more than :data:`MAX_CATCH_UP_S` behind (a stalled
process), it skips ahead and says how many it skipped. A clock that was stepped (a wall clock
set back or forward, a ``/clock`` gone back) moves the grid with it: the drive goes on where
it was (:class:`~shaker_twin.model.mechanism.speed_law.SampleGrid`), and the timer ticks on the
steady clock (:mod:`shaker_twin.nodes.clock`).

While ``hold`` is true the drive is at rest and nothing is published; set false (at run time),
it starts from rest, its first sample stamped at the release. ``bringup --record`` starts it
held and releases it once the recorder hears every topic, so the bag begins with the first
crank sample.
"""

import math
import sys

from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from shaker_twin import topics
from shaker_twin.model.mechanism.speed_law import DriveProfile, SampleGrid
from shaker_twin.nodes.clock import steady_now_ns, tick_timer
from shaker_twin.nodes.declare import checker, declare
from shaker_twin.nodes.messages import bytes_sender, crank_state_bytes
from shaker_twin.nodes.qos import LATCHED, STREAM_PUBLISHER
from shaker_twin.nodes.spin import spin_node
from shaker_twin.parameters.registry import NODE_PARAMETERS

NAME = 'crank_driver'
#: Highest rate of the publishing timer [Hz]: at 1 kHz samples it publishes five per tick,
#: which saves most of rclpy's per-callback cost.
TICK_RATE_HZ = 200.0
#: Most sample time published in one tick [s]; further behind, the driver skips ahead.
MAX_CATCH_UP_S = 0.5


class CrankDriver(Node):
    """Publishes ``crank/joint_state`` at ``publish_rate_hz`` from the drive profile."""

    def __init__(self, **kwargs):
        super().__init__(NAME, **kwargs)
        self._values = declare(self, NODE_PARAMETERS[NAME])
        self._publisher = self.create_publisher(JointState, topics.CRANK,
                                                STREAM_PUBLISHER)
        self._send = bytes_sender(self._publisher)
        self._target = self.create_publisher(Float64, topics.CRANK_TARGET, LATCHED)
        # the stamps it publishes on, started with a profile (the profile None: not started)
        self._grid = SampleGrid(max(1, round(1e9 / self._values['publish_rate_hz'])),
                                MAX_CATCH_UP_S)
        self._profile: DriveProfile | None = None
        self._sweep_pending = False
        self.add_on_set_parameters_callback(checker(NODE_PARAMETERS[NAME]))
        self.add_post_set_parameters_callback(self._on_parameters_set)
        self._timer = tick_timer(self, 1.0 / min(self._values['publish_rate_hz'], TICK_RATE_HZ),
                                 self._tick)

    def _start_profile(self, now_ns: int, steady_ns: int | None) -> None:
        """Start from rest at ``now_ns``; profile times are seconds since then (no rounding)."""
        self._grid.start(now_ns, steady_ns)
        self._profile = DriveProfile()
        values = self._values
        if values['sweep.duration_s'] > 0.0:
            self._profile.ramp_to(0.0, values['sweep.start_hz'], values['ramp_time_s'])
            self._sweep_pending = True
        else:
            self._profile.ramp_to(0.0, values['frequency_hz'], values['ramp_time_s'])
        self.get_logger().info(f'ramping to {self._profile.segment.stop_hz:g} Hz over '
                               f'{values["ramp_time_s"]:g} s')
        self._command(values['sweep.stop_hz'] if self._sweep_pending else values['frequency_hz'])

    def _command(self, frequency_hz: float) -> None:
        """Say where the drive is going: the monitor judges the trays once it is there."""
        self._target.publish(Float64(data=2.0 * math.pi * frequency_hz))

    def _tick(self) -> None:
        if self._values['hold']:
            self._profile = None   # released, it starts from rest
            return
        now_ns = self.get_clock().now().nanoseconds
        if now_ns == 0:
            return  # use_sim_time and no /clock yet
        steady_ns = steady_now_ns(self)
        if self._profile is None:
            self._start_profile(now_ns, steady_ns)
        stamps, note = self._grid.due(now_ns, steady_ns)
        if note:
            self.get_logger().warning(note, throttle_duration_sec=1.0)
        for stamp_ns in stamps:
            self._publish_sample(stamp_ns)

    def _publish_sample(self, stamp_ns: int) -> None:
        time = self._grid.seconds(stamp_ns)
        profile = self._profile
        assert profile is not None   # _tick starts one before it publishes
        if self._sweep_pending and profile.settled(time):
            values = self._values
            profile.sweep(time, values['sweep.start_hz'], values['sweep.stop_hz'],
                          values['sweep.duration_s'])
            self._sweep_pending = False
            self.get_logger().info(f'sweeping {values["sweep.start_hz"]:g} -> '
                                   f'{values["sweep.stop_hz"]:g} Hz over '
                                   f'{values["sweep.duration_s"]:g} s')
        sec, nanosec = divmod(stamp_ns, 1_000_000_000)
        self._send(crank_state_bytes(sec, nanosec, *profile.angle_and_speed(time)))

    def _on_parameters_set(self, parameters) -> None:
        changed = {parameter.name for parameter in parameters}
        for parameter in parameters:
            self._values[parameter.name] = parameter.value if isinstance(
                parameter.value, bool) else float(parameter.value)
        if not changed & {'frequency_hz', 'ramp_time_s'} or self._profile is None:
            return
        # the next sample to go out starts the ramp: earlier ones are published already
        time = self._grid.seconds(self._grid.next_ns)
        self._sweep_pending = False
        self._profile.ramp_to(time, self._values['frequency_hz'], self._values['ramp_time_s'])
        self.get_logger().info(f'ramping from {self._profile.segment.start_hz:.3g} to '
                               f'{self._values["frequency_hz"]:g} Hz over '
                               f'{self._values["ramp_time_s"]:g} s')
        self._command(self._values['frequency_hz'])


def main(args=None) -> int:
    """Run the crank_driver node (``ros2 run shaker_twin crank_driver``)."""
    return spin_node(NAME, CrankDriver, args)


if __name__ == '__main__':
    sys.exit(main())
