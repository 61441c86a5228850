# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Two conveyors on one ROS graph, in namespaces /line1 and /line2, at two crank speeds.

    python examples/two_conveyors.py --seconds 5

Each twin's topics and diagnostics live in its own namespace; halfway through, line2's crank
is slowed through its parameter service, as a script on a test bench would.
"""

import argparse
import sys

from shaker_twin.startup import Twin


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=5.0)
    args = parser.parse_args()
    fast = {'crank_driver': {'frequency_hz': 10.0, 'ramp_time_s': 0.5}}
    slow = {'crank_driver': {'frequency_hz': 6.0, 'ramp_time_s': 0.5}}
    with Twin(namespace='/line1', parameters=fast) as line1, \
            Twin(namespace='/line2', parameters=slow) as line2:
        line1.wait_connected()
        line2.wait_connected()
        line1.run(args.seconds / 2)
        line2.set_parameters('crank_driver', {'frequency_hz': 4.0})
        line1.run(args.seconds / 2)
        for twin in (line1, line2):
            hz = twin.get_parameter('crank_driver', 'frequency_hz')
            print(f'{twin.namespace}: crank set to {hz:g} Hz; levels {twin.levels()}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
