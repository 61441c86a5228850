# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""bringup's pieces without a graph: the live table, and the Fast DDS profiles it hands out."""

from pathlib import Path
import time

from shaker_twin.cli.tray_table import TrayTable
from shaker_twin.nodes.messages import diagnostic_array, diagnostic_status, seconds_to_stamp
from shaker_twin.nodes.qos import fast_dds_profiles, PROFILES_VARIABLE, QOS_FROM_XML_VARIABLE
from shaker_twin.startup.processes import FastDdsProfiles


def test_the_table_says_waiting_until_the_monitor_reports_and_never_nan():
    table = TrayTable()
    before = table.lines(1.0)
    assert 'nan' not in ' '.join(before).lower()
    assert before[0].endswith('crank      - Hz') and before[2].endswith('waiting')
    status = diagnostic_status('monitor: upper tray', 'shaker_twin/upper', 0, 'within limits',
                               {'peak_horizontal_g': 2.891, 'peak_vertical_g': 1.376,
                                'throw_number': 1.194, 'crank_frequency_hz': 10.0})
    table.update(diagnostic_array(seconds_to_stamp(1.0), [status]))
    after = table.lines(2.0)
    assert after[0].endswith('crank  10.00 Hz')
    assert after[4].split() == ['upper', '2.891', '1.376', '1.194', 'OK']


def test_profiles_are_written_once_per_role_and_removed():
    profiles = FastDdsProfiles(True)
    given = profiles.environment(['kinematics'])
    path = Path(given[PROFILES_VARIABLE])
    assert path.read_text() == fast_dds_profiles(['kinematics'])
    assert profiles.environment(['kinematics']) == given      # the respawned node: same file
    recorder = profiles.environment(['record'])
    assert recorder[PROFILES_VARIABLE] != given[PROFILES_VARIABLE]
    # the recorder's file sets its readers' memory policy, which rmw takes only when told to
    assert recorder[QOS_FROM_XML_VARIABLE] == '1' and given[QOS_FROM_XML_VARIABLE] == '0'
    profiles.close()
    assert not path.parent.exists()


def test_profiles_without_preallocation_still_set_the_discovery():
    profiles = FastDdsProfiles(True, preallocate=False)
    path = Path(profiles.environment(['kinematics'])[PROFILES_VARIABLE])
    assert path.read_text() == fast_dds_profiles(['kinematics'], False)
    assert 'allocated_samples' not in path.read_text()
    profiles.close()


def test_disabled_profiles_give_no_environment_and_no_files():
    profiles = FastDdsProfiles(False)
    assert profiles.environment(['kinematics']) == {}
    profiles.close()
    assert profiles.folder is None


def test_unknown_values_show_as_dashes_in_the_table_and_the_report():
    # the monitor sends an empty value for what it does not know (a STALE tray, a drive not
    # heard yet): the user sees a dash, never nan
    from shaker_twin.cli.tray_table import report
    from shaker_twin.parameters.machine import sweep_model
    table = TrayTable()
    statuses = [diagnostic_status('monitor: upper tray', 'shaker_twin/upper', 3, 'no data',
                                  {'peak_horizontal_g': '', 'vibration_angle_deg': '',
                                   'ideal_conveying_speed_mps': '', 'crank_frequency_hz': 10.0}),
                diagnostic_status('monitor: drive', 'shaker_twin/drive', 0, 'within limits',
                                  {'peak_crank_torque_nm': '', 'peak_drive_power_w': ''})]
    table.update(diagnostic_array(seconds_to_stamp(1.0), statuses))
    lines = table.lines(2.0) + report(table, sweep_model(None), 2.0, [])
    assert 'nan' not in '\n'.join(lines).lower(), '\n'.join(lines)
    assert next(line for line in lines if line.startswith('upper')).split()[1] == '-'
    assert any(line.startswith('drive') and 'peak torque - N m' in line for line in lines)


def test_the_table_and_the_report_say_when_the_twin_fell_behind():
    from shaker_twin.cli.tray_table import report
    from shaker_twin.parameters.machine import sweep_model
    table = TrayTable()
    for level, message in ((0, 'keeping up: the trays 2 ms behind the crank'),
                           (1, "behind: the trays' accelerations behind the crank by 0.82 s "
                               'above the warn limit 0.50 by 0.32; the trays and the rig are '
                               'judged on what has arrived'),
                           (0, 'keeping up: the trays 3 ms behind the crank')):
        table.news = False
        table.update(diagnostic_array(seconds_to_stamp(1.0), [diagnostic_status(
            'monitor: twin', 'shaker_twin/twin', level, message, {'trays_behind_s': 0.8})]))
        assert table.news
        assert table.lines(2.0)[-1] == f'twin          {message}  {["OK", "WARN"][level]}'
    table.update(diagnostic_array(seconds_to_stamp(1.0), [diagnostic_status(
        'monitor: upper tray', 'shaker_twin/upper', 0, 'within limits',
        {'peak_horizontal_g': 2.891, 'crank_frequency_hz': 10.0})]))
    lines = report(table, sweep_model(None), 2.0, [])
    assert "the twin fell behind during the run (behind: the trays' accelerations behind the " \
        'crank by 0.82 s' in '\n'.join(lines)
    assert lines[-1].endswith('at the end: keeping up: the trays 3 ms behind the crank')


def test_the_table_shows_the_material_nodes_statuses():
    table = TrayTable()
    status = diagnostic_status('material: upper tray', 'shaker_twin/upper_material', 1,
                               'overloaded: bed 9.0 mm deep',
                               {'speed_m_s': 0.2031, 'bed_depth_m': 0.009,
                                'rate_over_end_kg_s': 0.0058, 'rate_through_kg_s': 0.0142})
    message = diagnostic_array(seconds_to_stamp(1.0), [status])
    table.update(message)
    assert table.news
    lines = table.material_lines()
    upper = next(line for line in lines if line.startswith('upper'))
    assert '0.203' in upper and '9.00' in upper and '20.9' in upper and '51.1' in upper
    assert 'WARN (overloaded: bed 9.0 mm deep)' in upper
    assert any(line.startswith('lower') and 'waiting' in line for line in lines)


def test_a_child_stopped_while_its_interpreter_starts_ends_as_stopped():
    # SIGINT at once, during the interpreter's own start (its site import, before any code of
    # ours runs): stopped as asked, never "Fatal Python error: init_import_site", exit 1
    import signal
    from shaker_twin.startup.processes import Child
    for attempt in range(8):
        lines: list[str] = []
        child = Child('kinematics', [], lines.append, FastDdsProfiles(False))
        child.stopping = True
        time.sleep(0.002 * attempt)    # from at once to well into the start
        child.signal(signal.SIGINT)
        child.process.wait(timeout=30.0)
        child.finish()
        assert child.stopped_cleanly(), (attempt, child.describe_exit(), lines)
        assert not any('Traceback' in line or 'Fatal' in line for line in lines), lines
