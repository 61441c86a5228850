# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Rig in the loop on a real graph: the rig node's faults seen on the monitor's rig statuses."""

import json
import math
import os
import re
import signal
import sys

from diagnostic_msgs.msg import DiagnosticArray
from graph import stamp_ns
import numpy as np
import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import SetParameters
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu

from shaker_twin import topics
from shaker_twin.bags.cdr import imu_bytes
from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate
from shaker_twin.model.mechanism.geometry import TRAYS

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]

WINDOW_CYCLES = 4
FREQUENCY_HZ = 10.0
#: The issue's bound: within rig.window_cycles crank cycles plus 0.5 s
DETECTION_S = WINDOW_CYCLES / FREQUENCY_HZ + 0.5


def _rig_levels(diagnostics, tray):
    """Return (stamp [ns], level) of every ``monitor: <tray> rig`` status so far."""
    return [(stamp_ns(m), ord(s.level)) for m in diagnostics.messages() for s in m.status
            if s.name == topics.rig_status('monitor', tray)]


def _rig_values(diagnostics, tray):
    statuses = [s for m in diagnostics.messages() for s in m.status
                if s.name == topics.rig_status('monitor', tray)]
    return {v.key: v.value for v in statuses[-1].values} if statuses else {}


def _set(probe, name, value):
    """Set a rig parameter; return the clock time [ns] when the request was sent.

    From the request, as a user's watcher times it (benchmarks.rig_watcher): the rig changes
    when it takes the request, and a loaded host may answer it late. Until then the old value
    holds, so a status from the request on that shows the new one is the new one's.
    """
    client = probe.node.create_client(SetParameters, '/rig/set_parameters')
    assert client.wait_for_service(timeout_sec=10.0)
    request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
        type=ParameterType.PARAMETER_DOUBLE, double_value=float(value)))])
    sent_at = probe.node.get_clock().now().nanoseconds
    response = probe.call(client, request)
    probe.node.destroy_client(client)
    assert response is not None and response.results[0].successful, name
    return sent_at


# with both cores busy: test_rig_load_graph, the set-up exactly (a watcher of its own)
def test_a_loosened_bolt_and_a_lagging_sensor_show_on_their_tray_only(processes, probe):
    processes.node('rig', '-p', 'ramp_time_s:=0.5')
    processes.node('kinematics', '-p', 'marker_rate_hz:=0.0')
    processes.node('monitor')
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)

    def settled():
        values = [_rig_values(diagnostics, tray) for tray in TRAYS]
        return all(v.get('cycles') == str(WINDOW_CYCLES) for v in values) and all(
            _rig_levels(diagnostics, tray)[-1][1] == 0 for tray in TRAYS)

    assert probe.spin_until(settled, 30.0), (
        _heard(diagnostics), processes.output('monitor')[-3000:], processes.output('rig')[-2000:])
    settled_at = probe.node.get_clock().now().nanoseconds
    probe.spin_for(1.5)
    before = len(diagnostics.raw)
    # nothing before the fault: every rig status OK since the window filled
    assert all(level == 0 for tray in TRAYS for stamp, level in _rig_levels(diagnostics, tray)
               if stamp >= settled_at)
    for tray, fault, value in (('upper', 'amplitude_error', 0.08), ('lower', 'lag_ms', 3.0)):
        start = len(diagnostics.raw)
        set_at = _set(probe, f'fault.{tray}.{fault}', value)

        def warned():
            return any(stamp >= set_at and level >= 1
                       for stamp, level in _rig_levels(diagnostics, tray))

        assert probe.spin_until(warned, DETECTION_S + 5.0), (tray, _rig_values(diagnostics,
                                                                               tray))
        first = min(stamp for stamp, level in _rig_levels(diagnostics, tray)
                    if stamp >= set_at and level >= 1)
        # printed for RELIABILITY.md's table (pytest -s)
        print(f'{tray} {fault} flagged after {(first - set_at) * 1e-9:.2f} s')
        assert (first - set_at) * 1e-9 <= DETECTION_S, (tray, (first - set_at) * 1e-9)
        # the window full of the fault: its figures are the fault's
        key, expected, tolerance = ('amplitude_ratio_x', 1.08, 0.01) if \
            fault == 'amplitude_error' else ('phase_lag_ms', 3.0, 0.2)
        assert probe.spin_until(lambda: abs(float(_rig_values(diagnostics, tray).get(
            key, 'nan')) - expected) < tolerance, 5.0), _rig_values(diagnostics, tray)
        # the other trays stayed OK all along
        for other in TRAYS:
            if other != tray:
                recent = [level for m in diagnostics.messages()[start:] for s in m.status
                          if s.name == topics.rig_status('monitor', other)
                          for level in [ord(s.level)]]
                assert set(recent) == {0}, (other, recent)
        # the fault mended: OK again
        mended_at = _set(probe, f'fault.{tray}.{fault}', 0.0)
        mended = probe.spin_until(lambda: any(
            stamp >= mended_at and level == 0 for stamp, level in _rig_levels(diagnostics, tray)),
            DETECTION_S + 5.0)
        if not mended:
            # said in full (pytest cuts an assertion's dict short): what the status said since
            name = topics.rig_status('monitor', tray)
            said = _statuses(diagnostics, name, mended_at)
            print(tray, _rig_values(diagnostics, tray), f'{len(said)} statuses since the mend',
                  *said[-12:], sep='\n')
        assert mended, (tray, 'not OK again after the fault was mended: stdout says more')
    assert len(diagnostics.raw) > before


def _heard(diagnostics):
    """Return how many diagnostics messages the probe heard, and each status's last word."""
    last = {s.name: (ord(s.level), s.message) for m in diagnostics.messages() for s in m.status}
    return len(diagnostics.raw), last


def _statuses(diagnostics, name, since=0):
    """Return (stamp [ns], level, message) of every status ``name`` stamped from ``since``."""
    return [(stamp_ns(m), ord(s.level), s.message) for m in diagnostics.messages()
            for s in m.status if s.name == name and stamp_ns(m) >= since]


@pytest.mark.alone
def test_a_twin_that_falls_behind_says_so_and_is_no_fault_of_the_rig(processes, probe):
    processes.node('rig', '-p', 'ramp_time_s:=0.5')
    kinematics = processes.node('kinematics', '-p', 'marker_rate_hz:=0.0')
    processes.node('monitor')
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)
    imu = probe.record(topics.rig_imu('upper'), Imu)
    twin = topics.twin_status('monitor')

    def settled():
        return all(_rig_values(diagnostics, tray).get('cycles') == str(WINDOW_CYCLES)
                   and _rig_levels(diagnostics, tray)[-1][1] == 0 for tray in TRAYS) and \
            [level for _, level, _ in _statuses(diagnostics, twin)][-1:] == [0]

    assert probe.spin_until(settled, 30.0), (
        _heard(diagnostics), processes.output('monitor')[-3000:], processes.output('rig')[-2000:])
    assert _statuses(diagnostics, twin)[-1][2].startswith('keeping up: the trays ')
    # the kinematics process stopped for 2.5 s (a machine too busy for it, at its worst)
    stopped_at = probe.node.get_clock().now().nanoseconds
    os.kill(kinematics.pid, signal.SIGSTOP)
    try:
        probe.spin_for(2.5)
    finally:
        os.kill(kinematics.pid, signal.SIGCONT)
    resumed_at = probe.node.get_clock().now().nanoseconds
    # bounded by Fast DDS, not by the twin: a reader stopped for over a second may hear
    # nothing for up to 41 s after (its writers took its shared-memory port for dead;
    # RELIABILITY.md, "Left as they are"), and the twin says it is behind all that while
    caught_up = probe.spin_until(lambda: [level for _, level, _ in _statuses(
        diagnostics, twin, resumed_at)][-1:] == [0], 60.0)
    if not caught_up:
        # said in full (pytest cuts an assertion's text short): the twin's words since the
        # stop, and what the kinematics and the monitor printed
        print(*_statuses(diagnostics, twin, stopped_at)[-12:], processes.output('kinematics'),
              processes.output('monitor')[-3000:], sep='\n')
    assert caught_up, 'the twin not OK again 60 s after it resumed: stdout says more'
    probe.spin_for(2.0)
    # the rig's own stream, as the probe heard it: a simulated rig starved on a machine this
    # busy, or held up by Fast DDS (a writer to the stopped process's shared-memory port, with
    # rmw's transports for LOCALHOST, rebuilds that port on every message once its reader has
    # slept for a second: RELIABILITY.md, "Left as they are"), stalls or thins
    arrivals = np.array(imu.arrivals)
    arrivals = arrivals[arrivals >= stopped_at]
    starts = np.arange(stopped_at, max(stopped_at, int(arrivals[-1]) - 1_000_000_000) + 1,
                       100_000_000) if len(arrivals) else np.array([stopped_at])
    per_second = np.searchsorted(arrivals, starts + 1_000_000_000) - np.searchsorted(
        arrivals, starts)
    rig_stalled = len(arrivals) < 2 or np.max(np.diff(arrivals)) > 0.2e9 or \
        int(np.min(per_second)) < 500
    statuses = [(round((stamp - stopped_at) * 1e-9, 2), level, message) for stamp, level, message
                in _statuses(diagnostics, twin, stopped_at)]
    # said where it is: the twin's own status went WARN while it was stopped, saying why; or,
    # when the crank itself stalled, the twin was not behind it, and the silence was said
    behind = [(stamp, message) for stamp, level, message in _statuses(diagnostics, twin,
                                                                      stopped_at) if level == 1]
    if rig_stalled and not (behind and behind[0][0] < resumed_at):
        silent = [message for stamp, level, message in _statuses(
            diagnostics, topics.drive_status('monitor'), stopped_at)
            if level == 3 and stamp < resumed_at + 1_000_000_000]
        assert silent and all(message.startswith('no data for') for message in silent), (
            silent, statuses)
        assert all(level < 2 for _, level, _ in statuses), statuses
    else:
        assert behind and behind[0][0] < resumed_at, (statuses,
                                                      processes.output('monitor')[-3000:])
        assert behind[0][1].startswith("behind: the trays' accelerations behind the crank by")
    # never a fault of the rig: its statuses OK throughout, or STALE while the monitor hears
    # nothing of it (each reader has its own path through Fast DDS, and the monitor's may
    # stall while the probe's does not: clone X). Where the rig's own stream stalled or
    # thinned, its rate may be said too, as a fact of its stream; never a residual against
    # the twin (the rig stamps on its grid and catches up: a stall shows in arrivals, not in
    # stamps)
    for tray in TRAYS:
        told = [(round((stamp - stopped_at) * 1e-9, 2), level, message) for stamp, level, message
                in _statuses(diagnostics, topics.rig_status('monitor', tray), stopped_at)
                if level]
        assert all(level == 3 and message.startswith('no data for') or rig_stalled and
                   re.match(r'\d+ messages a second', message)
                   for _, level, message in told), (tray, told)
    # the trays, silent, STALE: once the twin's status says why, so do theirs
    told = min((stamp for stamp, _ in behind), default=resumed_at)
    for tray in TRAYS:
        stale = [message for stamp, level, message in _statuses(
            diagnostics, topics.tray_status('monitor', tray), told) if level == 3
            and stamp < resumed_at]
        assert (stale or not behind) and all(
            message.endswith('(the twin is behind: monitor: twin)') for message in stale[1:]), (
            tray, stale)


def test_bad_accelerometer_messages_are_dropped_and_counted(processes, probe):
    processes.node('monitor')
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)
    publisher = probe.node.create_publisher(Imu, f'/{topics.rig_imu("upper")}',
                                            QoSProfile(depth=100,
                                                       reliability=ReliabilityPolicy.RELIABLE))
    assert probe.spin_until(lambda: publisher.get_subscription_count() > 0, 20.0)
    probe.spin_for(0.5)
    base = 1_000_000_000
    bad = [imu_bytes(1, 0, 'upper_imu', (0, 0, 0, 1), (math.nan, 0.0, 9.8)),      # NaN
           imu_bytes(1, 1000, 'lower_imu', (0, 0, 0, 1), (0.0, 0.0, 9.8)),        # wrong frame
           imu_bytes(1, 2000, 'upper_imu', (0, 0, 0, 0), (0.0, 0.0, 9.8)),        # |q| = 0
           imu_bytes(1, 3000, 'upper_imu', (0, 0, 0, 1), (0.0, 0.0, 9.8)),        # good
           imu_bytes(1, 3000, 'upper_imu', (0, 0, 0, 1), (0.0, 0.0, 9.8)),        # same stamp
           b'\x00\x01\x00\x00garbage']                                              # unreadable
    for payload in bad:
        publisher.publish(payload)
    assert probe.spin_until(lambda: _rig_values(diagnostics, 'upper').get('received') == '6',
                            10.0), (_rig_values(diagnostics, 'upper'),
                                    processes.output('monitor')[-2000:])
    probe.spin_for(1.2)
    values = _rig_values(diagnostics, 'upper')
    assert values['dropped'] == '5', values
    for reason in ('non-finite reading', 'frame_id is not rig.<tray>.frame_id',
                   'orientation quaternion of length 0', 'stamp not newer than the last',
                   'unreadable'):
        assert values[f'dropped: {reason}'] == '1', (reason, values)
    assert processes.started['monitor'].poll() is None
    assert base


def test_a_replayed_rig_bag_gives_validates_ratios_and_lags(processes, probe, tmp_path):
    bag = tmp_path / 'rig'
    assert rig_sim(['-o', str(bag), '--duration', '12', '--amplitude-error', 'upper=0.04',
                    '--lag-ms', 'lower=1.2', '--noise', '0.05', '--seed', '3']) == 0
    report_path = tmp_path / 'report.json'
    assert validate([str(bag), '--report', str(report_path)]) in (0, 1)
    report = json.loads(report_path.read_text())['trays']
    processes.node('kinematics', '-p', 'use_sim_time:=true', '-p', 'marker_rate_hz:=0.0')
    processes.node('monitor', '-p', 'use_sim_time:=true', '-p', 'rig.window_cycles:=40')
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)
    probe.spin_for(1.0)
    processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay', str(bag),
                      '--clock', '--delay', '1.5')
    assert probe.spin_until(lambda: all(_rig_values(diagnostics, tray).get('cycles') == '40'
                                        for tray in TRAYS), 40.0), \
        (_heard(diagnostics), processes.output('monitor')[-1500:],
         processes.output('replay')[-1500:])
    for tray in TRAYS:
        live, offline = _rig_values(diagnostics, tray), report[tray]['measured']
        for axis in ('x', 'z'):
            assert float(live[f'amplitude_ratio_{axis}']) == pytest.approx(
                offline[f'amplitude_ratio_{axis}'], rel=0.005), (tray, live, offline)
        assert float(live['phase_lag_ms']) == pytest.approx(offline['phase_lag_ms'], abs=0.2), \
            (tray, live, offline)
