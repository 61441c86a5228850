# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``rig_sim``: write a bag as the real test rig would, for tests and demos of ``validate``.

The crank runs at a constant frequency. The encoder samples it at ``--rate`` with timing jitter,
truncating the angle to ``--counts`` per turn and wrapping it to one turn
(:mod:`shaker_twin.model.rig.simulation`), mounted as the parameters file's ``crank.joint``,
``crank.direction`` and ``crank.angle_offset`` say (a rig built differently from the drawing:
``--params-file TRUE.yaml``), and reports the speed with a little noise, or none with ``--position-
only``. Each tray's accelerometer (``rig/<tray>/imu``, sensor_msgs/Imu) reads the model's
acceleration delayed by ``--lag-ms`` and scaled by ``1 + --amplitude-error``, as specific force
(REP 145: +g0 up at rest), rotated into its sensor frame by ``--mounting`` (roll, pitch, yaw), with
white noise; its orientation field carries the mounting, or is marked unknown with ``--unknown-
orientation``. ``--with-twin`` also writes the tray outputs the live twin would have published for
that crank stream: tray poses, twists and accelerations, and the drive wrenches (with the
parameters file's masses). ``/tf_static`` places the trays and the sensors
(:mod:`shaker_twin.model.mechanism.frames`).
"""

import argparse
import math
import sys
from typing import Sequence

import numpy as np

from shaker_twin import topics
from shaker_twin.bags.cdr import FrameEncoder, imu_bytes, joint_state_bytes
from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (add_params_file, CommandParser, new_path, non_negative,
                                     number, per_tray, positive, warn)
from shaker_twin.model.drive.loads import DriveModel
from shaker_twin.model.mechanism.crank_stream import CrankStreamSettings
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.mechanism.speed_law import MAX_FREQUENCY_HZ
from shaker_twin.model.rig.accelerometer import IDENTITY, rpy_quaternion
from shaker_twin.model.rig.simulation import accelerometer_readings, encoder_positions
from shaker_twin.model.rig.validation import crank_samples
from shaker_twin.parameters.machine import (crank_settings_from_params_file,
                                            drive_from_params_file, static_frames_from_params_file)
from shaker_twin.process import EXIT_OK

PROG = 'rig_sim'
START_NS = 1_765_000_000 * 1_000_000_000
#: Most samples per topic in one bag (an hour at 1 kHz).
MAX_SAMPLES = 3_600_000


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(prog=PROG, description=__doc__.split('\n')[2])
    parser.add_argument('-o', '--output', required=True, metavar='DIR', type=new_path,
                        help='new bag folder')
    parser.add_argument('--storage', choices=('mcap', 'sqlite3'), default='mcap')
    parser.add_argument('--duration', type=positive(MAX_SAMPLES / 1000.0), default=10.0,
                        metavar='SECONDS')
    parser.add_argument('--frequency', type=positive(MAX_FREQUENCY_HZ), default=10.0,
                        metavar='HZ')
    parser.add_argument('--rate', type=positive(20000.0), default=1000.0, metavar='HZ',
                        help='encoder and accelerometer sample rate')
    parser.add_argument('--counts', type=number(2, 2 ** 31, integer=True), default=4096,
                        help='encoder counts per turn')
    parser.add_argument('--position-only', action='store_true',
                        help='the encoder reports no velocity (the twin estimates it)')
    parser.add_argument('--jitter-us', type=non_negative(1e6), default=50.0,
                        help='RMS jitter of the sample times')
    parser.add_argument('--noise', type=non_negative(1000.0), default=0.05, metavar='MPS2',
                        help='accelerometer white noise, RMS per axis')
    parser.add_argument('--amplitude-error', action='append', default=[], metavar='TRAY=E',
                        type=per_tray(1, '--amplitude-error', 10.0),
                        help='measured = (1 + E) x model for that tray')
    parser.add_argument('--lag-ms', action='append', default=[], metavar='TRAY=MS',
                        type=per_tray(1, '--lag-ms', 1000.0),
                        help='measurement lags the model by MS for that tray')
    parser.add_argument('--mounting', action='append', default=[], metavar='TRAY=R,P,Y',
                        type=per_tray(3, '--mounting', 100.0),
                        help='sensor frame rotation in machine_frame, radians')
    parser.add_argument('--unknown-orientation', action='store_true',
                        help='mark the Imu orientation unknown (validate then needs --mounting)')
    parser.add_argument('--with-twin', action='store_true',
                        help="also write the twin's tray outputs for this crank stream")
    parser.add_argument('--twin-only', action='store_true',
                        help='write the crank and the twin outputs only, no accelerometers '
                        '(a bag as record makes of the twin)')
    add_params_file(parser, 'geometry and masses')
    parser.add_argument('--seed', type=number(0, 2 ** 32 - 1, integer=True), default=0)
    return parser


def _main(argv: Sequence[str] | None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    if args.duration * args.rate > MAX_SAMPLES:
        parser.error(f'--duration {args.duration:g} s at --rate {args.rate:g} Hz is more than '
                     f'{MAX_SAMPLES:,} samples; make a shorter bag')
    if args.duration * args.rate < 2:
        parser.error(f'--duration {args.duration:g} s at --rate {args.rate:g} Hz gives fewer '
                     'than 2 samples')
    if args.jitter_us * 1e-6 > 1.0 / args.rate:
        warn(PROG, f'--jitter-us {args.jitter_us:g} is larger than the sample period '
             f'({1e6 / args.rate:g} us): samples will often come out of order, and be put '
             'back in order')
    drive = drive_from_params_file(args.params_file)
    settings = crank_settings_from_params_file(args.params_file)
    linkage = drive.linkage
    rng = np.random.default_rng(args.seed)
    omega = 2 * math.pi * args.frequency
    count = int(args.duration * args.rate)
    nominal = np.arange(count) / args.rate
    times = nominal + rng.normal(0.0, args.jitter_us * 1e-6, count)
    times = np.maximum.accumulate(np.maximum(times, 0.0)) + np.arange(count) * 1e-9
    stamps = START_NS + np.round(times * 1e9).astype(np.int64)
    position = encoder_positions(omega * times, args.counts, settings.direction,
                                 settings.angle_offset)
    velocity = settings.direction * (omega + rng.normal(0.0, 0.001 * omega, count))
    amplitude = dict((tray, v[0]) for tray, v in args.amplitude_error)
    lag = dict((tray, v[0] * 1e-3) for tray, v in args.lag_ms)
    mounting = {tray: rpy_quaternion(*v) for tray, v in args.mounting}
    with BagWriter(args.output, args.storage) as bag:
        bag.add_topic(f'/{topics.CRANK}', 'sensor_msgs/msg/JointState')
        imu_trays = () if args.twin_only else TRAYS
        # where the trays and their sensors are, for viewers (the twin's frames and the
        # mountings this rig was given)
        bag.write_static_frames(static_frames_from_params_file(
            args.params_file, {tray: mounting.get(tray, IDENTITY) for tray in imu_trays}),
            START_NS)
        for tray in imu_trays:
            bag.add_topic(f'/{topics.rig_imu(tray)}', 'sensor_msgs/msg/Imu')
        for stamp, reading, rate in zip(stamps.tolist(), position.tolist(), velocity.tolist()):
            sec, nanosec = divmod(stamp, 1_000_000_000)
            bag.write(f'/{topics.CRANK}', stamp, joint_state_bytes(
                sec, nanosec, settings.joint, reading, None if args.position_only else rate))
        for tray in imu_trays:
            quaternion = mounting.get(tray, IDENTITY)
            # the sensor sees the crank lag seconds ago
            sensed = accelerometer_readings(
                linkage, tray, omega * (times - lag.get(tray, 0.0)), omega, 0.0, quaternion,
                amplitude.get(tray, 0.0), args.noise, rng)
            frame = f'{tray}_imu'
            for index, stamp in enumerate(stamps.tolist()):
                sec, nanosec = divmod(stamp, 1_000_000_000)
                bag.write(f'/{topics.rig_imu(tray)}', stamp,
                          imu_bytes(sec, nanosec, frame, quaternion, sensed[index],
                                    not args.unknown_orientation))
        if args.with_twin or args.twin_only:
            _write_twin(bag, drive, settings, stamps, position, velocity,
                        np.full(count, not args.position_only))
    print(f'{PROG}: wrote {args.output}: {args.duration:g} s at {args.frequency:g} Hz, '
          f'{count} samples per topic'
          + (', the twin outputs only' if args.twin_only else
             ', with the twin outputs' if args.with_twin else ''))
    return EXIT_OK


def _write_twin(bag: BagWriter, drive: DriveModel, settings: CrankStreamSettings, stamps,
                position, velocity, has_velocity) -> None:
    # what the kinematics node publishes for these crank samples, computed the same way, with
    # the crank-stream settings of the same parameters file
    crank = crank_samples(stamps, position, velocity, settings, has_velocity)
    encoders = [FrameEncoder('machine_frame') for _ in TRAYS]
    for tray in TRAYS:
        for kind, msgtype in (('pose', 'PoseStamped'), ('twist', 'TwistStamped'),
                              ('accel', 'AccelStamped')):
            bag.add_topic(f'/{topics.tray(tray, kind)}', f'geometry_msgs/msg/{msgtype}')
    for topic in (f'/{name}' for name in topics.DRIVE):
        bag.add_topic(topic, 'geometry_msgs/msg/WrenchStamped')
    for stamp, phi, omega, epsilon in zip(crank.stamps.tolist(), crank.angle.tolist(),
                                          crank.speed.tolist(), crank.acceleration.tolist()):
        coefficients = drive.linkage.sample_coefficients(phi)
        values = drive.linkage.motion_from_coefficients(coefficients, omega, epsilon)
        torque, _, force_x, force_z, moment = drive.loads_from_coefficients(
            coefficients, omega, epsilon)
        sec, nanosec = divmod(stamp, 1_000_000_000)
        for index, (tray, encoder) in enumerate(zip(TRAYS, encoders)):
            x, z, vx, vz, ax, az = values[6 * index:6 * index + 6]
            bag.write(f'/{topics.tray(tray, "pose")}', stamp, encoder.pose(sec, nanosec, x, z))
            bag.write(f'/{topics.tray(tray, "twist")}', stamp, encoder.twist(sec, nanosec, vx, vz))
            bag.write(f'/{topics.tray(tray, "accel")}', stamp, encoder.accel(sec, nanosec, ax, az))
        bag.write(f'/{topics.CRANK_WRENCH}', stamp,
                  encoders[0].wrench(sec, nanosec, 0.0, 0.0, torque))
        bag.write(f'/{topics.FRAME_WRENCH}', stamp,
                  encoders[0].wrench(sec, nanosec, force_x, force_z, moment))


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``rig_sim``; see ``rig_sim --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
