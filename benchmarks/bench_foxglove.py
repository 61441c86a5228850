# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: what the Foxglove server adds to the twin at 1 kHz, against the twin alone.

Runs in the same process, interleaved, each after a warm-up, the CPU of every process read
from outside: the twin alone (crank_driver, kinematics, monitor in their own processes), then
the server with no viewer, with a viewer (a WebSocket client in this process, as the Foxglove app
would be) subscribed to what the package's layout shows, and with one on every channel; the
server once in the kinematics process, as ``bringup --foxglove`` runs it (``nodes.composed``),
and once as a ``foxglove_server`` process of its own, as a user runs it beside any graph.
What the server costs is the whole difference against the twin alone: its own work and what
the twin's publishers spend on one more reader. The viewer's own CPU is not counted (it is the
app, on the user's machine). The messages the viewer got are counted per topic, to show the
thinning of the 1 kHz streams. Run from the repository's top:

    python -m benchmarks.bench_foxglove [--seconds 15] [--update BENCHMARKS.md]
"""

import json
import os
from pathlib import Path
import random
import shutil
import socket
import statistics
import subprocess
import tempfile
import threading
import time

import psutil

from benchmarks.bench_twin import _command
from benchmarks.report import benchmark_parser, publish, reference_workload, stop_processes
from shaker_twin import topics
from shaker_twin.nodes.qos import fast_dds_profiles

SECTION = 'foxglove'
#: The issue's goal: the bridge adds at most this much of one core [%].
GOAL_PERCENT = 10.0
WARM_UP_S = 5.0
MAX_RATE_HZ = 100.0
SUBPROTOCOL = 'foxglove.sdk.v1'
LAYOUT = Path(__file__).resolve().parents[1] / 'config' / 'shaker_twin.foxglove.json'
#: The server in the kinematics process (bringup's), and in a process of its own.
HOSTED, OWN = 'in kinematics (bringup --foxglove)', 'foxglove_server alone'
NO_VIEWER, LAYOUT_VIEWER, EVERY_VIEWER = ('no viewer', "a viewer with the package's layout",
                                          'a viewer on every channel')
SLOW_RATE_HZ = 10.0
SLOW_CASE = f'{OWN}, {EVERY_VIEWER}, max_rate_hz {SLOW_RATE_HZ:g}'


class Viewer(threading.Thread):
    """A WebSocket client that subscribes to every channel and counts what it receives."""

    def __init__(self, port: int):
        super().__init__(daemon=True)
        from websockets.sync.client import connect
        from websockets.typing import Subprotocol
        deadline = time.monotonic() + 20.0
        while True:
            try:
                self.connection = connect(f'ws://127.0.0.1:{port}',
                                          subprotocols=[Subprotocol(SUBPROTOCOL)],
                                          open_timeout=5).__enter__()
                break
            except OSError:
                if time.monotonic() > deadline:
                    raise
                time.sleep(0.2)
        self.topics: dict[int, str] = {}
        self.subscribed: dict[int, str] = {}
        self.counts: dict[str, int] = {}
        self.counting = False
        self.lock = threading.Lock()
        self.stopped = threading.Event()

    def run(self) -> None:
        while not self.stopped.is_set():
            try:
                frame = self.connection.recv(timeout=0.5)
            except TimeoutError:
                continue
            except Exception:  # noqa: B902 - closed at the end
                return
            if isinstance(frame, str):
                message = json.loads(frame)
                if message.get('op') == 'advertise':
                    with self.lock:
                        for channel in message['channels']:
                            self.topics[channel['id']] = channel['topic']
            elif frame[0] == 0x01 and self.counting:
                topic = self.subscribed.get(int.from_bytes(frame[1:5], 'little'), '?')
                self.counts[topic] = self.counts.get(topic, 0) + 1

    def subscribe(self, wanted: set[str] | None) -> int:
        """Subscribe to the channels of ``wanted`` (None: all) advertised so far; say how many."""
        with self.lock:
            channels = [channel for channel, topic in self.topics.items()
                        if wanted is None or topic in wanted]
            self.subscribed = {index: self.topics[channel]
                               for index, channel in enumerate(channels)}
        self.connection.send(json.dumps({'op': 'subscribe', 'subscriptions': [
            {'id': index, 'channelId': channel} for index, channel in enumerate(channels)]}))
        return len(channels)

    def close(self) -> None:
        self.stopped.set()
        self.connection.close()
        self.join(timeout=5)


def layout_topics() -> set[str]:
    """Return the topics the package's Foxglove layout shows (what the app subscribes to)."""
    layout = json.loads((LAYOUT).read_text(encoding='utf-8'))
    wanted = {'/tf_static', '/tf'}      # the 3D panel's own
    for panel in layout['configById'].values():
        wanted.update(path['value'].split('.', 1)[0] for path in panel.get('paths', []))
        wanted.update(panel.get('topics', {}))
        if 'topicToRender' in panel:
            wanted.add(panel['topicToRender'])
    return wanted


def _free_port() -> int:
    with socket.socket() as probe:
        probe.bind(('127.0.0.1', 0))
        return probe.getsockname()[1]


def _measure(commands: dict[str, list[str]], seconds: float, port: int | None,
             wanted: set[str] | None = None):
    """Start the processes; return CPU [%] and the viewer's message rates per topic.

    With ``port``, a viewer subscribes to the channels of ``wanted`` (None: every one).
    """
    started = {name: subprocess.Popen(command, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
               for name, command in commands.items()}
    viewer = None
    try:
        handles = {name: psutil.Process(process.pid) for name, process in started.items()}
        if port is not None:
            viewer = Viewer(port)
            viewer.start()
        time.sleep(WARM_UP_S)
        if viewer is not None:
            viewer.subscribe(wanted)
            time.sleep(2.0)          # the server's subscriptions made, its readers matched
            viewer.counting = True
        before = {name: handle.cpu_times() for name, handle in handles.items()}
        start = time.monotonic()
        time.sleep(seconds)
        after = {name: handle.cpu_times() for name, handle in handles.items()}
        wall = time.monotonic() - start
        if viewer is not None:
            viewer.counting = False
    finally:
        if viewer is not None:
            viewer.close()
        stop_processes(list(started.values()))
    cpu = {name: 100.0 * ((after[name].user + after[name].system)
                          - (before[name].user + before[name].system)) / wall
           for name in commands}
    rates = {topic: count / wall for topic, count in (viewer.counts if viewer else {}).items()}
    return cpu, rates


def run(seconds: float, repeats: int) -> list[str]:
    """Measure the three runs ``repeats`` times; return the section (medians), as lines."""
    os.environ.setdefault('ROS_DOMAIN_ID', str(random.SystemRandom().randint(1, 101)))
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    folder = Path(tempfile.mkdtemp(prefix='bench_foxglove-'))
    profiles = folder / 'participant.xml'
    profiles.write_text(fast_dds_profiles([], preallocate=False))
    os.environ['FASTRTPS_DEFAULT_PROFILES_FILE'] = str(profiles)
    reference_before = reference_workload()
    twin = {'crank_driver': _command('shaker_twin.nodes.crank_driver'),
            'kinematics': _command('shaker_twin.nodes.kinematics'),
            'monitor': _command('shaker_twin.nodes.monitor')}
    port = _free_port()
    viewer_arguments = ['--ros-args', '-p', f'port:={port}', '-p', f'max_rate_hz:={MAX_RATE_HZ!r}']
    own = {**twin, 'foxglove_server': _command('shaker_twin.nodes.foxglove_server',
                                               *viewer_arguments)}
    slow = {**own, 'foxglove_server': [*own['foxglove_server'][:-1],
                                       f'max_rate_hz:={SLOW_RATE_HZ!r}']}
    hosted = {**twin, 'kinematics': _command('shaker_twin.nodes.composed', 'kinematics',
                                             'foxglove_server', *viewer_arguments)}
    cases = {'twin alone': (twin, None, None)}
    for where, commands in ((HOSTED, hosted), (OWN, own)):
        cases[f'{where}, {NO_VIEWER}'] = (commands, None, None)
        cases[f'{where}, {LAYOUT_VIEWER}'] = (commands, port, layout_topics())
        cases[f'{where}, {EVERY_VIEWER}'] = (commands, port, None)
    cases[SLOW_CASE] = (slow, port, None)
    measured: dict[str, list] = {name: [] for name in cases}
    try:
        # interleaved, so that a slow spell of the machine falls on every case alike
        for _ in range(repeats):
            for name, (commands, viewer_port, wanted) in cases.items():
                measured[name].append(_measure(commands, seconds, viewer_port, wanted))
    finally:
        shutil.rmtree(folder, ignore_errors=True)
    runs = {name: ({role: statistics.median(cpu[role] for cpu, _ in results)
                    for role in results[0][0]},
                   {topic: statistics.median(rates.get(topic, 0.0) for _, rates in results)
                    for topic in results[-1][1]})
            for name, results in measured.items()}
    reference = min(reference_before, reference_workload())
    roles = [*twin, 'foxglove_server']
    lines = ['| run | ' + ' | '.join(f'{role} [%]' for role in roles) + ' | total [%] | '
             'added [% of a core] |', '| --- |' + ' ---: |' * (len(roles) + 2)]
    alone = sum(runs['twin alone'][0].values())
    added = {}
    for name, (cpu, _) in runs.items():
        added[name] = sum(cpu.values()) - alone
        lines.append(f'| {name} | ' + ' | '.join(f'{cpu[role]:.1f}' if role in cpu else '-'
                                                 for role in roles)
                     + f' | {sum(cpu.values()):.1f} | {added[name]:+.1f} |')
    fast = '/' + topics.tray('upper', 'accel')
    lines.append('')
    for where in (HOSTED, OWN):
        for viewer in (LAYOUT_VIEWER, EVERY_VIEWER):
            name = f'{where}, {viewer}'
            rates = runs[name][1]
            lines.append(f'{name}: {sum(rates.values()):.0f} messages a second on {len(rates)} '
                         f'channels ({fast}: {rates.get(fast, 0.0):.0f}); it adds '
                         f'{added[name]:.1f} % of a core to the twin alone ({alone:.1f} %), '
                         f'{added[name] / alone:.2f}x the twin.')
    lines += ['', f'The 1 kHz streams are thinned to {MAX_RATE_HZ:g} Hz (`max_rate_hz`: the '
              'newest sample at each tick, read best effort), every other topic goes whole. '
              'In the kinematics process the server reads eleven of the twelve 1 kHz streams '
              'as Fast DDS delivers within a process, with no transport; in a process of its '
              'own every 1 kHz sample is delivered to one more reader through shared memory, '
              'which a lower rate cannot take away: at `max_rate_hz` '
              f'{SLOW_RATE_HZ:g} that server itself still took '
              f'{runs[SLOW_CASE][0]["foxglove_server"]:.1f} % on every channel, against '
              f'{runs[f"{OWN}, {EVERY_VIEWER}"][0]["foxglove_server"]:.1f} % at '
              f'{MAX_RATE_HZ:g}. Reference workload (benchmarks.report.reference_workload) '
              f'{reference * 1e3:.1f} ms in this run.']
    verdicts = ['met' if added[f'{where}, {viewer}'] <= GOAL_PERCENT else 'NOT met'
                for where in (HOSTED, OWN) for viewer in (LAYOUT_VIEWER, EVERY_VIEWER)]
    lines.append(f"Goal: at most {GOAL_PERCENT:g} % of one core added at 1 kHz. Bringup's "
                 f'server (in kinematics): with the layout {verdicts[0]}, with every channel '
                 f'{verdicts[1]}; foxglove_server alone: with the layout {verdicts[2]}, with '
                 f'every channel {verdicts[3]}; in this run.')
    return lines


def main() -> None:
    """Run the benchmark."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--seconds', type=float, default=15.0)
    parser.add_argument('--repeats', type=int, default=3)
    args = parser.parse_args()
    publish(SECTION, 'What the Foxglove server adds to the twin at 1 kHz (crank_driver, '
            'kinematics, monitor in their own processes): the twin alone; the server in the '
            'kinematics process (as bringup --foxglove runs it; its CPU is in the kinematics '
            'column) and as a process of its own, each with no viewer, with a WebSocket viewer '
            "subscribed to what the package's layout shows (the trays' accelerations, "
            '/diagnostics, the markers, /tf_static), and with one subscribed to every '
            'channel; each '
            f'for {args.seconds:g} s after a {WARM_UP_S:g} s warm-up, {args.repeats} times '
            'interleaved; the median CPU of each process, read from outside, in % of one core '
            '(the viewer itself not counted).',
            run(args.seconds, args.repeats),
            'python -m benchmarks.bench_foxglove --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
