# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: how soon a process started on its own finds the twin, and replay's delivery.

Three cases, each tried again and again in a ROS domain of its own (localhost discovery):

- a plain rclpy subscriber (Fast DDS's defaults, no profiles file: a user's script) started
  beside a running ``crank_driver``: time from its node's creation to its first crank sample;
- ``crank_driver`` started beside such a subscriber, already waiting: time from the exec of
  the node's process to the subscriber's first sample;
- ``replay`` of rosbag2's own talker bags (mcap and sqlite3, ten ``/topic`` messages each;
  ``--talker-bags`` names the folder holding ``mcap/talker`` and ``sqlite3/talker``, taken
  from ros2/rosbag2's ``rosbag2_py/test/resources``) with its default options, to a subscriber
  waiting on ``/topic``: messages received.

Run from the repository's top:

    python -m benchmarks.bench_discovery --talker-bags DIR [--tries 20] [--update BENCHMARKS.md]
"""

import os
from pathlib import Path
import queue
import shutil
import subprocess
import sys
import tempfile
import threading
import time

import numpy as np

from benchmarks.report import benchmark_parser, publish, reference_workload, stop_processes

SECTION = 'discovery'
SUBSCRIBER_GOAL_S, NODE_GOAL_S = 0.5, 1.5
#: A user's plain subscriber: prints ``ready`` once its node exists, then the seconds from
#: then to each message (reliable, depth 10: rclpy's default profile).
_SUBSCRIBER = '''
import sys, time
import rclpy
from rclpy.node import Node
topic, kind = sys.argv[1], sys.argv[2]
module, name = kind.rsplit('.', 1)
message = getattr(__import__(module, fromlist=[name]), name)
rclpy.init()
node = Node('user_script')
created = time.monotonic()
print('ready', time.time(), flush=True)
node.create_subscription(message, topic, lambda m: print(
    'message', time.monotonic() - created, time.time(), flush=True), 10)
try:
    rclpy.spin(node)
except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
    pass
'''


def _environment(domain: int) -> dict[str, str]:
    environment = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                       ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST', PYTHONUNBUFFERED='1')
    environment.pop('FASTRTPS_DEFAULT_PROFILES_FILE', None)
    return environment


def _subscriber(topic: str, kind: str, environment) -> tuple[subprocess.Popen, '_Output']:
    process = subprocess.Popen([sys.executable, '-c', _SUBSCRIBER, topic, kind],
                               stdout=subprocess.PIPE, stderr=subprocess.DEVNULL, text=True,
                               env=environment)
    return process, _Output(process)


class _Output:
    """A process's output lines as they arrive, read on a thread (never blocks the caller)."""

    def __init__(self, process: subprocess.Popen):
        self.lines: queue.Queue[list[str]] = queue.Queue()
        threading.Thread(target=self._read, args=(process,), daemon=True).start()

    def _read(self, process: subprocess.Popen) -> None:
        assert process.stdout is not None
        for line in process.stdout:
            self.lines.put(line.split())

    def next(self, word: str, count: int, timeout: float) -> list[list[str]]:
        """Return the next ``count`` lines starting with ``word`` (fewer on timeout)."""
        found: list[list[str]] = []
        deadline = time.monotonic() + timeout
        while len(found) < count:
            try:
                fields = self.lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            if fields and fields[0] == word:
                found.append(fields)
        return found


def _crank_driver(environment) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, '-m', 'shaker_twin.nodes.crank_driver'],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=environment)


def subscriber_beside_node(domain: int) -> float:
    """Return the seconds from a new subscriber's node to its first crank sample."""
    environment = _environment(domain)
    node = _crank_driver(environment)
    time.sleep(3.0)            # running: its start is not what is timed
    subscriber, output = _subscriber('/crank/joint_state', 'sensor_msgs.msg.JointState',
                                     environment)
    try:
        output.next('ready', 1, 20.0)
        first = output.next('message', 1, 10.0)
        return float(first[0][1]) if first else float('nan')
    finally:
        stop_processes([subscriber, node])


def node_beside_subscriber(domain: int) -> float:
    """Return the seconds from a node's exec to a waiting subscriber's first sample."""
    environment = _environment(domain)
    subscriber, output = _subscriber('/crank/joint_state', 'sensor_msgs.msg.JointState',
                                     environment)
    node = None
    try:
        output.next('ready', 1, 20.0)
        time.sleep(1.0)
        started = time.time()
        node = _crank_driver(environment)
        first = output.next('message', 1, 20.0)
        return float(first[0][2]) - started if first else float('nan')
    finally:
        stop_processes([subscriber, *([node] if node else [])])


def talker_delivery(domain: int, bag: Path) -> int:
    """Return how many of the talker bag's ten messages a waiting subscriber received."""
    environment = _environment(domain)
    subscriber, output = _subscriber('/topic', 'std_msgs.msg.String', environment)
    # a copy: sqlite3 writes its journal files beside the bag it opens
    with tempfile.TemporaryDirectory() as folder:
        copy = Path(folder) / bag.name
        shutil.copytree(bag, copy)
        try:
            output.next('ready', 1, 20.0)
            time.sleep(1.0)
            subprocess.run([sys.executable, '-m', 'shaker_twin.cli.replay', str(copy)],
                           stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                           env=environment, timeout=60, check=True)
            return len(output.next('message', 10, 2.0))
        finally:
            stop_processes([subscriber])


#: A process of the package that does nothing but exist (its participant announces itself).
_IDLE = '''
import sys, time
import rclpy
from shaker_twin.nodes.qos import use_twin_discovery
use_twin_discovery([])
rclpy.init()
node = rclpy.create_node('idle')
print('ready', flush=True)
rclpy.spin(node)
'''


def _udp_datagrams_sent() -> int:
    """Return the UDP datagrams this network namespace has sent (/proc/net/snmp)."""
    lines = [line.split() for line in Path('/proc/net/snmp').read_text().splitlines()
             if line.startswith('Udp:')]
    return int(lines[1][lines[0].index('OutDatagrams')])


def _cpu_seconds(pid: int) -> float:
    fields = Path(f'/proc/{pid}/stat').read_text().rsplit(')', 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')


def announcement_cost(domain: int, profiles: str | None, seconds: float = 20.0):
    """Return (datagrams a second, CPU share) of one idle participant, after its start."""
    environment = _environment(domain)
    if profiles is not None:
        environment['FASTRTPS_DEFAULT_PROFILES_FILE'] = profiles
    process = subprocess.Popen([sys.executable, '-c', _IDLE], stdout=subprocess.PIPE,
                               stderr=subprocess.DEVNULL, text=True, env=environment)
    output = _Output(process)
    try:
        output.next('ready', 1, 20.0)
        time.sleep(3.0)              # past the initial announcements
        datagrams, cpu = _udp_datagrams_sent(), _cpu_seconds(process.pid)
        time.sleep(seconds)
        return ((_udp_datagrams_sent() - datagrams) / seconds,
                (_cpu_seconds(process.pid) - cpu) / seconds)
    finally:
        stop_processes([process])


def _times(name: str, values: list[float], goal: float) -> str:
    values_array = np.array(values)
    met = int(np.sum(values_array <= goal))
    return (f'| {name} | {len(values)} | {np.nanmedian(values_array):.2f} | '
            f'{np.nanmax(values_array):.2f} | {met} of {len(values)} (goal: all within '
            f'{goal:g} s) |')


def run(tries: int, talker_bags: Path | None) -> list[str]:
    """Try each case ``tries`` times; return the table."""
    domain = 100 + os.getpid() % 100
    beside_node = [subscriber_beside_node(domain) for _ in range(tries)]
    beside_subscriber = [node_beside_subscriber(domain) for _ in range(tries)]
    lines = ['| case | tries | median [s] | worst [s] | within the goal |',
             '|---|---|---|---|---|',
             _times('a plain subscriber started beside crank_driver: first sample', beside_node,
                    SUBSCRIBER_GOAL_S),
             _times('crank_driver started beside a subscriber: from exec to its first sample',
                    beside_subscriber, NODE_GOAL_S)]
    with tempfile.TemporaryDirectory() as folder:
        defaults = Path(folder) / 'defaults.xml'
        defaults.write_text('<?xml version="1.0" encoding="UTF-8"?>\n<dds xmlns="http://www.'
                            'eprosima.com/XMLSchemas/fastRTPS_Profiles"><profiles/></dds>\n')
        twin_datagrams, twin_cpu = announcement_cost(domain, None)
        default_datagrams, default_cpu = announcement_cost(domain, str(defaults))
    reference = reference_workload()
    lines += ['', '| an idle participant, alone, after its start | UDP datagrams a second | '
              'CPU [% of a core] | CPU over the reference workload [1/s] |', '|---|---|---|---|',
              f"| the twin's discovery settings | {twin_datagrams:.1f} | {100 * twin_cpu:.2f} | "
              f'{twin_cpu / reference:.3f} |',
              f"| Fast DDS's defaults | {default_datagrams:.1f} | {100 * default_cpu:.2f} | "
              f'{default_cpu / reference:.3f} |',
              '', f'Reference workload: {reference * 1e3:.1f} ms.']
    if talker_bags is not None:
        lines += ['', '| rosbag2 talker bag | tries | messages received per try (of 10) | '
                  'every message |', '|---|---|---|---|']
        for storage in ('mcap', 'sqlite3'):
            counts = [talker_delivery(domain, talker_bags / storage / 'talker')
                      for _ in range(tries)]
            lines.append(f'| {storage} | {tries} | {" ".join(map(str, counts))} | '
                         f'{sum(c == 10 for c in counts)} of {tries} |')
    return lines


def main() -> None:
    """Run the benchmark; print (and with --update write) its section."""
    parser = benchmark_parser(__doc__)
    parser.add_argument('--tries', type=int, default=20)
    parser.add_argument('--talker-bags', type=Path, metavar='DIR')
    args = parser.parse_args()
    with tempfile.TemporaryDirectory():
        results = run(args.tries, args.talker_bags)
    publish(SECTION, __doc__.split('\n\n')[1].replace('\n', ' '), results,
            'python -m benchmarks.bench_discovery --talker-bags DIR --tries '
            f'{args.tries}', args.update)


if __name__ == '__main__':
    main()
