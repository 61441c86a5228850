# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: how soon bringup's live table shows every tray, from the monitor's first word.

README command 1 (``bringup``) is started again and again; each line of its output is timed on
arrival. The monitor logs its first level change (``none -> ...``) with the wall-clock stamp of
the moment it publishes its first ``/diagnostics``; the table is ready at the arrival of the
first block in which every tray has values. Reported: median and worst of that delay over the
starts, beside the same starts with Fast DDS's own discovery settings (a profiles file of the
user's own that sets nothing, so bringup leaves discovery to Fast DDS's defaults), interleaved
start by start. Run from the repository's top:

    python -m benchmarks.bench_startup [--starts 20] [--update BENCHMARKS.md]
"""

import os
from pathlib import Path
import random
import re
import subprocess
import sys
import tempfile
import time

import numpy as np

from benchmarks.report import benchmark_parser, publish

SECTION = 'startup'
GOAL_S = 1.5
TRAYS = ('lower', 'intermediate', 'upper')
_STAMP = re.compile(r'\[monitor\] \[\w+\] \[(\d+\.\d+)\] \[monitor\]: \w+ tray: none ->')
#: A profiles file that sets nothing: bringup then leaves Fast DDS to its defaults.
_EMPTY_PROFILES = ('<?xml version="1.0" encoding="UTF-8"?>\n<dds xmlns="http://www.eprosima.com/'
                   'XMLSchemas/fastRTPS_Profiles"><profiles/></dds>\n')


def one_start(duration: float, environment: dict[str, str]) -> float:
    """Run bringup once; return the table's delay after the monitor's first publication [s]."""
    process = subprocess.Popen([sys.executable, '-m', 'shaker_twin.cli.bringup', '--duration',
                                str(duration)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, env=environment)
    first_publication = ready = None
    shown: dict[str, bool] = {}
    for line in process.stdout:
        arrived = time.time()
        match = _STAMP.search(line)
        if match and first_publication is None:
            first_publication = float(match.group(1))
        fields = line.split()
        if line.startswith('shaker_twin  t ='):
            shown = {}
        elif fields and fields[0] in TRAYS and len(fields) >= 2 and ready is None:
            shown[fields[0]] = fields[1] != '-'
            if len(shown) == len(TRAYS) and all(shown.values()):
                ready = arrived
    process.wait(timeout=30)
    if first_publication is None or ready is None:
        return float('nan')
    return ready - first_publication


def run(starts: int, duration: float) -> list[str]:
    """Start bringup ``starts`` times each way; return the BENCHMARKS.md section, as lines."""
    environment = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST')
    environment.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    empty = Path(tempfile.mkdtemp()) / 'empty.xml'
    empty.write_text(_EMPTY_PROFILES)
    ways = {"bringup's discovery settings": environment,
            "Fast DDS's defaults": dict(environment, FASTRTPS_DEFAULT_PROFILES_FILE=str(empty))}
    delays: dict[str, list[float]] = {way: [] for way in ways}
    for _ in range(starts):
        for way, env in ways.items():
            env = dict(env, ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 101)))
            delays[way].append(one_start(duration, env))
    empty.unlink()
    lines = ['| discovery | starts | table ready, median [s] | worst [s] | within '
             f'{GOAL_S:g} s |', '| --- | ---: | ---: | ---: | ---: |']
    for way, values in delays.items():
        finite = np.array([v for v in values if np.isfinite(v)])
        never = len(values) - len(finite)
        worst = 'never' if never else f'{finite.max():.2f}'
        lines.append(f'| {way} | {len(values)} | '
                     f'{np.median(finite) if len(finite) else float("nan"):.2f} | {worst} | '
                     f'{int(np.sum(finite <= GOAL_S))} of {len(values)} |')
    ours = np.array(delays["bringup's discovery settings"])
    met = bool(np.all(np.isfinite(ours)) and np.all(ours <= GOAL_S))
    lines += ['', f"Goal: every tray in the table within {GOAL_S:g} s of the monitor's first "
              f'publication, every time: {"met" if met else "NOT met"} in this run.']
    return lines


def main() -> None:
    """Run the benchmark."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--starts', type=int, default=20)
    parser.add_argument('--duration', type=float, default=4.0)
    args = parser.parse_args()
    publish(SECTION, f'README command 1 (`bringup --duration {args.duration:g}`) started '
            f"{args.starts} times with bringup's Fast DDS discovery settings and as many with "
            "Fast DDS's defaults, interleaved; each output line timed on arrival. The delay runs "
            "from the monitor's first `/diagnostics` (the stamp of its first log line) to the "
            'first table in which every tray has values.', run(args.starts, args.duration),
            'python -m benchmarks.bench_startup --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
