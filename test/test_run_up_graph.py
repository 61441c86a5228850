# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""A commanded run-up is a state of its own on a real graph: a throw number still short of its
minimum on the way is no fault, a level above its band is flagged as it passes it, and at the
commanded speed the trays are judged at once."""

import math

import pytest

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]

#: The upper tray's horizontal peak at 10 Hz [g]; it grows as f**2 and passes its 4 g WARN
#: limit at 10 * sqrt(4 / 2.891) = 11.76 Hz.
UPPER_AT_10_HZ = 2.891


def _values(status) -> dict:
    return {item.key: item.value for item in status.values}


def _number(status, key) -> float:
    text = _values(status).get(key, '')
    return float(text) if text else math.nan


def test_a_run_up_is_said_and_only_a_level_above_its_band_is_flagged(processes, probe):
    from diagnostic_msgs.msg import DiagnosticArray
    from test_nodes_graph import _set_frequency
    diagnostics = probe.record('/diagnostics', DiagnosticArray)
    processes.node('kinematics')
    processes.node('monitor')
    # the probe hears the monitor (STALE: no data yet) before the drive starts its run-up
    assert probe.spin_until(lambda: any(
        status.name == 'monitor: upper tray' for message in diagnostics.messages()
        for status in message.status), 60.0), processes.output('monitor')
    # long ramps, so that each run-up is seen even where a node started alone takes seconds to
    # be discovered
    processes.node('crank_driver', '-p', 'ramp_time_s:=6.0')

    def upper():
        found = []
        for message in diagnostics.messages():
            stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
            found += [(stamp, status) for status in message.status
                      if status.name == 'monitor: upper tray']
        return found

    def settled():
        statuses = upper()
        return statuses and statuses[-1][1].message == 'within limits'

    # the run-up to the paper's 10 Hz: the throw number is below its minimum of 1 until about
    # 9.2 Hz, which is no fault on the way
    assert probe.spin_until(settled, 60.0), processes.output('monitor')
    statuses = upper()
    shown = '\n'.join(f'{t:.3f} {s.level} {s.message}' for t, s in statuses)
    on_the_way = [s for _, s in statuses if s.message.startswith('running up, ')]
    assert on_the_way and all(s.level == b'\x00' for s in on_the_way), shown
    assert all(_values(s)['run_up'] == s.message for s in on_the_way)
    assert any(_number(s, 'throw_number') < 1.0 for s in on_the_way), shown
    assert all(s.level in (b'\x00', b'\x03') for _, s in statuses), shown
    # then to 13 Hz (4.9 g): flagged while still running up, as it passes 4 g
    heard = len(statuses)
    assert _set_frequency(probe, 13.0, ramp_time=4.0).successful
    assert probe.spin_until(lambda: any(s.level == b'\x01' for _, s in upper()[heard:]), 30.0)
    statuses = upper()[heard:]
    stamp, warned = next((t, s) for t, s in statuses if s.level == b'\x01')
    assert 'horizontal' in warned.message and 'above the warn limit 4.00' in warned.message
    assert '(running up, ' in warned.message and _values(warned)['run_up'], warned.message
    # within a second (in the twin's time) of the crank passing the speed of 4 g
    passing = 10.0 * math.sqrt(4.0 / UPPER_AT_10_HZ)
    past = [t for t, s in statuses if _number(s, 'crank_frequency_hz') >= passing]
    assert past and stamp - min(past) <= 1.0, (stamp, min(past) if past else None)
    assert 'dropped a crank torque' not in processes.output('monitor')
    # at 13 Hz, steady: judged as ever, the run-up done
    assert probe.spin_until(lambda: (lambda last: last.level == b'\x01' and not _values(last)[
        'run_up'])(upper()[-1][1]), 30.0)
