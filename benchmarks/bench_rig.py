# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: rig in the loop: fault-to-status latency, and what watching a rig costs the monitor.

1. The rig node, kinematics and monitor run; 20 times a fault is set through the rig node's
   parameter service (the upper tray reading 8 % high, or the lower one 3 ms late, in turn),
   and the time from the set to the first ``monitor: <tray> rig`` status at WARN is taken (its
   header stamp against the clock at the set); the fault is then mended and the status awaited
   back at OK. Goal: every detection within rig.window_cycles cycles plus 0.5 s (0.9 s at 10 Hz).
2. The monitor's CPU over 10 s with the twin alone (crank_driver, kinematics, monitor: three
   tray streams at 1 kHz) and beside the rig (rig, kinematics, monitor: three accelerometers at
   1 kHz more, a position-only encoder, and rig/<tray>/accel out), in one run, beside a fixed
   pure-Python reference workload timed in the same run. Goal: the rig adds at most 50 %.

    python -m benchmarks.bench_rig [--update BENCHMARKS.md]
"""

import os
import statistics
import subprocess
import sys
import tempfile
import time

import psutil

from benchmarks.report import benchmark_parser, publish, reference_workload, stop_processes
from shaker_twin import topics

SECTION = 'rig'
FAULTS = 20
WINDOW_CYCLES, FREQUENCY_HZ = 4, 10.0
BOUND_S = WINDOW_CYCLES / FREQUENCY_HZ + 0.5
CPU_SECONDS = 10.0


def _start(names: list[str], folder: str) -> list[subprocess.Popen]:
    processes = []
    for name in names:
        log = open(os.path.join(folder, f'{name}.log'), 'w')
        processes.append(subprocess.Popen(
            [sys.executable, '-m', f'shaker_twin.nodes.{name}', '--ros-args', '-p',
             'ramp_time_s:=0.5' if name in ('rig', 'crank_driver') else 'use_sim_time:=false'],
            stdout=log, stderr=subprocess.STDOUT, start_new_session=True))
        log.close()
    return processes


def _latencies(folder: str) -> list[float]:
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.node import Node

    processes = _start(['rig', 'kinematics', 'monitor'], folder)
    rclpy.init()
    node = Node('bench_rig')
    levels: list[tuple[int, str, int]] = []

    def on_diagnostics(message):
        stamp = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        for status in message.status:
            if status.name.endswith(' rig'):
                levels.append((stamp, status.name, ord(status.level)))

    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 100)
    client = node.create_client(SetParameters, '/rig/set_parameters')

    def spin_until(condition, timeout):
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline and not condition():
            rclpy.spin_once(node, timeout_sec=0.02)
        return condition()

    def set_fault(name, value):
        request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
        at = node.get_clock().now().nanoseconds
        future = client.call_async(request)
        spin_until(future.done, 10.0)
        return at

    def first(status, level, since):
        found = [stamp for stamp, name, got in levels
                 if name == status and got == level and stamp >= since]
        return min(found) if found else None

    latencies = []
    try:
        assert client.wait_for_service(timeout_sec=30.0)
        ready = spin_until(lambda: sum(1 for _, name, level in levels[-6:] if level == 0) >= 3,
                           40.0)
        assert ready, 'the rig statuses never settled'
        time.sleep(1.5)
        for index in range(FAULTS):
            tray, name, value = ('upper', 'fault.upper.amplitude_error', 0.08) if index % 2 \
                == 0 else ('lower', 'fault.lower.lag_ms', 3.0)
            status = topics.rig_status('monitor', tray)
            at = set_fault(name, value)
            spin_until(lambda: first(status, 1, at) is not None, 10.0)
            warned = first(status, 1, at)
            latencies.append(((warned - at) * 1e-9) if warned else float('inf'))
            mended = set_fault(name, 0.0)
            spin_until(lambda: first(status, 0, mended) is not None, 10.0)
            spin_until(lambda: False, 1.0)
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        stop_processes(processes)
    return latencies


def _monitor_cpu(names: list[str], folder: str) -> float:
    """Return the monitor's CPU seconds per second over CPU_SECONDS with ``names`` running."""
    processes = _start(names, folder)
    try:
        monitor = psutil.Process(processes[names.index('monitor')].pid)
        time.sleep(6.0)     # started, connected, the ramp done
        before = sum(monitor.cpu_times()[:2])
        time.sleep(CPU_SECONDS)
        return (sum(monitor.cpu_times()[:2]) - before) / CPU_SECONDS
    finally:
        stop_processes(processes)


def run() -> list[str]:
    """Measure both; return the section's lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', '91')
    os.environ.setdefault('ROS_AUTOMATIC_DISCOVERY_RANGE', 'LOCALHOST')
    with tempfile.TemporaryDirectory() as folder:
        latencies = _latencies(folder)
        reference_before = reference_workload()
        # interleaved, twice each: the machine's load drifts over a minute
        runs = {'twin': [], 'rig': []}
        for _ in range(2):
            runs['twin'].append(_monitor_cpu(['crank_driver', 'kinematics', 'monitor'], folder))
            runs['rig'].append(_monitor_cpu(['rig', 'kinematics', 'monitor'], folder))
        twin_only, with_rig = (statistics.mean(runs[kind]) for kind in ('twin', 'rig'))
        reference_after = reference_workload()
    detected = all(latency <= BOUND_S for latency in latencies)
    added = with_rig / twin_only - 1.0
    return [
        f'Fault to WARN over {FAULTS} faults (alternately fault.upper.amplitude_error 0.08 and '
        f'fault.lower.lag_ms 3): median {statistics.median(latencies):.2f} s, worst '
        f'{max(latencies):.2f} s, bound {BOUND_S:.1f} s (rig.window_cycles {WINDOW_CYCLES} at '
        f'{FREQUENCY_HZ:g} Hz plus 0.5 s): {"met every time" if detected else "NOT met"}.', '',
        '| monitor beside | CPU [% of a core] | CPU / reference workload |',
        '| --- | ---: | ---: |',
        f'| the twin alone (3 tray streams at 1 kHz) | {100 * twin_only:.1f} | '
        f'{twin_only / reference_before:.2f} |',
        f'| the rig too (+3 accelerometers at 1 kHz, rig/<tray>/accel out) | '
        f'{100 * with_rig:.1f} | {with_rig / reference_after:.2f} |', '',
        f'(Each the mean of two runs of {CPU_SECONDS:g} s, interleaved: twin alone '
        + ', '.join(f'{100 * v:.1f} %' for v in runs['twin']) + '; with the rig '
        + ', '.join(f'{100 * v:.1f} %' for v in runs['rig']) + '.)', '',
        f"The rig watching adds {100 * added:.0f} % to the monitor's CPU: goal at most 50 %, "
        f'{"met" if added <= 0.5 else "NOT met"} in this run. Reference workload (a fixed '
        f'pure-Python loop): {reference_before * 1e3:.1f} ms before, {reference_after * 1e3:.1f}'
        ' ms after.']


def main() -> None:
    """Run the benchmark."""
    args = benchmark_parser(__doc__).parse_args()
    publish(SECTION, 'Rig in the loop: ' + __doc__.split('\n\n')[1].replace('\n', ' '),
            run(), 'python -m benchmarks.bench_rig --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
