# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The twin through a run-up sweep, recorded, then validated against the model.

    python examples/run_up_sweep.py sweep_bag --from 4 --to 12 --seconds 8

Starts the three nodes with a sweep of the crank frequency, records the run, prints the
monitor's levels at the end, and runs ``validate`` on the bag (exit code: validate's).
"""

import argparse
import sys

from shaker_twin.cli.validate import main as validate
from shaker_twin.startup import Twin


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('bag', help='the bag folder to write')
    parser.add_argument('--from', dest='start_hz', type=float, default=4.0)
    parser.add_argument('--to', dest='stop_hz', type=float, default=12.0)
    parser.add_argument('--seconds', type=float, default=8.0, help='sweep duration')
    args = parser.parse_args()
    sweep = {'sweep.start_hz': args.start_hz, 'sweep.stop_hz': args.stop_hz,
             'sweep.duration_s': args.seconds, 'ramp_time_s': 1.0}
    with Twin(parameters={'crank_driver': sweep}) as twin:
        twin.wait_connected()
        with twin.record(args.bag):
            # the ramp to the start frequency, then the sweep
            twin.run(1.0 + args.seconds + 0.5)
        print('levels at the end of the sweep:', twin.levels())
    return validate([args.bag])


if __name__ == '__main__':
    sys.exit(main())
