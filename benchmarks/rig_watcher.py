# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Rig watching from outside, as a user tries it: a process of its own beside rig and monitor.

It watches ``/diagnostics`` and sets the rig's faults through ``/rig/set_parameters`` as a
user's script or ``ros2 param set`` would, in turn: the upper accelerometer reading 8 % high, then
the lower one 3 ms late, each mended before the next. It prints one JSON line: per fault, when
(after the set, by the statuses' stamps) its tray first left OK, the levels and messages of the
other trays meanwhile, and how old the statuses were on arrival. ``rig_watch_load`` and
``test_rig_load_graph`` start it beside the rig, kinematics and monitor, each a process.

    python -m benchmarks.rig_watcher [--window-cycles 4] [--frequency 10] [--timeout 6]
"""

import argparse
import json
import sys
import time

#: (tray, fault, value) set in turn, each mended before the next
FAULTS = (('upper', 'amplitude_error', 0.08), ('lower', 'lag_ms', 3.0))
TRAYS = ('lower', 'intermediate', 'upper')


def _stamp_ns(message) -> int:
    return message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec


def watch(window_cycles: int, frequency: float, timeout: float, settle_timeout: float) -> dict:
    """Run the faults in turn; return what was seen (module docstring)."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters
    from rclpy.node import Node

    rclpy.init()
    node = Node('rig_watcher')
    #: (stamp [ns], arrival [ns, the node clock], tray, level, message, values)
    seen: list[tuple[int, int, str, int, str, dict]] = []

    def on_diagnostics(message) -> None:
        arrival = node.get_clock().now().nanoseconds
        for status in message.status:
            if status.name.endswith(' rig'):
                tray = status.name.split(': ', 1)[-1].split(' ')[0]
                seen.append((_stamp_ns(message), arrival, tray, ord(status.level),
                             status.message, {v.key: v.value for v in status.values}))

    node.create_subscription(DiagnosticArray, '/diagnostics', on_diagnostics, 100)
    client = node.create_client(SetParameters, '/rig/set_parameters')

    def spin_until(condition, limit: float) -> bool:
        deadline = time.monotonic() + limit
        while time.monotonic() < deadline and not condition():
            rclpy.spin_once(node, timeout_sec=0.02)
        return condition()

    def latest(tray: str):
        for entry in reversed(seen):
            if entry[2] == tray:
                return entry
        return None

    def settled() -> bool:
        entries = [latest(tray) for tray in TRAYS]
        return all(entry is not None and entry[3] == 0 and
                   entry[5].get('cycles') == str(window_cycles) for entry in entries)

    def set_fault(name: str, value: float) -> int | None:
        request = SetParameters.Request(parameters=[Parameter(name=name, value=ParameterValue(
            type=ParameterType.PARAMETER_DOUBLE, double_value=value))])
        if not client.wait_for_service(timeout_sec=10.0):
            return None
        at = node.get_clock().now().nanoseconds
        future = client.call_async(request)
        spin_until(future.done, 10.0)
        return at if future.done() and future.result().results[0].successful else None

    result: dict = {'settled': spin_until(settled, settle_timeout), 'faults': []}
    try:
        if not result['settled']:
            # what each tray showed last, with the window it had filled and how old it was:
            # enough to tell a tray stuck running up from one whose window never filled
            now = node.get_clock().now().nanoseconds
            result['last'] = {tray: [entry[3], entry[4], entry[5].get('cycles'),
                                     round((now - entry[0]) * 1e-9, 2)]
                              if (entry := latest(tray)) else [-1, 'never heard', None, None]
                              for tray in TRAYS}
            return result
        spin_until(lambda: False, 1.0)
        for tray, fault, value in FAULTS:
            start = len(seen)
            set_at = set_fault(f'fault.{tray}.{fault}', value)
            if set_at is None:
                result['faults'].append({'fault': f'{tray}.{fault}', 'error': 'set failed'})
                continue

            def flagged(tray=tray, start=start, set_at=set_at) -> bool:
                return any(entry[2] == tray and entry[3] >= 1 and entry[0] >= set_at
                           for entry in seen[start:])

            spin_until(flagged, timeout)
            # a little longer: what the other trays show while the fault's window fills
            spin_until(lambda: False, 1.0)
            flags = [entry for entry in seen[start:] if entry[2] == tray and
                     entry[3] >= 1 and entry[0] >= set_at]
            firsts = [entry[0] for entry in flags]
            others = [(entry[2], entry[3], entry[4]) for entry in seen[start:]
                      if entry[2] != tray and entry[3] != 0]
            ages = [(entry[1] - entry[0]) * 1e-9 for entry in seen[start:]]
            mended_at = set_fault(f'fault.{tray}.{fault}', 0.0)
            mended = mended_at is not None and spin_until(
                lambda tray=tray, mended_at=mended_at: any(
                    entry[2] == tray and entry[3] == 0 and entry[0] >= mended_at
                    for entry in seen), timeout)
            spin_until(lambda: False, 1.0)
            result['faults'].append({
                'fault': f'{tray}.{fault}',
                'flagged_after_s': (min(firsts) - set_at) * 1e-9 if firsts else None,
                'flag_message': flags[0][4] if flags else None,
                'others_not_ok': others[:40], 'others_not_ok_count': len(others),
                'status_age_max_s': max(ages) if ages else None,
                'mended': mended})
        return result
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


def main(argv=None) -> int:
    """Print the watch's result as one JSON line."""
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--window-cycles', type=int, default=4)
    parser.add_argument('--frequency', type=float, default=10.0)
    parser.add_argument('--timeout', type=float, default=6.0)
    parser.add_argument('--settle-timeout', type=float, default=40.0)
    options = parser.parse_args(argv)
    result = watch(options.window_cycles, options.frequency, options.timeout,
                   options.settle_timeout)
    print(json.dumps(result), flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
