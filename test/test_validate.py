# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""validate and rig_sim, offline: injected rig errors are recovered, bad bags are refused."""

import json
import math
import shutil

from decoding import assert_every_message_decodes
from hypothesis import given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
import numpy as np
import pytest
from rosbags.highlevel import AnyReader
from rosbags.typesys import get_typestore, Stores

from shaker_twin import topics
from shaker_twin.bags.cdr import crank_state_bytes, FrameEncoder
from shaker_twin.bags.reader import Bag
from shaker_twin.bags.writer import BagWriter
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate
from shaker_twin.model.mechanism.geometry import Geometry, TRAYS
from shaker_twin.model.mechanism.kinematics import Linkage
from shaker_twin.model.rig.accelerometer import (machine_acceleration, quaternion_matrices,
                                                 rpy_quaternion, sensed_specific_force)
from shaker_twin.model.rig.harmonic import HarmonicFit
from shaker_twin.model.rig.simulation import accelerometer_readings, sensor_readings
from shaker_twin.model.rig.validation import match_stamps

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)


@pytest.fixture(scope='module')
def rig_bag(tmp_path_factory):
    path = tmp_path_factory.mktemp('rig') / 'bag'
    assert rig_sim(['-o', str(path), '--duration', '8', '--with-twin',
                    '--amplitude-error', 'upper=0.03', '--lag-ms', 'upper=1.5',
                    '--amplitude-error', 'lower=-0.02', '--lag-ms', 'lower=0.4',
                    '--mounting', 'upper=0.1,0.05,0.3', '--mounting', 'lower=-0.2,0.1,1.2']) == 0
    return path


def _report(tmp_path, *args):
    report = tmp_path / 'report.json'
    code = validate([*map(str, args), '--report', str(report)])
    return code, json.loads(report.read_text()) if report.exists() else None


def test_injected_amplitude_errors_and_lags_are_recovered(rig_bag, tmp_path):
    code, report = _report(tmp_path, rig_bag)
    assert code == 1   # the upper and lower trays are off by more than the defaults allow
    for tray, ratio, lag in (('upper', 1.03, 1.5), ('lower', 0.98, 0.4),
                             ('intermediate', 1.0, 0.0)):
        measured = report['trays'][tray]['measured']
        assert measured['amplitude_ratio_x'] == pytest.approx(ratio, abs=0.005)
        assert measured['amplitude_ratio_z'] == pytest.approx(ratio, abs=0.005)
        assert measured['phase_lag_ms'] == pytest.approx(lag, abs=0.2)
        assert measured['orientation_from'] == 'message'
    assert report['trays']['intermediate']['pass'] is True
    assert report['trays']['upper']['pass'] is False


def test_twin_outputs_recompute_exactly(rig_bag, tmp_path):
    _, report = _report(tmp_path, rig_bag)
    for entry in report['trays'].values():
        model = entry['model']
        assert model['max_position_error_m'] == 0.0
        assert model['max_acceleration_error_mps2'] == 0.0
        # all compared but the estimator's first 20 ms window (about 21 samples at 1 kHz)
        assert model['acceleration_matched'] + model['acceleration_outside'] == 8000
        assert model['acceleration_outside'] <= 25 and model['acceleration_unmatched'] == 0
    levels = report['trays']['upper']['g_levels']
    assert levels['peak_horizontal_g'] == pytest.approx(2.89, abs=0.05)
    drive = report['drive']['model']
    assert report['drive']['pass'] is True
    assert drive['max_crank_torque_error_nm'] == 0.0
    assert drive['max_frame_force_error_n'] == 0.0 and drive['max_frame_moment_error_nm'] == 0.0
    for prefix in ('crank_torque', 'frame'):
        assert drive[f'{prefix}_matched'] + drive[f'{prefix}_outside'] == 8000
        assert drive[f'{prefix}_unmatched'] == 0 and drive[f'{prefix}_outside'] <= 25


def test_tampered_drive_wrench_fails_the_drive_check(rig_bag, tmp_path):
    tampered = tmp_path / 'tampered'
    _copy(rig_bag, tampered, edit={f'/{topics.FRAME_WRENCH}': 700})
    code, report = _report(tmp_path, tampered)
    assert code == 1 and report['drive']['pass'] is False
    assert report['drive']['model']['max_frame_moment_error_nm'] == pytest.approx(1.0, rel=1e-6)
    assert report['drive']['model']['max_crank_torque_error_nm'] == 0.0


def test_other_masses_than_the_recordings_fail_only_the_drive_check(rig_bag, tmp_path):
    # the geometry is the same, so the trays still recompute exactly; the loads do not
    params = tmp_path / 'heavier.yaml'
    params.write_text('kinematics:\n  ros__parameters:\n    trays.upper.mass: 3.0\n')
    code, report = _report(tmp_path, rig_bag, '--params-file', params)
    assert code == 1 and report['drive']['pass'] is False
    for entry in report['trays'].values():
        assert entry['model']['max_position_error_m'] == 0.0
        assert entry['model']['max_acceleration_error_mps2'] == 0.0
    assert report['drive']['model']['max_crank_torque_error_nm'] > 0.01


def test_a_rig_that_matches_the_model_passes(tmp_path):
    bag = tmp_path / 'good'
    assert rig_sim(['-o', str(bag), '--duration', '4', '--storage', 'sqlite3']) == 0
    assert_every_message_decodes(bag)     # sqlite3 bags decode strictly too
    code, report = _report(tmp_path, bag)
    assert code == 0 and report['pass'] is True
    assert set(report['trays']) == {'lower', 'intermediate', 'upper'}
    assert 'model' not in report['trays']['upper']   # a rig bag has no twin outputs


def test_unknown_orientation_needs_the_mounting(tmp_path, capsys):
    bag = tmp_path / 'unknown'
    assert rig_sim(['-o', str(bag), '--duration', '3', '--unknown-orientation',
                    '--mounting', 'upper=0.3,-0.2,0.5']) == 0
    assert validate([str(bag)]) == 2
    assert 'give --mounting lower=ROLL,PITCH,YAW --mounting intermediate=ROLL,PITCH,YAW ' \
        '--mounting upper=ROLL,PITCH,YAW' in capsys.readouterr().err
    code, report = _report(tmp_path, bag, '--mounting', 'upper=0.3,-0.2,0.5',
                           '--mounting', 'lower=0,0,0', '--mounting', 'intermediate=0,0,0')
    assert code == 0
    assert report['trays']['upper']['measured']['orientation_from'] == 'mounting'


def test_tampered_twin_output_fails_the_model_check(rig_bag, tmp_path):
    tampered = tmp_path / 'tampered'
    _copy(rig_bag, tampered, edit={f"/{topics.tray('upper', 'accel')}": 500})
    code, report = _report(tmp_path, tampered)
    assert code == 1
    assert report['trays']['upper']['model']['max_acceleration_error_mps2'] > 0.5


def test_padded_payloads_from_other_recorders_are_read(rig_bag, tmp_path):
    # rclpy's serialize_message can append 4 bytes after the last field
    padded = tmp_path / 'padded'
    _copy(rig_bag, padded, pad=True)
    code, report = _report(tmp_path, padded)
    _, original = _report(tmp_path, rig_bag)
    assert code == 1 and report['trays'] == original['trays']


@pytest.mark.slow
def test_big_endian_bags_validate_as_the_little_endian_original(rig_bag, tmp_path):
    # a recorder on a big-endian machine: every payload re-serialized big-endian by rosbags,
    # so the fast layouts refuse them all and rosbags' decoder reads them
    big = tmp_path / 'big'
    _copy(rig_bag, big, big_endian=True)
    with AnyReader([big]) as reader:
        assert {bytes(data[:2]) for _, _, data in reader.messages()} == {b'\x00\x00'}
    code, report = _report(tmp_path, big)
    _, original = _report(tmp_path, rig_bag)
    assert code == 1 and report['trays'] == original['trays']


def _copy(source, target, pad=False, edit=None, big_endian=False):
    edit = edit or {}
    with AnyReader([source]) as reader, BagWriter(target) as writer:
        for connection in reader.connections:
            writer.add_topic(connection.topic, connection.msgtype)
        counts = {}
        for connection, timestamp, data in reader.messages():
            data = bytes(data)
            counts[connection.topic] = counts.get(connection.topic, 0) + 1
            if counts[connection.topic] == edit.get(connection.topic):
                message = TYPESTORE.deserialize_cdr(data, connection.msgtype)
                if hasattr(message, 'wrench'):
                    message.wrench.torque.y += 1.0
                else:
                    message.accel.linear.x += 1.0
                data = bytes(TYPESTORE.serialize_cdr(message, connection.msgtype))
            if big_endian:
                data = bytes(TYPESTORE.serialize_cdr(
                    TYPESTORE.deserialize_cdr(data, connection.msgtype), connection.msgtype,
                    little_endian=False))
            writer.write(connection.topic, timestamp, data + (b'\x00' * 4 if pad else b''))


@pytest.mark.slow
def test_every_message_decodes_strictly_with_rosbags_rclpy_and_mcap(rig_bag):
    counts = assert_every_message_decodes(rig_bag)     # strict: no trailing bytes
    assert sum(counts.values()) == 8000 * (1 + 3 + 9 + 2) + 1 and counts['/tf_static'] == 1
    mcap_file = next(rig_bag.glob('*.mcap'))
    with open(mcap_file, 'rb') as stream:
        decoded = [message for _, _, _, message in
                   make_reader(stream, decoder_factories=[DecoderFactory()])
                   .iter_decoded_messages(topics=[f'/{topics.CRANK}', '/tf_static'])]
    assert len(decoded) == 8001
    # the transforms decode with mcap's own decoder, from the schema the bag carries
    children = {t.child_frame_id: t.header.frame_id for t in decoded[0].transforms}
    assert children == {'lower_tray': 'machine_frame', 'intermediate_tray': 'machine_frame',
                        'upper_tray': 'machine_frame', 'lower_imu': 'lower_tray',
                        'intermediate_imu': 'intermediate_tray', 'upper_imu': 'upper_tray'}


@pytest.mark.parametrize('make, says', [
    (lambda p: None, 'no such bag'),
    (lambda p: p.mkdir(), 'not a rosbag2 bag (no metadata.yaml)'),
    (lambda p: (p.mkdir(), (p / 'metadata.yaml').write_text('rosbag2_bagfile_information: 7')),
     'metadata.yaml: rosbag2_bagfile_information must be a mapping, got 7'),
])
def test_unusable_bags_exit_2_with_one_line(tmp_path, capsys, make, says):
    path = tmp_path / 'bag'
    make(path)
    assert validate([str(path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith('validate: error: ') and says in err and 'Traceback' not in err
    assert err.count('\n') == 1


def test_a_bag_without_the_crank_topic_is_refused(tmp_path, capsys):
    path = tmp_path / 'nocrank'
    with BagWriter(path) as writer:
        writer.add_topic('/other', 'geometry_msgs/msg/AccelStamped')
        writer.write('/other', 1, FrameEncoder('machine_frame').accel(0, 1, 0.0, 9.8))
    assert validate([str(path)]) == 2
    assert 'no crank/joint_state topic' in capsys.readouterr().err


def test_a_truncated_bag_is_refused(rig_bag, tmp_path, capsys):
    broken = tmp_path / 'broken'
    shutil.copytree(rig_bag, broken)
    mcap_file = next(broken.glob('*.mcap'))
    mcap_file.write_bytes(mcap_file.read_bytes()[:len(mcap_file.read_bytes()) // 2])
    assert validate([str(broken)]) == 2
    assert 'validate: error:' in capsys.readouterr().err


@settings(max_examples=50, deadline=None)
@given(ratio=st.floats(0.5, 2.0), lag=st.floats(-0.004, 0.004), offset=st.floats(-5, 5),
       blocks=st.integers(1, 7))
def test_harmonic_fit_recovers_ratio_and_lag_in_any_blocks(ratio, lag, offset, blocks):
    omega = 2 * math.pi * 10
    times = np.linspace(0, 2, 4001)
    angle, speed = omega * times, np.full(4001, omega)
    model = np.column_stack([20 * np.cos(angle), 8 * np.cos(angle)])
    late = omega * (times - lag)
    measured = np.column_stack([offset + ratio * 20 * np.cos(late), np.zeros(4001),
                                ratio * 8 * np.cos(late)])
    fit = HarmonicFit()
    for part in np.array_split(np.arange(4001), blocks):
        fit.add(angle[part], speed[part], model[part], measured[part])
    result = fit.result()
    assert result['amplitude_ratio_x'] == pytest.approx(ratio, rel=1e-9)
    assert result['amplitude_ratio_z'] == pytest.approx(ratio, rel=1e-9)
    assert result['phase_lag_ms'] == pytest.approx(lag * 1e3, abs=1e-9)


def test_an_accelerometer_at_rest_gives_no_acceleration_whatever_its_mounting():
    quaternion = rpy_quaternion(0.4, -0.3, 1.1)
    gravity_in_sensor = np.array([0, 0, 9.80665]) @ quaternion_matrices(quaternion[None])[0]
    np.testing.assert_allclose(machine_acceleration(gravity_in_sensor[None], quaternion),
                               [[0, 0, 0]], atol=1e-12)


def test_readings_of_one_shared_solution_equal_each_trays_own():
    # the rig node solves the linkage once a tick for every sensor without a lag, and the
    # mounting's rotation is kept between calls: both must give rig_sim's readings exactly
    linkage = Linkage(Geometry.paper())
    crank = (np.linspace(0.0, 7.0, 11), np.full(11, 62.8), np.full(11, 3.0))
    motion = linkage.solve(*crank)
    for tray, angles in zip(TRAYS, [(0.0, 0.0, 0.0), (0.4, -0.3, 1.1), (0.0, 0.2, 0.0)]):
        mounting = rpy_quaternion(*angles)
        for _ in range(2):      # the second call turns by the kept rotation
            own = accelerometer_readings(linkage, tray, *crank, mounting, 0.08)
            shared = sensor_readings(motion.tray(tray).acceleration, mounting, 0.08)
            np.testing.assert_array_equal(shared, own)
        acceleration = motion.tray(tray).acceleration * 1.08
        np.testing.assert_allclose(
            machine_acceleration(own, mounting),
            np.column_stack([acceleration[:, 0], np.zeros(11), acceleration[:, 1]]), atol=1e-9)
    # what a caller does with a reading leaves the kept rotation alone
    first = sensed_specific_force(np.ones((1, 3)), rpy_quaternion(0.4, -0.3, 1.1))
    expected = first.copy()
    first *= 0.0
    np.testing.assert_array_equal(
        sensed_specific_force(np.ones((1, 3)), rpy_quaternion(0.4, -0.3, 1.1)), expected)


def test_match_stamps():
    reference, stamps = np.array([10, 20, 30, 40]), np.array([20, 25, 40, 5])
    model, recorded = match_stamps(reference, stamps)
    assert reference[model].tolist() == [20, 40] and recorded.tolist() == [0, 2]


def test_reader_finds_topics_under_a_namespace(tmp_path):
    path = tmp_path / 'ns'
    with BagWriter(path) as writer:
        writer.add_topic('/rig1/crank/joint_state', 'sensor_msgs/msg/JointState')
        writer.write('/rig1/crank/joint_state', 1, crank_state_bytes(0, 1, 0.0, 62.8))
    with Bag(path, '/rig1') as bag:
        assert bag.topic(topics.CRANK) == '/rig1/crank/joint_state'
    with Bag(path) as bag:
        assert bag.topic(topics.CRANK) is None


def test_plots_are_written_as_pngs(rig_bag, tmp_path):
    plots = tmp_path / 'plots'
    code, report = _report(tmp_path, rig_bag, '--plots', plots)
    assert code == 1
    names = sorted(p.name for p in plots.iterdir())
    assert names == ['measured_intermediate.png', 'measured_lower.png', 'measured_upper.png',
                     'motion.png', 'trajectories.png']
    for path in plots.iterdir():
        data = path.read_bytes()
        assert data[:8] == b'\x89PNG\r\n\x1a\n' and len(data) > 20_000
    assert sorted(report['plots']) == sorted(str(p) for p in plots.iterdir())


@pytest.mark.parametrize('window', ['0.3', '1.7', '1000'])
def test_the_report_does_not_depend_on_the_window(rig_bag, tmp_path, window):
    # validate streams the bag window by window; the windows must not show in the figures
    _, whole = _report(tmp_path, rig_bag, '--window-s', '1000')
    _, windowed = _report(tmp_path, rig_bag, '--window-s', window)
    assert windowed['crank_samples'] == whole['crank_samples']
    for tray, entry in whole['trays'].items():
        other = windowed['trays'][tray]
        assert other['model'] == entry['model']
        assert other['g_levels'] == entry['g_levels']
        for key, value in entry['measured'].items():
            assert other['measured'][key] == (pytest.approx(value, rel=1e-9)
                                              if isinstance(value, float) else value), key
    assert windowed['drive'] == whole['drive']


def test_an_unwritable_report_is_one_line_and_exit_2(rig_bag, tmp_path, capsys):
    # refused before the bag is read, naming the option
    with pytest.raises(SystemExit) as caught:
        validate([str(rig_bag), '--report', str(tmp_path / 'no' / 'such' / 'r.json')])
    err = capsys.readouterr().err
    assert caught.value.code == 2 and err.count('\n') == 1
    assert err.startswith('validate: error: argument --report: ') and 'does not exist' in err


def test_a_largest_error_with_nothing_compared_says_so(capsys):
    from shaker_twin.cli.validate import _print
    report = {'bag': 'b', 'crank_samples': 10, 'crank_dropped': 0, 'crank_frequency_hz': 10.0,
              'pass': False,
              'trays': {'upper': {'model': {'max_position_error_m': None,
                                            'max_acceleration_error_mps2': 0.0},
                                  'g_levels': {'peak_horizontal_g': 1.0, 'peak_vertical_g': 0.5,
                                               'throw_number': 0.4}, 'pass': False}},
              'drive': {'model': {'max_crank_torque_error_nm': None}, 'pass': False}}
    _print(report)
    out = capsys.readouterr().out
    assert 'position none matched, accel 0.0 m/s^2' in out
    assert 'crank torque none matched' in out and 'None' not in out


def test_a_recording_made_with_another_crank_window_validates_with_its_parameters_file(
        tmp_path):
    # the offline tools read the crank stream as the node of the same parameters file does
    # (they used to keep the defaults, and failed a correct recording)
    settings = tmp_path / 'window.yaml'
    settings.write_text('kinematics:\n  ros__parameters:\n'
                        '    crank_acceleration_window_s: 0.2\n')
    bag = tmp_path / 'wide_window'
    assert rig_sim(['-o', str(bag), '--duration', '3', '--twin-only', '--frequency', '10',
                    '--params-file', str(settings)]) == 0
    code, report = _report(tmp_path, bag, '--params-file', settings)
    assert code == 0, report
    worst = max(entry['model']['max_acceleration_error_mps2']
                for entry in report['trays'].values())
    assert worst == 0.0
    # with the package's defaults the same bag's epsilon differs: the model check fails
    code, report = _report(tmp_path, bag)
    assert code == 1
