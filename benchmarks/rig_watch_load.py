# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Rig watching on a busy machine, as a new user sets it up: N runs, each judged right or wrong.

Each run, on a ROS domain of its own: two plain busy loops (``python3 -c 'while True: pass'``,
normal priority), then ``rig``, ``kinematics`` and ``monitor`` each started as its own command
with its defaults (as ``ros2 run`` starts them), and :mod:`benchmarks.rig_watcher` in a process
of its own setting the faults and watching ``/diagnostics``. A run is right when each fault
shows on its own tray within ``rig.window_cycles`` cycles + 0.5 s of its set and no other
tray's rig status leaves OK meanwhile.

    python -m benchmarks.rig_watch_load [--runs 20] [--busy 2] [--update RELIABILITY.md]
"""

import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import threading
import time

from benchmarks.report import benchmark_parser, machine_description, stop_processes, \
    update_section

SECTION = 'rig-watch-load'
NODES = ('rig', 'kinematics', 'monitor')
WINDOW_CYCLES, FREQUENCY_HZ = 4, 10.0
BOUND_S = WINDOW_CYCLES / FREQUENCY_HZ + 0.5
RUN_TIMEOUT_S = 150.0


def starve(nodes: dict[str, subprocess.Popen], done: threading.Event, log: list) -> None:
    """Until ``done``: every 2-5 s, stop one of ``nodes`` (SIGSTOP) for 0.5-3 s, then go on."""
    chance = random.Random()
    while not done.wait(chance.uniform(2.0, 5.0)):
        victim = chance.choice(sorted(nodes))
        pause = chance.uniform(0.5, 3.0)
        log.append((victim, round(pause, 2)))
        nodes[victim].send_signal(signal.SIGSTOP)
        done.wait(pause)
        nodes[victim].send_signal(signal.SIGCONT)


def one_run(busy: int, folder: str, starving: bool = False,
            victims: tuple[str, ...] = NODES) -> dict:
    """Run the set-up once; return the watcher's result with the run's verdict.

    ``starving``: the ``victims`` are stopped now and then (:func:`starve`); the run is judged
    on false faults only (a stopped monitor flags late, by as long as it was stopped).
    """
    environment = dict(os.environ, ROS_DOMAIN_ID=str(random.SystemRandom().randint(1, 101)),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    processes = []

    def start(name: str, argv: list[str]) -> subprocess.Popen:
        log = open(os.path.join(folder, f'{name}.log'), 'w')
        process = subprocess.Popen(argv, stdout=log, stderr=subprocess.STDOUT,
                                   stdin=subprocess.DEVNULL, start_new_session=True,
                                   env=environment)
        log.close()
        processes.append(process)
        return process

    try:
        for index in range(busy):
            start(f'busy{index}', [sys.executable, '-c', 'while True: pass'])
        nodes = {name: start(name, [sys.executable, '-m', f'shaker_twin.nodes.{name}'])
                 for name in NODES}
        watcher = start('watcher', [sys.executable, '-m', 'benchmarks.rig_watcher',
                                    '--window-cycles', str(WINDOW_CYCLES),
                                    '--frequency', str(FREQUENCY_HZ)])
        done, pauses = threading.Event(), []
        chaos = threading.Thread(target=starve, args=(
            {name: nodes[name] for name in victims}, done, pauses))
        if starving:
            chaos.start()
        try:
            watcher.wait(timeout=RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            return {'right': False, 'why': 'the watcher did not finish'}
        finally:
            done.set()
            if starving:
                chaos.join()
        lines = [line for line in open(os.path.join(folder, 'watcher.log')).read().splitlines()
                 if line.startswith('{')]
        if not lines:
            return {'right': False, 'why': 'the watcher printed no result'}
        result = json.loads(lines[-1])
    finally:
        stop_processes(processes)
    result['pauses'] = pauses
    result['right'], result['why'] = judge(result, starving)
    return result


def judge(result: dict, starving: bool = False) -> tuple[bool, str]:
    """Return whether a watcher's result is a right run, and why not."""
    if not result.get('settled'):
        return False, f'never settled: {result.get("last")}'
    for fault in result['faults']:
        after = fault.get('flagged_after_s')
        if after is None:
            return False, f'{fault["fault"]} never flagged'
        if after > BOUND_S and not starving:
            return False, f'{fault["fault"]} flagged after {after:.2f} s'
        faults = [entry for entry in fault['others_not_ok'] if entry[1] in (1, 2)]
        if fault['others_not_ok_count'] and (faults or not starving):
            shown = (faults or fault['others_not_ok'])[:3]
            return False, f'{fault["fault"]}: other trays left OK: {shown}'
        if not fault.get('mended'):
            return False, f'{fault["fault"]} not back to OK after its mend'
    return True, ''


def main(argv=None) -> int:
    """Run the set-up ``--runs`` times; print each run and the tally."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--runs', type=int, default=20)
    parser.add_argument('--busy', type=int, default=2, help='busy loops beside the twin')
    parser.add_argument('--starve', action='store_true',
                        help='stop a random node for 0.5-3 s every 2-5 s (SIGSTOP)')
    parser.add_argument('--victims', default=','.join(NODES),
                        help='the nodes --starve stops, comma-separated (default: all three)')
    options = parser.parse_args(argv)
    unknown = set(options.victims.split(',')) - set(NODES)
    if unknown:
        parser.error(f'--victims: {", ".join(sorted(unknown))}: not one of {", ".join(NODES)}')
    results = []
    started = time.monotonic()
    for run in range(options.runs):
        with tempfile.TemporaryDirectory() as folder:
            result = one_run(options.busy, folder, options.starve,
                             tuple(options.victims.split(',')))
            if not result['right']:
                print(f'--- run {run + 1}: {json.dumps(result)}', file=sys.stderr)
                for name in NODES:
                    print(f'--- {name}.log (tail)\n' + open(os.path.join(folder, f'{name}.log'))
                          .read()[-3000:], file=sys.stderr)
        results.append(result)
        detections = ', '.join(f'{fault["fault"]} {fault.get("flagged_after_s") or 0:.2f} s'
                               for fault in result.get('faults', []))
        print(f'run {run + 1}: {"right" if result["right"] else "WRONG: " + result["why"]}'
              f' ({detections})', flush=True)
    right = sum(result['right'] for result in results)
    times = [fault['flagged_after_s'] for result in results for fault in result.get('faults', [])
             if fault.get('flagged_after_s') is not None]
    lines = [f'Rig watching from outside with {options.busy} busy loops beside it (rig, '
             'kinematics, monitor and a watcher, each a process of its own, their defaults): '
             f'**{right} of {len(results)} runs right** (each fault on its own tray within '
             f'{BOUND_S:.1f} s, no other tray leaving OK).',
             '',
             f'Detections: {len(times)}, slowest {max(times, default=float("nan")):.2f} s, '
             f'median {sorted(times)[len(times) // 2] if times else float("nan"):.2f} s. '
             f'Wall time {time.monotonic() - started:.0f} s.',
             '', f'Machine: {machine_description()}.', '',
             f'Reproduce: `python -m benchmarks.rig_watch_load --runs {options.runs} '
             f'--busy {options.busy}`']
    print('\n'.join(lines))
    if options.update:
        update_section(options.update, SECTION, lines)
    return 0 if right == len(results) else 1


if __name__ == '__main__':
    sys.exit(main())
