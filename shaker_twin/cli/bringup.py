# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``bringup``: start crank_driver, kinematics and monitor from one command, without launch.

Each node runs in its own process (its output relayed with a ``[name]`` prefix), or all three in
this one on ``--single-process``, each on its own executor thread. (rclpy's MultiThreadedExecutor
serves all nodes from one wait set rebuilt for every event; measured here at the default 1 kHz it
used 107 % CPU and delivered half the crank samples, where one SingleThreadedExecutor per node,
each on its thread, used 54 % and delivered all.) A live table shows, once a second, each tray's
peak g (horizontal, vertical), throw number and diagnostic level, as the monitor reports them on
``/diagnostics``. With ``--record DIR`` a recorder of all their topics (``record``, in its own
process) runs beside them, and the bag is complete or loud: the crank is held until the
recorder hears every topic (:class:`CrankRelease`; ``--duration`` counts from then), so the bag
begins with the first crank sample; at the end the processes stop in the data's order, the
crank driver first and the recorder last, each finishing what it was given (its queued inputs
processed, its outputs acknowledged by the recorder: ``shaker_twin.nodes.spin.finish_node``).
What the bag still lacks, the recorder counts; bringup's report names it and the exit code is 1.
Each process gets a Fast DDS profiles file that allocates its stream histories at their
depth up front (:class:`FastDdsProfiles`), so memory stays flat however far a reader falls
behind (``--no-preallocate`` leaves the growth on demand to Fast DDS), and
announces itself often enough at start that the processes find each other at once. Ctrl-C,
SIGTERM or the end of ``--duration`` stops everything: SIGINT to
each node, then SIGTERM and SIGKILL for any that do not stop in time. The nodes are started in
their own sessions and die with this process, so none is left behind. Exit code 0 after a clean
run, 1 when a node died (or did not stop cleanly), 2 for unusable input.
"""

import argparse
import os
from pathlib import Path
import shutil
import sys
import tempfile
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions

from shaker_twin import topics
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (CommandParser, duration, existing_file, new_path,
                                     split_ros_args)
from shaker_twin.cli.record import READY_LINE
from shaker_twin.cli.terminal import LiveBlock
from shaker_twin.cli.tray_table import report, TrayTable
from shaker_twin.nodes.qos import STATUS
from shaker_twin.nodes.spin import new_executor, node_fqn
from shaker_twin.parameters.files import default_params_file
from shaker_twin.parameters.machine import sweep_model
from shaker_twin.process import (EXIT_CHECK_FAILED, EXIT_OK, EXIT_USAGE,
                                 RECORD_PROBLEM_PREFIXES, StopRequest, user_error_line)
from shaker_twin.startup.processes import (Child, CrankRelease, FastDdsProfiles, NODES,
                                           NodeThread, PROFILES_VARIABLE, Respawner,
                                           stop_in_order, write_hold_file)

PROG = 'bringup'
TABLE_PERIOD_S = 1.0


def _parser() -> argparse.ArgumentParser:
    parser = CommandParser(
        prog=PROG, description='Start the twin (crank_driver, kinematics, monitor) and show '
        "each tray's g-levels live; stop with Ctrl-C, SIGTERM or --duration.")
    parser.add_argument('--params-file', metavar='FILE', type=existing_file,
                        help="ros__parameters YAML applied over the package's "
                        'config/shaker_twin.yaml')
    parser.add_argument('--duration', type=duration(), metavar='SECONDS',
                        help='stop after this many seconds (default: run until stopped)')
    parser.add_argument('--record', metavar='DIR', type=new_path,
                        help="also record the twin's topics to the new bag DIR (see record)")
    parser.add_argument('--single-process', action='store_true',
                        help='run the three nodes in this process, each on its own executor '
                        'thread')
    parser.add_argument('--respawn', action='store_true',
                        help='restart a node that dies, and carry on (not with '
                        '--single-process); the report lists every restart')
    parser.add_argument('--no-preallocate', action='store_true',
                        help='let Fast DDS grow the stream histories on demand (less memory '
                        'at first; resident memory then steps up when a reader falls behind)')
    return parser


def _main(argv: Sequence[str] | None) -> int:
    own, user_ros_args = split_ros_args(argv)
    args = _parser().parse_args(own)
    if args.respawn and args.single_process:
        _parser().error('--respawn restarts node processes: it does not go with '
                        '--single-process')
    # check the parameters here, so a bad file is one clear message before anything starts
    namespace = node_fqn(user_ros_args, 'kinematics').rpartition('/')[0]
    machine = sweep_model(args.params_file, namespace=namespace)
    params_files = [str(default_params_file())] + ([args.params_file] if args.params_file
                                                   else [])
    # the user's --ros-args after the package's files: a namespace, remaps, log levels and
    # parameters reach every child (rcl lets a file's value win over a -p of the same key)
    ros_args = ['--ros-args'] + [item for path in params_files
                                 for item in ('--params-file', path)] + user_ros_args[1:]

    stop_requested = StopRequest()

    screen = LiveBlock()
    table = TrayTable()
    own_profiles = PROFILES_VARIABLE in os.environ
    profiles = FastDdsProfiles(not own_profiles, preallocate=not args.no_preallocate)
    if own_profiles:
        screen.log(f'{PROG}: {PROFILES_VARIABLE} is set; discovery and the stream histories '
                   'are left to it')
    node_threads, children, problems = [], [], []
    own_environment: dict[str, str] = {}
    folder = Path(tempfile.mkdtemp(prefix='shaker_twin-bringup-'))
    recorder: Child | None = None
    release: CrankRelease | None = None
    try:
        # read when rclpy starts: this process's participant (the table's) announces itself as
        # the children's do
        own_environment = profiles.environment(list(NODES) if args.single_process else [])
        os.environ.update(own_environment)
        hold = ['--params-file', str(write_hold_file(folder))] if args.record else []
        rclpy.init(args=[PROG, *(ros_args + hold if args.single_process else user_ros_args)],
                   signal_handler_options=SignalHandlerOptions.NO)
        viewer = Node('bringup')
        # the monitor's statuses as they are named in the namespace the twin runs in
        table = TrayTable(topics.status_prefix(f'{viewer.get_namespace().rstrip("/")}/monitor'))
        viewer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, table.update, STATUS)
        if args.record:
            release = CrankRelease(viewer, screen.log, Path(hold[1]))
        if args.single_process:
            from shaker_twin.nodes.crank_driver import CrankDriver
            from shaker_twin.nodes.kinematics import KinematicsNode
            from shaker_twin.nodes.monitor import MonitorNode
            from shaker_twin.nodes.spin import STARTUP_ERRORS
            try:
                nodes = [CrankDriver(), KinematicsNode(), MonitorNode()]
            except STARTUP_ERRORS as error:
                print(user_error_line(PROG, error), file=sys.stderr)
                return EXIT_USAGE
            node_threads = [NodeThread(node) for node in nodes]
        else:
            held = ['--params-file', str(release.hold_file)] if release else []
            children = [Child(name, ros_args + (held if name == 'crank_driver' else []),
                              screen.log, profiles) for name in NODES]
            # a respawned driver is not held: the recording runs already
            respawner = Respawner(children, ros_args, screen.log, profiles)
        if args.record:
            recorder = Child('record', ['-o', args.record, *user_ros_args], screen.log, profiles,
                             module='shaker_twin.cli.record', ready_line=READY_LINE,
                             problem_prefixes=RECORD_PROBLEM_PREFIXES)
            children.append(recorder)
        executor = new_executor()
        executor.add_node(viewer)
        started = time.monotonic()
        next_table = started + TABLE_PERIOD_S
        while not stop_requested.is_set():
            executor.spin_once(timeout_sec=0.05)
            now = time.monotonic()
            dead = [child for child in children if child.process.poll() is not None]
            if args.respawn:
                dead = [child for child in dead if not respawner.restart(child)]
            if dead:
                for child in dead:
                    problems.append(f'{child.name} {child.describe_exit()}')
                screen.log(f'{PROG}: {"; ".join(problems)}; stopping the others')
                break
            # with a recorder, the run (and --duration) begins when the crank is released
            # the recorder hears every topic, and kinematics, on its side, the crank and the
            # recorder: matching is per side, and under load one side can lag by seconds
            running = release is None or release.poll(
                recorder is not None and recorder.ready.is_set()
                and table.kinematics_connected(),
                now - started,
                node_threads[0].node if node_threads else None)
            if release and release.released_at is not None and running and \
                    started < release.released_at:
                started = release.released_at
                screen.log(f'{PROG}: the recorder hears every topic; crank started')
            if running and args.duration is not None and now - started >= args.duration:
                break
            if now >= next_table or table.news:
                screen.show(table.lines(now - started))
                table.news = False
                if now >= next_table:
                    next_table += TABLE_PERIOD_S
        elapsed = time.monotonic() - started
        if stop_requested.signal_name:
            screen.log(f'{PROG}: {stop_requested.signal_name} received, stopping')
    finally:
        stop_requested.set()
        # the data's order: source first, recorder last, each finishing what it was given
        for thread in node_threads:
            thread.stop()
        stop_in_order(children, NODES if args.record else ())
        for child in children:
            if not any(p.startswith(child.name + ' ') for p in problems) and \
                    not child.stopped_cleanly() and not (child is recorder and child.problems):
                problems.append(f'{child.name} {child.describe_exit()} while stopping')
        if recorder is not None and recorder.problems:
            problems.append('the bag is incomplete: ' + '; '.join(
                line.removeprefix('record: ') for line in recorder.problems))
        for thread in node_threads:
            thread.node.destroy_node()
        rclpy.try_shutdown()
        if own_environment:
            os.environ.pop(PROFILES_VARIABLE, None)
        profiles.close()
        shutil.rmtree(folder, ignore_errors=True)
        screen.close()
    for line in report(table, machine, elapsed, problems):
        print(line)
    if args.respawn:
        for line in respawner.summary():
            print(line)
    return EXIT_CHECK_FAILED if problems else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bringup``; see ``bringup --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
