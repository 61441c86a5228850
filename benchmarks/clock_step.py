# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Trial: the twin while this machine's wall clock is really stepped, back and forward.

Runs crank_driver, kinematics and monitor, each in its own process as bringup runs them, and
watches the crank stream and /diagnostics from this process. Then, ``--steps`` times, sets the
system clock back by ``--size`` seconds and, ``--seconds`` later, forward again to where it
would be had it never been stepped. After each step it counts what a user would see: the
longest gap between crank samples (steady clock), tray and drive statuses that left OK
(WARN or ERROR: an alarm; STALE: silence), the twin's own status, and the nodes alive. The
clock is put right again whatever happens (also on Ctrl-C).

It needs root (CAP_SYS_TIME) and steps the clock of the whole machine: run it by hand, with
nothing else running, never in CI. libfaketime does not stand in for it: it fakes the waits
themselves, and the middleware then stalls for seconds at a time after a faked step where a
real one does not. Run from the repository's top:

    sudo .venv/bin/python -m benchmarks.clock_step [--steps 5] [--size 5] [--update RELIABILITY.md]
"""

import os
from pathlib import Path
import random
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np
import rclpy
from rclpy.node import Node

from benchmarks.report import benchmark_parser, publish, reference_workload, stop_processes
from shaker_twin import topics
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.model.monitoring.limits import ERROR, LEVEL_NAMES, OK, STALE, WARN
from shaker_twin.nodes.qos import STATUS, STREAM_SUBSCRIBER
from shaker_twin.nodes.spin import new_executor

SECTION = 'clock-step'
SETTLE_S = 8.0
#: The statuses judged: an alarm from any of them after a step is a false one.
JUDGED = tuple(f'monitor: {tray} tray' for tray in TRAYS) + ('monitor: drive',)
TWIN = 'monitor: twin'


class _Watcher:
    """Arrivals of the crank (steady clock) and every status level, from this process."""

    def __init__(self):
        from diagnostic_msgs.msg import DiagnosticArray
        from sensor_msgs.msg import JointState
        self.node = Node('clock_step_watcher')
        self.crank: list[int] = []
        self.statuses: list[tuple[int, str, int, str]] = []
        self.node.create_subscription(JointState, topics.CRANK,
                                      lambda _: self.crank.append(time.monotonic_ns()),
                                      STREAM_SUBSCRIBER, raw=True)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._diagnostics,
                                      STATUS)
        self.executor = new_executor()
        self.executor.add_node(self.node)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _diagnostics(self, message) -> None:
        now = time.monotonic_ns()
        for status in message.status:
            self.statuses.append((now, status.name, ord(status.level), status.message))

    def _spin(self) -> None:
        while not self._stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=5.0)
        self.executor.remove_node(self.node)
        self.node.destroy_node()

    def after(self, since_ns: int, until_ns: int) -> dict:
        """Return what was seen between two steady times: the longest crank gap, alarms."""
        # from just before the step: a gap across it counts
        arrivals = np.array([t for t in self.crank if since_ns - 100_000_000 <= t <= until_ns])
        gap = float(np.max(np.diff(arrivals))) * 1e-9 if arrivals.size > 1 else float('inf')
        seen = [(name, level, text) for t, name, level, text in self.statuses
                if since_ns <= t <= until_ns]
        return {'gap': gap,
                'alarms': [f'{name}: {LEVEL_NAMES[level]} {text}' for name, level, text in seen
                           if name in JUDGED and level in (WARN, ERROR)],
                'stale': sum(1 for name, level, _ in seen if name in JUDGED and level == STALE),
                'twin': [f'{LEVEL_NAMES[level]} {text}' for name, level, text in seen
                         if name == TWIN and level != OK],
                'statuses': len(seen)}


def _start(folder: Path) -> dict[str, subprocess.Popen]:
    processes = {}
    for name in ('crank_driver', 'kinematics', 'monitor'):
        log = open(folder / f'{name}.log', 'w')
        processes[name] = subprocess.Popen(
            [sys.executable, '-m', f'shaker_twin.nodes.{name}'], stdout=log,
            stderr=subprocess.STDOUT, start_new_session=True)
    return processes


def run(steps: int, size: float, seconds: float, folder: Path) -> tuple[list[str], bool]:
    """Step the clock ``steps`` times each way; return the section's lines and whether it held."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    reference = reference_workload()
    # the true time, from the steady clock: the clock is put back to it after each step
    wall_at, steady_at = time.time_ns(), time.monotonic_ns()

    def true_ns() -> int:
        return wall_at + time.monotonic_ns() - steady_at

    processes = _start(folder)
    rclpy.init()
    watcher = _Watcher()
    seen: dict[str, list[dict]] = {'back': [], 'forward': []}
    try:
        time.sleep(SETTLE_S)
        for _ in range(steps):
            for direction, offset_ns in (('back', -round(size * 1e9)), ('forward', 0)):
                stepped = time.monotonic_ns()
                time.clock_settime_ns(time.CLOCK_REALTIME, true_ns() + offset_ns)
                time.sleep(seconds)
                seen[direction].append(watcher.after(stepped, time.monotonic_ns()))
    finally:
        time.clock_settime_ns(time.CLOCK_REALTIME, true_ns())
        watcher.close()
        rclpy.try_shutdown()
        alive = {name: process.poll() is None for name, process in processes.items()}
        stop_processes(list(processes.values()))
    codes = {name: process.returncode for name, process in processes.items()}
    lines = ['| step | steps | longest crank gap after it, median / worst [s] | tray and '
             'drive alarms (WARN, ERROR) | STALE statuses | the twin behind (its status not '
             'OK) |', '| --- | ---: | ---: | ---: | ---: | ---: |']
    held = all(alive.values()) and all(code == 0 for code in codes.values())
    for direction, runs in seen.items():
        gaps = [run['gap'] for run in runs]
        alarms = sum(len(run['alarms']) for run in runs)
        stale = sum(run['stale'] for run in runs)
        twin = sum(len(run['twin']) for run in runs)
        held = held and alarms == 0 and stale == 0 and max(gaps) < 0.5
        lines.append(f'| {size:g} s {direction} | {len(runs)} | {np.median(gaps):.3f} / '
                     f'{max(gaps):.3f} | {alarms} | {stale} | {twin} |')
        for run in runs:
            for text in run['alarms'] + run['twin']:
                lines.append(f'|  | | | `{text}` | | |')
    alive_text = ', '.join(f'{name} {"yes" if ok else "NO"}' for name, ok in alive.items())
    codes_text = ', '.join(f'{name} {code}' for name, code in codes.items())
    lines += ['', f'Each step watched for {seconds:g} s. The nodes alive through every step: '
              f'{alive_text}; their exit codes on SIGTERM at the end: {codes_text}. '
              f'Reference workload (benchmarks.report.reference_workload) '
              f'{reference * 1e3:.1f} ms.',
              f'Held (no alarm, no STALE, no crank gap of 0.5 s, every node alive and ending '
              f'with 0): {"yes" if held else "NO"}.']
    return lines, held


def main() -> int:
    """Run the trial; print (and with --update write) its section."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--steps', type=int, default=5)
    parser.add_argument('--size', type=float, default=5.0, help='seconds each step moves')
    parser.add_argument('--seconds', type=float, default=6.0, help='seconds watched per step')
    args = parser.parse_args()
    if not 0.1 <= args.size <= 3600.0 or args.steps < 1 or args.seconds < 1.0:
        parser.error('--size must be 0.1 to 3600 s, --steps at least 1, --seconds at least 1')
    try:
        time.clock_settime_ns(time.CLOCK_REALTIME, time.time_ns())
    except PermissionError:
        parser.error('stepping the clock needs root (CAP_SYS_TIME)')
    with tempfile.TemporaryDirectory(prefix='clock_step-') as folder:
        lines, held = run(args.steps, args.size, args.seconds, Path(folder))
    publish(SECTION, "The twin (crank_driver, kinematics, monitor) while the machine's wall "
            f'clock was set back by {args.size:g} s and forward again, {args.steps} times each '
            f'way, {time.strftime("%Y-%m-%d")}:', lines,
            f'sudo .venv/bin/python -m benchmarks.clock_step --steps {args.steps} --size '
            f'{args.size:g} --update RELIABILITY.md', args.update)
    return 0 if held else 1


if __name__ == '__main__':
    sys.exit(main())
