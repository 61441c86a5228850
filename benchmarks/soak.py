# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Soak: the twin through ``bringup --record`` for minutes at 1000 Hz; losses, memory, CPU.

Starts ``bringup --record`` (crank_driver at its default 1 kHz, kinematics, monitor, and the
recorder, each its own process; with ``--rig-sim`` the simulated rig node drives the crank and
its three accelerometers are watched, with ``--material`` the material node runs too), samples
every process's resident memory and CPU time every few seconds, stops it with SIGINT, and
reads the bag. ``--rate-hz`` runs the crank (the driver's or the rig's ``publish_rate_hz``, and
the monitor's ``rig.expected_rate_hz``) at another rate than 1000 Hz: on two cores the whole twin
with the rig, the material and the recorder does not keep up at 1 kHz (RELIABILITY.md).

- loss: every crank sample on the driver's exact grid (no gaps), and for every crank sample
  after the recorder had found all topics, each of the 11 outputs (9 tray messages, 2 drive
  wrenches) with its stamp;
- memory: each process's RSS growth from the end of the warm-up to the end (goal at most 2 %,
  issue 32's for the main job and issue 23's for the whole twin);
- CPU: each process's CPU time over the run, and over its second half, as a share of one core;
  beside it the reference workload, timed every minute (the host's own speed varies);
- false alarms: every status on ``/diagnostics`` (the bag's) that was not OK after the warm-up,
  counted by name, with its messages (the run has no fault, so each is a false alarm);
- the monitor's own counts, from its last statuses: accelerometer messages received, dropped
  and never taken (with ``--rig-sim``), and the tray and drive samples never taken.

Not part of the test suite (it runs for minutes). From the repository's top:

    python -m benchmarks.soak [--minutes 10] [--no-preallocate] [--rig-sim] [--material]
        [--rate-hz 1000] [--log FILE] [--starve ROLE [--stop-s 3] [--every-s 30]]
        [--update BENCHMARKS.md]

``--starve ROLE`` stops one process of the twin (SIGSTOP, then SIGCONT: a machine too busy for
it, at its worst) for ``--stop-s`` every ``--every-s`` after the warm-up, to the last half
minute: issue 32's bad input. Its own section, ``soak-starved``.
"""

from pathlib import Path
import signal
import subprocess
import sys
import tempfile
import time

import numpy as np
import psutil

from benchmarks.report import benchmark_parser, publish, reference_workload
from shaker_twin import topics
from shaker_twin.bags.reader import Bag

SECTION = 'soak'
#: the run with bringup --no-preallocate
BASELINE_SECTION = 'soak-no-preallocate'
#: the run with the rig simulated and watched, and the material node
RIG_SECTION = 'soak-rig-material'
SAMPLE_PERIOD_S = 5.0
WARM_UP_S = 60.0
#: The main job's goal (issue 32: 2 %, where it was 5 %) and the whole twin's (rig, material,
#: recorder: issue 23's hour).
GOAL_GROWTH = 0.02
WHOLE_TWIN_GOAL_GROWTH = 0.02
RATE_HZ = 1000.0
#: the run with one process stopped again and again (--starve)
STARVED_SECTION = 'soak-starved'
#: --starve stops nothing in the last this long of the run [s]: the bag's end is judged whole
STARVE_MARGIN_S = 30.0
#: How often the reference workload is timed during the run [s] (about 0.1 s of CPU each).
SPEED_PERIOD_S = 60.0


def cpu_jiffies() -> tuple[int, int]:
    """Return (steal, all) of the machine's CPU time so far, in jiffies (/proc/stat's cpu line).

    Steal is time the hypervisor ran something else while this machine's vCPUs had work: a
    busy host, not this machine. (0, 0) where there is no /proc/stat.
    """
    try:
        fields = Path('/proc/stat').read_text().split('\n', 1)[0].split()[1:]
    except OSError:
        return 0, 0
    values = [int(field) for field in fields[:8]]     # user .. steal (guest is in user)
    return (values[7] if len(values) > 7 else 0), sum(values)


def steal_line(jiffies: list[tuple[float, tuple[int, int]]]) -> str:
    """Say the hypervisor's steal over the run: in all, and its worst minute."""
    if len(jiffies) < 2 or jiffies[-1][1][1] == jiffies[0][1][1]:
        return '- steal (/proc/stat): not read'
    total = (jiffies[-1][1][0] - jiffies[0][1][0]) / (jiffies[-1][1][1] - jiffies[0][1][1])
    worst, at = 0.0, 0.0
    for index, (start, (steal, every)) in enumerate(jiffies):
        later = next(((t, j) for t, j in jiffies[index:] if t - start >= 60.0), None)
        if later is None:
            break
        share = (later[1][0] - steal) / max(1, later[1][1] - every)
        if share > worst:
            worst, at = share, start / 60.0
    return (f"- steal (the hypervisor's, /proc/stat, read every {SAMPLE_PERIOD_S:g} s): "
            f'{total:.1%} of the run; its worst minute {worst:.1%} (from {at:.1f} min)')


def _role(process: psutil.Process) -> str | None:
    line = ' '.join(process.cmdline())
    for role in ('crank_driver', 'kinematics', 'monitor', 'rig', 'material'):
        if f'shaker_twin.nodes.{role}' in line:
            return role
    return 'record' if 'shaker_twin.cli.record' in line else None


def _processes(bringup: psutil.Process) -> dict[str, psutil.Process]:
    """Return {role: process} of bringup and its children."""
    found = {'bringup': bringup}
    for child in bringup.children(recursive=True):
        try:
            role = _role(child)
        except psutil.Error:
            continue
        if role:
            found[role] = child
    return found


def _sample(bringup: psutil.Process) -> dict[str, tuple[int, float]]:
    """Return {role: (rss bytes, cpu seconds)} of bringup and its children."""
    sample = {}
    for role, process in _processes(bringup).items():
        try:
            times = process.cpu_times()
            sample[role] = (process.memory_info().rss, times.user + times.system)
        except psutil.Error:
            pass
    return sample


def _alarms(bag: Path, since_ns: int, until_ns: int) -> tuple[
        dict[str, list[str]], dict[str, int], dict[str, dict], dict[str, dict]]:
    """Return the statuses not OK from ``since_ns`` to ``until_ns``, and each one's values.

    The first maps a status name to its messages, the second to its first one's bag time
    [ns]; then each status's values at its last
    message before ``until_ns``, and at its last of all. From the stop on, the source is
    stopped first and each node in turn after it, so the nodes still running rightly say that
    their inputs went quiet: that is the stop, no false alarm.
    """
    from rosbags.highlevel import AnyReader
    alarms: dict[str, list[str]] = {}
    firsts: dict[str, int] = {}
    before_stop: dict[str, dict] = {}
    last: dict[str, dict] = {}
    with AnyReader([bag]) as reader:
        wanted = [c for c in reader.connections if c.topic == topics.DIAGNOSTICS]
        for connection, timestamp, data in reader.messages(connections=wanted):
            message = reader.deserialize(data, connection.msgtype)
            for status in message.status:
                last[status.name] = {value.key: value.value for value in status.values}
                if timestamp < until_ns:
                    before_stop[status.name] = last[status.name]
                if since_ns <= timestamp < until_ns and status.level != 0:
                    alarms.setdefault(status.name, []).append(
                        f'{status.level}: {status.message}')
                    firsts.setdefault(status.name, timestamp)
    return alarms, firsts, before_stop, last


def _minutes(stamp_ns: int, start_ns: int) -> str:
    return f'{(stamp_ns - start_ns) * 1e-9 / 60.0:.1f} min'


def _speed_line(speeds: list[tuple[float, float]]) -> str:
    """Say how the host's speed went: the reference workload over the run, slowest first."""
    if not speeds:
        return '- reference workload: not timed (the run was shorter than a sample)'
    times = np.array([seconds for _, seconds in speeds]) * 1e3
    slowest = sorted(speeds, key=lambda sample: -sample[1])[:3]
    return (f'- reference workload (benchmarks.report.reference_workload, timed every '
            f'{SPEED_PERIOD_S:g} s beside the twin): {len(times)} times, median '
            f'{np.median(times):.1f} ms, fastest {times.min():.1f} ms, slowest '
            + ', '.join(f'{seconds * 1e3:.1f} ms at {minute:.1f} min'
                        for minute, seconds in slowest))


def _rate_file(folder: Path, rate_hz: float) -> list[str]:
    """Return bringup's options for a crank at ``rate_hz`` (none at the default)."""
    if rate_hz == RATE_HZ:
        return []
    path = folder / 'rate.yaml'
    path.write_text(f'/**/crank_driver:\n  ros__parameters:\n    publish_rate_hz: {rate_hz!r}\n'
                    f'/**/rig:\n  ros__parameters:\n    publish_rate_hz: {rate_hz!r}\n'
                    f'/**/monitor:\n  ros__parameters:\n    rig.expected_rate_hz: {rate_hz!r}\n')
    return ['--params-file', str(path)]


def run(minutes: float, preallocate: bool, rig_sim: bool = False,
        material: bool = False, rate_hz: float = RATE_HZ, log: Path | None = None,
        starve: str | None = None, stop_s: float = 3.0, every_s: float = 30.0) -> list[str]:
    """Run the soak and return its section of BENCHMARKS.md, as lines.

    ``log``: a file for bringup's output (its table, the nodes' logs); None: dropped.
    ``starve``: the role of a process stopped for ``stop_s`` every ``every_s`` (module doc).
    """
    duration = minutes * 60.0
    period_ns = round(1e9 / rate_hz)
    goal_growth = WHOLE_TWIN_GOAL_GROWTH if rig_sim and material else GOAL_GROWTH
    with tempfile.TemporaryDirectory() as folder:
        bag = Path(folder) / 'soak'
        output = subprocess.DEVNULL if log is None else log.open('w', encoding='utf-8')
        process = subprocess.Popen([sys.executable, '-m', 'shaker_twin.cli.bringup', '--record',
                                    str(bag), *([] if preallocate else ['--no-preallocate']),
                                    *(['--rig-sim'] if rig_sim else []),
                                    *(['--material'] if material else []),
                                    *_rate_file(Path(folder), rate_hz)],
                                   stdout=output, stderr=subprocess.STDOUT,
                                   start_new_session=True)
        if log is not None:
            output.close()          # bringup writes through its own copy of the descriptor
        bringup = psutil.Process(process.pid)
        started = time.monotonic()
        samples: list[tuple[float, dict]] = []
        #: (minutes into the run, the reference workload [s]): the host's own speed, which on
        #: a shared machine varies by more than the twin's headroom
        speeds: list[tuple[float, float]] = []
        #: (seconds into the run, (steal, all) jiffies): the hypervisor's share
        jiffies: list[tuple[float, tuple[int, int]]] = [(0.0, cpu_jiffies())]
        next_speed = 0.0
        next_stop, stops = WARM_UP_S, 0
        try:
            while time.monotonic() - started < duration:
                time.sleep(SAMPLE_PERIOD_S)
                into = time.monotonic() - started
                if starve and next_stop <= into < duration - STARVE_MARGIN_S:
                    victim = _processes(bringup).get(starve)
                    if victim is not None:
                        victim.suspend()
                        try:
                            time.sleep(stop_s)
                        finally:
                            victim.resume()
                        stops += 1
                    next_stop = into + every_s
                samples.append((time.monotonic() - started, _sample(bringup)))
                jiffies.append((samples[-1][0], cpu_jiffies()))
                if samples[-1][0] >= next_speed:
                    speeds.append((samples[-1][0] / 60.0, reference_workload()))
                    next_speed += SPEED_PERIOD_S
                if process.poll() is not None:
                    raise RuntimeError(f'bringup ended early with code {process.returncode}')
        finally:
            # the bag's times are reception times on this clock
            stopped_ns = time.time_ns()
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
            code = process.wait(timeout=60.0)
        elapsed = time.monotonic() - started
        with Bag(bag) as recorded:
            arrays = recorded.read([topics.CRANK, *topics.OUTPUTS])
            size = sum(f.stat().st_size for f in bag.iterdir())
            bag_start = recorded.start_time
        alarms, firsts, stop_values, last_values = _alarms(
            bag, bag_start + int(WARM_UP_S * 1e9), stopped_ns)
    crank = np.sort(arrays[topics.CRANK]['stamps'])
    gaps = int(np.sum(np.diff(crank) != period_ns))
    first_complete = max(arrays[topic]['stamps'].min() for topic in topics.OUTPUTS)
    last_complete = min(arrays[topic]['stamps'].max() for topic in topics.OUTPUTS)
    covered = crank[(crank >= first_complete) & (crank <= last_complete)]
    missing = {topic: int(len(np.setdiff1d(covered, arrays[topic]['stamps'])))
               for topic in topics.OUTPUTS}
    lost = sum(missing.values())
    histories = ("allocated at their depths when created (bringup's default)" if preallocate
                 else 'grown by Fast DDS on demand (`--no-preallocate`)')
    lines = [f'Ran {elapsed / 60:.1f} min; bringup exited {code}; bag {size / 1e6:.0f} MB; '
             f'stream histories {histories}.', '',
             f'- crank samples in the bag: {len(crank):,}, gaps in the {period_ns / 1e6:g} ms '
             f'grid: {gaps}',
             f'- crank samples with all 11 outputs expected (after the recorder found every '
             f'topic): {len(covered):,}; outputs missing: {lost} '
             f'({"none lost" if lost == 0 and gaps == 0 else "LOSS"})'
             + ''.join(f'; {topic} {count}' for topic, count in missing.items() if count),
             f'- statuses not OK after the {WARM_UP_S:.0f} s warm-up and before the stop (false '
             f'alarms: the run has no fault): {sum(len(v) for v in alarms.values())}'
             + ''.join(f'; {name}: {len(messages)} (first, at {_minutes(firsts[name], bag_start)}:'
                       f' "{messages[0]}")' for name, messages in sorted(alarms.items())),
             _speed_line(speeds), steal_line(jiffies)]
    if starve:
        lines.insert(1, f'{starve} stopped (SIGSTOP) {stops} times for {stop_s:g} s, every '
                        f'{every_s:g} s from the end of the warm-up.')
    for name, values in sorted(last_values.items()):
        # the counts as they were before the stop, and in all (the stop's own in between)
        before = stop_values.get(name, {})
        if name.endswith(' rig'):
            lines.append(f'- {name}: {values.get("received")} accelerometer messages '
                         f'received, {values.get("dropped")} dropped ({before.get("dropped")} '
                         f'before the stop), {values.get("not_taken") or 0} sent but never '
                         f'taken ({before.get("not_taken") or 0} before the stop)')
        elif name.endswith((' tray', ': drive')) and 'not_taken' in values:
            # a best-effort link's losses on a busy machine: judged by the maxima, no alarm
            lines.append(f'- {name}: {values.get("samples")} samples, '
                         f'{values.get("not_taken")} sent but never taken '
                         f'({before.get("not_taken")} before the stop)')
    lines += ['',
              '| process | RSS after warm-up [MiB] | at half time | at end | growth | '
              'growth in the second half | peak | CPU [% of a core] | in the second half |',
              '| --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |']
    warm = next((s for t, s in samples if t >= WARM_UP_S), samples[0][1])
    half_time, half = next(((t, s) for t, s in samples if t >= elapsed / 2), samples[-1])
    end_time, end = samples[-1]
    worst = 0.0
    for role in ('crank_driver', 'rig', 'kinematics', 'monitor', 'material', 'record',
                 'bringup'):
        if role not in warm or role not in end or role not in half:
            continue
        growth = end[role][0] / warm[role][0] - 1.0
        worst = max(worst, growth)
        peak = max(s[role][0] for _, s in samples if role in s)
        lines.append(f'| {role} | {warm[role][0] / 2 ** 20:.1f} | {half[role][0] / 2 ** 20:.1f} '
                     f'| {end[role][0] / 2 ** 20:.1f} | {growth:+.1%} | '
                     f'{end[role][0] / half[role][0] - 1.0:+.1%} | {peak / 2 ** 20:.1f} | '
                     f'{100 * end[role][1] / end_time:.0f} | '
                     + (f'{100 * (end[role][1] - half[role][1]) / (end_time - half_time):.0f} |'
                        if end_time > half_time else '- |'))
    met = lost == 0 and gaps == 0 and worst <= goal_growth and not alarms
    lines += ['', f'Goals: zero loss end to end, no false alarm, and RSS growth of at most '
              f'{goal_growth:.0%} after {WARM_UP_S:.0f} s of warm-up: '
              f'{"met" if met else "NOT met"} in this run '
              f'(largest growth {worst:+.1%}).']
    return lines


def main() -> None:
    """Print the results; with --update, also write them into BENCHMARKS.md."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--minutes', type=float, default=10.0)
    parser.add_argument('--no-preallocate', action='store_true',
                        help="run bringup --no-preallocate (the baseline: Fast DDS's own "
                        'growth of the histories); its own section')
    parser.add_argument('--rig-sim', action='store_true',
                        help='the simulated rig drives the crank, watched by the monitor')
    parser.add_argument('--material', action='store_true', help='run the material node too')
    parser.add_argument('--rate-hz', type=float, default=RATE_HZ,
                        help='the crank (driver or rig) at this rate [Hz]')
    parser.add_argument('--log', type=Path, metavar='FILE',
                        help="write bringup's output (its table, the nodes' logs) to FILE")
    parser.add_argument('--starve', choices=('crank_driver', 'kinematics', 'monitor', 'rig',
                                             'material', 'record'),
                        help='stop this process again and again (its own section)')
    parser.add_argument('--stop-s', type=float, default=3.0, help='each stop [s]')
    parser.add_argument('--every-s', type=float, default=30.0, help='a stop every [s]')
    args = parser.parse_args()
    bringup_flags = (' --no-preallocate' if args.no_preallocate else '') + \
        (' --rig-sim' if args.rig_sim else '') + (' --material' if args.material else '')
    flag = bringup_flags + (f' --rate-hz {args.rate_hz:g}' if args.rate_hz != RATE_HZ else '')
    if args.starve:
        flag += f' --starve {args.starve} --stop-s {args.stop_s:g} --every-s {args.every_s:g}'
    section = STARVED_SECTION if args.starve else BASELINE_SECTION if args.no_preallocate \
        else RIG_SECTION if args.rig_sim or args.material else SECTION
    publish(section,
            f'The twin through `bringup --record{bringup_flags}` for {args.minutes:g} minutes at '
            f'{args.rate_hz:g} Hz: every process sampled every '
            f'{SAMPLE_PERIOD_S:g} s; the bag read afterwards.',
            run(args.minutes, not args.no_preallocate, args.rig_sim, args.material,
                args.rate_hz, args.log, args.starve, args.stop_s, args.every_s),
            f'python -m benchmarks.soak --minutes {args.minutes:g}{flag} --update BENCHMARKS.md',
            args.update)


if __name__ == '__main__':
    main()
