# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Time that jumps back: a rig bag looped by ``replay --loop --clock`` into kinematics and a
monitor on ``use_sim_time``. Each jump restarts the crank estimator, the monitor's windows and
its rig watch cleanly: no false alarm, no STALE lock, no crash, and one log line a jump."""

from pathlib import Path
import sys
import time

import numpy as np
import pytest

from shaker_twin import topics
from shaker_twin.cli.rig_sim import main as rig_sim

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]


def _statuses(diagnostics, name):
    return [status for message in diagnostics.messages() for status in message.status
            if status.name == name]


def test_a_looped_replay_restarts_every_window_cleanly(processes, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    bag = tmp_path / 'rig'
    # 4 s of a healthy rig at the paper's 10 Hz: every status OK throughout
    assert rig_sim(['-o', str(bag), '--duration', '4', '--noise', '0.05', '--seed', '2']) == 0
    processes.node('kinematics', '-p', 'use_sim_time:=true', '-p', 'marker_rate_hz:=0.0')
    processes.node('monitor', '-p', 'use_sim_time:=true')
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)
    # and a recorder on the same clock: its bag's time runs on over each jump
    recorded = tmp_path / 'recorded'
    processes.command('record', sys.executable, '-m', 'shaker_twin.cli.record', '-o',
                      str(recorded), '/' + topics.CRANK, '/' + topics.TRAY_ACCELERATIONS['upper'],
                      '--ros-args', '-p', 'use_sim_time:=true')
    # on sim time the nodes wait for /clock: the replay waits for them to be discovered
    # (nodes started alone take up to a few seconds)
    processes.command('replay', sys.executable, '-m', 'shaker_twin.cli.replay', str(bag),
                      '--clock', '--loop', '--delay', '4.0')
    # three passes of the bag (each starts its progress bar at 0 %): two jumps back of 4 s
    assert probe.spin_until(lambda: processes.output('replay').count(' 0%') >= 3
                            or processes.started['replay'].poll() is not None, 60.0), \
        processes.output('replay')
    probe.spin_for(3.0)
    monitor, kinematics = processes.output('monitor'), processes.output('kinematics')
    assert processes.started['monitor'].poll() is None, monitor
    assert processes.started['kinematics'].poll() is None, kinematics
    for tray in ('lower', 'intermediate', 'upper'):
        for name in (f'monitor: {tray} tray', f'monitor: {tray} rig'):
            levels = [ord(s.level) for s in _statuses(diagnostics, name)]
            heard = levels[next(i for i, level in enumerate(levels) if level != 3):]
            # after the first data: never a fault, never stuck STALE
            # the message names every status after the first data that was not OK
            assert heard and set(heard) <= {0}, (name, [
                (index, ord(s.level), s.message) for index, s in
                enumerate(_statuses(diagnostics, name)) if ord(s.level) != 0],
                monitor[-3000:])
    jumps = monitor.count('time went back')
    assert 2 <= jumps <= 3, monitor[-3000:]
    assert 'Traceback' not in monitor + kinematics
    # the recorder: every output matched to its crank sample loop by loop (exit 0: nothing
    # lacking), each jump said once, and the stamps keep their spacing across the seams
    processes.stop('replay')
    code = processes.stop('record', timeout=30.0)
    record = processes.output('record')
    assert code == 0, record[-3000:]
    assert 'Traceback' not in record and 1 <= record.count('the clock went back') <= 3, record
    from rosbags.highlevel import AnyReader
    with AnyReader([recorded]) as reader:
        crank = [connection for connection in reader.connections
                 if connection.topic == '/' + topics.CRANK]
        log_times = np.array([timestamp for _, timestamp, _ in reader.messages(crank)])
    steps = np.diff(log_times)
    assert len(log_times) > 4000 and np.all(steps > 0)
    # no run of messages squeezed into nanoseconds after a seam (the clamp alone stamped a
    # whole loop, 4000 of them, a nanosecond apart); a burst taken at one clock reading is
    # what queued while the recorder waited: a few, and on a loaded host (the suite's other
    # worker beside it) up to a few hundred, 229 seen: under a second of the 1 kHz crank
    squeezed = np.concatenate([[0], (steps < 1000).astype(int), [0]])
    edges = np.flatnonzero(np.diff(squeezed))
    longest = int(np.max(edges[1::2] - edges[::2])) if len(edges) else 0
    assert longest < 1000, longest
    assert (log_times[-1] - log_times[0]) * 1e-9 > 8.0


#: libfaketime, from Debian's faketime package: fakes the wall clock of the processes it is
#: preloaded into, from a file that can be changed while they run
LIBFAKETIME = Path('/usr/lib/x86_64-linux-gnu/faketime/libfaketimeMT.so.1')


@pytest.mark.skipif(not LIBFAKETIME.exists(), reason='libfaketime is not installed here '
                    '(Debian: apt-get install faketime)')
def test_a_wall_clock_set_back_does_not_stop_the_twin(processes, probe, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray
    from sensor_msgs.msg import JointState
    offset = tmp_path / 'offset'
    offset.write_text('+0\n')
    # the three nodes on one faked wall clock (the steady clock left alone), as a machine
    # whose clock is set back. libfaketime fakes the waits too, and under it the middleware
    # stalls for seconds after the step and Fast DDS may crash as a node stops, on either
    # executor, where a real step does neither (RELIABILITY.md, "Left as they are"): what is
    # asked here is what holds under it, on the SingleThreadedExecutor it was first tried on
    faked = {'LD_PRELOAD': str(LIBFAKETIME), 'FAKETIME_TIMESTAMP_FILE': str(offset),
             'FAKETIME_CACHE_DURATION': '1', 'FAKETIME_DONT_FAKE_MONOTONIC': '1',
             'SHAKER_TWIN_EXECUTOR': 'single'}
    for node in ('crank_driver', 'kinematics', 'monitor'):
        processes.node(node, *(['-p', 'marker_rate_hz:=0.0'] if node == 'kinematics' else []),
                       environment=faked)
    diagnostics = probe.record(topics.DIAGNOSTICS, DiagnosticArray)
    crank = probe.record(topics.CRANK, JointState)

    def upper_ok():
        statuses = _statuses(diagnostics, 'monitor: upper tray')
        return bool(statuses) and ord(statuses[-1].level) == 0 and \
            not dict((v.key, v.value) for v in statuses[-1].values).get('run_up')

    assert probe.spin_until(upper_ok, 40.0), processes.output('monitor')[-2000:]
    offset.write_text('-5\n')              # the wall clock set back 5 s
    stepped_at = time.time_ns()
    # the next 2.5 s. Only the start is the package's to keep: within one to four seconds of
    # the step the middleware was seen to stall the crank driver for 2-3 s (RELIABILITY.md,
    # left as it is), so what is asked is that nothing waits the 5 s out
    probe.spin_for(2.5)
    for name, recording in (('diagnostics', diagnostics), ('crank', crank)):
        arrivals = np.array(recording.arrivals)
        # taken after the step, within a second: the timer ticked on, the grid moved
        assert np.any((arrivals > stepped_at) & (arrivals < stepped_at + 1_000_000_000)), name
    assert 'the clock was stepped back by 5 s' in processes.output('crank_driver')
    assert 'time went back' in processes.output('monitor'), processes.output('monitor')
    # no alarm: judged on what came, the windows started again (STALE is the stall's)
    for tray in ('lower', 'intermediate', 'upper'):
        after = [message for message, arrival in zip(diagnostics.messages(),
                                                     diagnostics.arrivals)
                 if arrival >= stepped_at]
        levels = [ord(status.level) for message in after for status in message.status
                  if status.name == f'monitor: {tray} tray']
        assert levels and set(levels) <= {0, 3}, (tray, levels,
                                                  processes.output('monitor')[-2000:])
    for name in ('crank_driver', 'kinematics', 'monitor'):
        assert processes.started[name].poll() is None, processes.output(name)[-2000:]
