# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Run the DEM check's cases in Yade, each a task on Dask distributed.

``python -m benchmarks.dem.run [--jobs 2] [--only TEXT] [--scheduler ADDRESS] [--list]``

Each case is written to ``benchmarks/dem/cases/<name>.json`` and Yade's result to
``benchmarks/dem/results/<name>.json``. The campaign is resumable: a case whose result exists is
kept and not run again (delete the result to rerun it), and a result is written the moment its
task ends, so a campaign stopped half-way loses only the cases under way.

Where the cases run:

- by default on a local Dask cluster of ``--jobs`` single-threaded worker processes on this
  machine (its dashboard address is printed);
- ``--scheduler tcp://HOST:8786`` sends them to a running Dask scheduler instead, whose
  workers may be on other machines. For a Slurm or PBS cluster, start one with
  ``dask-jobqueue`` (``SLURMCluster(...).scale(jobs=N)``) and pass its ``scheduler_address``.
  A worker needs ``yade`` on its PATH and this package importable; the case and Yade's script
  travel with the task, and the result comes back to the client, which writes it here.

Progress: one line per finished case (``[k/N]``, its cost, and the time left at the rate so
far). ``python -m benchmarks.dem.compare`` then sets the model beside the results. Needs
``yade`` (Debian: ``apt-get install yade``) and ``dask[distributed]`` (the ``dem`` extra).
"""

import argparse
import json
import os
from pathlib import Path
import shutil
import subprocess
import sys
import tempfile
import time

from benchmarks.dem.cases import (blinding_cases, contact_check_cases, conveying_case,
                                  MATERIALS, ROLLING_MATERIALS, screening_case)

HERE = Path(__file__).resolve().parent
SCRIPT = HERE / 'yade_deck.py'
#: A case names its Yade script (``"script"``); the deck's by default.
SCRIPTS = {'yade_deck.py': SCRIPT, 'yade_drop.py': HERE / 'yade_drop.py',
           'yade_repose.py': HERE / 'yade_repose.py'}
#: Spheres poured for an angle of repose.
REPOSE_SPHERES = 300
#: The operating points of the check.
FREQUENCIES = (8.0, 10.0, 12.0)
TRAYS = ('lower', 'intermediate', 'upper')
#: Screening runs: spheres per class, and the simulated time once the screen opens [s].
PER_CLASS, SCREENING_SECONDS = 80, 3.0
#: One Yade run may take this long before it is given up [s].
CASE_TIMEOUT_S = 3600


def all_cases() -> list[dict]:
    """Return every case of the check: rotation blocked, then rotation free (screening in both).

    Each material's drop test (its effective restitution) is a case too, and each material's
    angle of repose (the heap its spheres pour: the calibration of a rolling resistance); last,
    the contact-law check (:func:`~benchmarks.dem.cases.contact_check_cases`), and the blinding
    series (:func:`~benchmarks.dem.cases.blinding_cases`).
    """
    cases = [{'name': f'drop-{material.name}', 'script': 'yade_drop.py',
              'material': material.as_dict(), **material.contact}
             for material in (*MATERIALS, *ROLLING_MATERIALS)]
    cases += [{'name': f'repose-{material.name}', 'script': 'yade_repose.py',
               'material': material.as_dict(), 'spheres': REPOSE_SPHERES,
               'blocked_rotation': material.rolling_friction is None}
              for material in (MATERIALS[0], *ROLLING_MATERIALS)]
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
    for material in ROLLING_MATERIALS:
        for frequency in FREQUENCIES:
            for tray in TRAYS:
                for layers in (1, 4):
                    cases.append(conveying_case(tray, frequency, material, layers))
    # screening with rotation free, as a DEM user sets spheres up: the same batches
    for material in ROLLING_MATERIALS:
        for frequency in FREQUENCIES:
            for tray in ('upper', 'intermediate'):
                case = screening_case(tray, frequency, material, PER_CLASS,
                                      int(round(SCREENING_SECONDS * frequency)))
                case['dt_factor'] = 0.5
                cases.append(case)
    # the contact law's own share in a thrown layer's speed (compare's contact table)
    cases += contact_check_cases()
    # the blinding series: fines under one oversize class, a layer of it, on the rod deck
    for case in blinding_cases(SCREENING_SECONDS):
        case['dt_factor'] = 0.5
        cases.append(case)
    return cases


def run_in_yade(case: dict, script_text: str) -> tuple[str, dict | None]:
    """Run one case in Yade in a scratch folder; return a line and the result (None: failed).

    The task of a Dask worker: it needs only ``yade`` on the worker's PATH, since the case and
    the script come with it and the result goes back to the client.
    """
    with tempfile.TemporaryDirectory(prefix='shaker-dem-') as scratch:
        folder = Path(scratch)
        (folder / 'script.py').write_text(script_text, encoding='utf-8')
        (folder / 'case.json').write_text(json.dumps(case), encoding='utf-8')
        try:
            completed = subprocess.run(
                ['nice', '-n', '10', 'yade', '-n', '-x', 'script.py', 'case.json',
                 'result.json'], cwd=folder, capture_output=True, text=True,
                timeout=CASE_TIMEOUT_S, env={**os.environ, 'OMP_NUM_THREADS': '1'})
        except subprocess.TimeoutExpired:
            return f'{case["name"]}: FAILED (over {CASE_TIMEOUT_S} s)', None
        result = folder / 'result.json'
        if completed.returncode != 0 or not result.exists():
            tail = (completed.stdout + completed.stderr).strip().splitlines()[-3:]
            return f'{case["name"]}: FAILED (exit {completed.returncode}) {" | ".join(tail)}', None
        summary = json.loads(result.read_text(encoding='utf-8'))
    if 'angle_of_repose_deg' in summary:
        return (f'{case["name"]}: angle of repose {summary["angle_of_repose_deg"]:.1f} deg in '
                f'{summary["wall_s"]:.0f} s'), summary
    if 'effective_restitution' in summary:
        return (f'{case["name"]}: effective restitution {summary["effective_restitution"]:.3f} '
                f'(set {summary["set_restitution"]:g})'), summary
    return (f'{case["name"]}: {summary["spheres"]} spheres, {summary["simulated_s"]:.2f} s in '
            f'{summary["wall_s"]:.0f} s'), summary


def _client(options):
    from dask.distributed import Client, LocalCluster   # the dem extra; imported when run
    if options.scheduler:
        return Client(options.scheduler), None
    cluster = LocalCluster(n_workers=options.jobs, threads_per_worker=1, processes=True,
                           dashboard_address=':0')
    return Client(cluster), cluster


def main(argv=None) -> int:
    """Run the cases not yet run."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument('--jobs', type=int, default=2,
                        help='local worker processes (ignored with --scheduler)')
    parser.add_argument('--only', default='', help='run only cases whose name contains this')
    parser.add_argument('--scheduler', default='', metavar='ADDRESS',
                        help='a running Dask scheduler (tcp://HOST:PORT) to send the cases to')
    parser.add_argument('--list', action='store_true',
                        help='list the cases and whether each has a result, and stop')
    options = parser.parse_args(argv)
    results, cases = HERE / 'results', HERE / 'cases'
    todo, kept = [], 0
    for case in all_cases():
        if options.only not in case['name']:
            continue
        if (results / f'{case["name"]}.json').exists():
            kept += 1
        else:
            todo.append(case)
    if options.list:
        for case in all_cases():
            if options.only in case['name']:
                done = (results / f'{case["name"]}.json').exists()
                print(f'{"done" if done else "todo"}  {case["name"]}')
        return 0
    print(f'run: {len(todo)} cases to run, {kept} kept from earlier runs', flush=True)
    if not todo:
        return 0
    if not options.scheduler and shutil.which('yade') is None:
        print('run: yade is not installed (Debian: apt-get install yade)', file=sys.stderr)
        return 2
    try:
        from dask.distributed import as_completed
    except ImportError:
        print("run: needs Dask distributed: pip install 'dask[distributed]' (the dem extra)",
              file=sys.stderr)
        return 2
    results.mkdir(exist_ok=True)
    cases.mkdir(exist_ok=True)
    # the long screening runs first, so the workers finish together
    todo.sort(key=lambda case: (not case['name'].startswith('screening-intermediate'),
                                not case['name'].startswith('screening'), case['name']))
    scripts = {name: path.read_text(encoding='utf-8') for name, path in SCRIPTS.items()}
    client, cluster = _client(options)
    print(f'run: Dask dashboard at {client.dashboard_link}', flush=True)
    failed = 0
    started = time.monotonic()
    try:
        futures = {}
        for case in todo:
            (cases / f'{case["name"]}.json').write_text(json.dumps(case), encoding='utf-8')
            script = scripts[case.get('script', 'yade_deck.py')]
            futures[client.submit(run_in_yade, case, script, key=f'dem-{case["name"]}',
                                  pure=False)] = case
        for index, future in enumerate(as_completed(futures), start=1):
            case = futures[future]
            line, summary = future.result()
            if summary is None:
                failed += 1
            else:
                # written at once and whole: a stopped campaign keeps every finished case
                partial = results / f'{case["name"]}.partial'
                partial.write_text(json.dumps(summary), encoding='utf-8')
                partial.rename(results / f'{case["name"]}.json')
            elapsed = time.monotonic() - started
            left = elapsed / index * (len(todo) - index)
            print(f'[{index}/{len(todo)}] {line}; {elapsed / 60:.1f} min so far, about '
                  f'{left / 60:.0f} min left', flush=True)
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return 1 if failed else 0


if __name__ == '__main__':
    sys.exit(main())
