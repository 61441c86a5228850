# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Rig watching as a user sets it up on a busy machine, judged from outside the twin.

Two plain busy loops keep both cores busy; ``rig``, ``kinematics`` and ``monitor`` run as three
commands with their defaults; a watcher of its own (:mod:`benchmarks.rig_watcher`, an rclpy
process as a user's script is) sets the rig's faults through ``/rig/set_parameters`` and reads
``/diagnostics``. Each fault must show on its own tray within ``rig.window_cycles`` cycles +
0.5 s and no other tray may leave OK. ``python -m benchmarks.rig_watch_load --runs 20`` is the
same, twenty times (RELIABILITY.md).
"""

import json
import sys

import pytest

from benchmarks.rig_watch_load import FREQUENCY_HZ, judge, NODES, WINDOW_CYCLES

pytestmark = [pytest.mark.ros_graph, pytest.mark.usefixtures('ros_context')]

#: The watcher's whole run, at most: settling, two faults set and mended [s]
WATCH_TIMEOUT_S = 120.0


@pytest.mark.alone
@pytest.mark.parametrize('repeat', [1, 2])
def test_faults_show_on_their_own_tray_from_outside_with_both_cores_busy(processes, repeat):
    processes.busy_cores(2)
    for name in NODES:
        processes.node(name)
    watcher = processes.command('watcher', sys.executable, '-m', 'benchmarks.rig_watcher',
                                '--window-cycles', str(WINDOW_CYCLES),
                                '--frequency', str(FREQUENCY_HZ))
    watcher.wait(timeout=WATCH_TIMEOUT_S)
    lines = [line for line in processes.output('watcher').splitlines() if line.startswith('{')]
    assert lines, processes.output('watcher')[-2000:]
    result = json.loads(lines[-1])
    right, why = judge(result)
    # printed for RELIABILITY.md (pytest -s)
    print(f'repeat {repeat}: ' + ', '.join(f'{fault["fault"]} after '
                                           f'{fault.get("flagged_after_s") or float("nan"):.2f} s'
                                           for fault in result.get('faults', [])))
    if not right:
        # shown in full beside the failure (an assertion's message is cut short)
        print(why, processes.output('monitor')[-3000:], sep='\n')
    assert right, why
