# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Run the DEM check's cases in Yade: ``python -m benchmarks.dem.run [--jobs 2] [--only TEXT]``.

Writes each case to ``benchmarks/dem/cases/<name>.json`` and Yade's result to
``benchmarks/dem/results/<name>.json``; a case whose result exists is not run again (delete it
to rerun). ``python -m benchmarks.dem.compare`` then sets the model beside the results.
Needs ``yade`` on PATH (Debian: ``apt-get install yade``).
"""

import argparse
from concurrent.futures import ThreadPoolExecutor
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys

from benchmarks.dem.cases import conveying_case, MATERIALS, screening_case

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / 'yade_deck.py'
#: The operating points of the check.
FREQUENCIES = (8.0, 10.0, 12.0)
TRAYS = ('lower', 'intermediate', 'upper')
#: Screening runs: spheres per class, and the simulated time once the screen opens [s].
PER_CLASS, SCREENING_SECONDS = 80, 3.0


def all_cases() -> list[dict]:
    """Return every case of the check."""
    cases = []
    for material in MATERIALS:
        for frequency in FREQUENCIES:
            for tray in TRAYS:
                for layers in (1, 4):
                    cases.append(conveying_case(tray, frequency, material, layers))
            for tray in ('upper', 'intermediate'):
                case = screening_case(tray, frequency, material, PER_CLASS,
                                      int(round(SCREENING_SECONDS * frequency)))
                case['dt_factor'] = 0.5
                cases.append(case)
    return cases


def run_case(case: dict, results: Path, cases: Path) -> str:
    """Run one case in Yade unless its result exists; return a line saying what happened."""
    result = results / f'{case["name"]}.json'
    if result.exists():
        return f'{case["name"]}: kept'
    case_file = cases / f'{case["name"]}.json'
    case_file.write_text(json.dumps(case), encoding='utf-8')
    partial = result.with_suffix('.partial')
    completed = subprocess.run(
        ['nice', '-n', '10', 'yade', '-n', '-x', str(SCRIPT), str(case_file), str(partial)],
        capture_output=True, text=True, timeout=3600, env={**os.environ, 'OMP_NUM_THREADS': '1'})
    if completed.returncode != 0 or not partial.exists():
        tail = (completed.stdout + completed.stderr).strip().splitlines()[-3:]
        return f'{case["name"]}: FAILED (exit {completed.returncode}) {" | ".join(tail)}'
    partial.rename(result)
    summary = json.loads(result.read_text(encoding='utf-8'))
    return (f'{case["name"]}: {summary["spheres"]} spheres, {summary["simulated_s"]:.2f} s in '
            f'{summary["wall_s"]:.0f} s')


def main(argv=None) -> int:
    """Run the cases not yet run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--jobs', type=int, default=2)
    parser.add_argument('--only', default='', help='run only cases whose name contains this')
    options = parser.parse_args(argv)
    if shutil.which('yade') is None:
        print('run: yade is not installed (Debian: apt-get install yade)', file=sys.stderr)
        return 2
    results, cases = HERE / 'results', HERE / 'cases'
    results.mkdir(exist_ok=True)
    cases.mkdir(exist_ok=True)
    todo = [case for case in all_cases() if options.only in case['name']]
    # the long screening runs first, so the two workers finish together
    todo.sort(key=lambda case: (not case['name'].startswith('screening-intermediate'),
                                case['name']))
    with ThreadPoolExecutor(options.jobs) as pool:
        for line in pool.map(lambda case: run_case(case, results, cases), todo):
            print(line, flush=True)
    return 0


if __name__ == '__main__':
    sys.exit(main())
