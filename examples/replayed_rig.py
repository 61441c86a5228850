# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""The twin beside a rig's recording: the rig's encoder, replayed, drives kinematics + monitor.

    python examples/replayed_rig.py --seconds 6

Simulates a rig recording with ``rig_sim`` (an encoder and three accelerometers, the upper
tray 8 % stronger than the drawing), replays it onto the graph, lets the twin follow the
replayed encoder, and prints the monitor's levels; then ``validate`` compares the rig's
accelerometers with the model (it fails on the upper tray, as it should).
"""

import argparse
from pathlib import Path
import subprocess
import sys
import tempfile

from shaker_twin.cli.rig_sim import main as rig_sim
from shaker_twin.cli.validate import main as validate
from shaker_twin.startup import Twin


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--seconds', type=float, default=6.0)
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp(prefix='replayed_rig-'))
    bag = folder / 'rig'
    rig_sim(['-o', str(bag), '--duration', str(args.seconds), '--amplitude-error', 'upper=0.08'])
    with Twin(nodes=('kinematics', 'monitor')) as twin:
        twin.wait_connected()
        replay = subprocess.Popen([sys.executable, '-m', 'shaker_twin.cli.replay', str(bag)])
        try:
            twin.run(args.seconds)
        finally:
            replay.wait(timeout=args.seconds + 30)
        print('levels of the twin following the rig:', twin.levels())
    code = validate([str(bag)])
    print('validate:', 'PASS' if code == 0 else 'FAIL (expected: the upper tray is 8 % high)')
    return 0 if code == 1 else 1


if __name__ == '__main__':
    sys.exit(main())
