# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``bringup``: start crank_driver, kinematics and monitor from one command, without launch.

A thin script on the startup API (:class:`shaker_twin.startup.Twin`, which starts, supervises and
stops the processes): what is bringup's own is the command line, the live table and the final
report. Each node runs in its own process (its output relayed with a ``[name]`` prefix), or all
three in this one on ``--single-process``, each on its own executor thread. (rclpy's
MultiThreadedExecutor serves all nodes from one wait set rebuilt for every event; measured here at
the default 1 kHz it used 107 % CPU and delivered half the crank samples, where one
SingleThreadedExecutor per node, each on its thread, used 54 % and delivered all.) A live table
shows, once a second, each tray's peak g (horizontal, vertical), throw number and diagnostic level,
as the monitor reports them on ``/diagnostics``. With ``--record DIR`` a recorder of all their
topics (``record``, in its own process) runs beside them, and the bag is complete or loud: the
crank is held until the recorder hears every topic (``Twin(hold_crank=True)``; ``--duration``
counts from then), so the bag begins with the first crank sample; at the end the processes stop in
the data's order, the crank driver first and the recorder last, each finishing what it was given
(its queued inputs processed, its outputs acknowledged by the recorder:
``shaker_twin.nodes.spin.finish_node``). What the bag still lacks, the recorder counts; bringup's
report names it and the exit code is 1. Each process gets a Fast DDS profiles file that allocates
its stream histories at their depth up front (``startup.processes.FastDdsProfiles``), so memory
stays flat however far a reader falls behind (``--no-preallocate`` leaves the growth on demand to
Fast DDS), and announces itself often enough at start that the processes find each other at once.
With ``--foxglove [PORT]`` the ``foxglove_server`` node runs too, in the kinematics process
(``nodes.composed``: the 1 kHz tray streams reach it there with no transport), so the Foxglove
app shows the twin live with no ROS on the viewer's side (loopback only unless
``--foxglove-host``; a port that cannot be listened on is refused before anything starts).
Ctrl-C, SIGTERM or the end of ``--duration`` stops everything: SIGINT to each node, then SIGTERM
and SIGKILL for any that do not stop in time. The nodes are started in their own sessions and die
with this process, so none is left behind. Exit code 0 after a clean run, 1 when a node died (or
did not stop cleanly), 2 for unusable input.
"""

import argparse
import math
import sys
import threading
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray

from shaker_twin import topics
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import (CommandParser, duration, existing_file, new_path,
                                     split_ros_args)
from shaker_twin.cli.terminal import LiveBlock
from shaker_twin.cli.tray_table import report, TrayTable
from shaker_twin.model.mechanism.geometry import TRAYS
from shaker_twin.nodes.qos import PROFILES_VARIABLE
from shaker_twin.nodes.spin import node_fqn, STARTUP_ERRORS
from shaker_twin.parameters.files import check_parameters_file
from shaker_twin.parameters.machine import material_model, sweep_model
from shaker_twin.parameters.registry import ALL_PARAMETERS
from shaker_twin.process import (EXIT_CHECK_FAILED, EXIT_OK, EXIT_USAGE, StopRequest,
                                 user_error_line)
from shaker_twin.startup.processes import NODES
from shaker_twin.startup.twin import FOXGLOVE_HOST, Recording, StartupError, Twin

PROG = 'bringup'
TABLE_PERIOD_S = 1.0
#: The rig node's faults --fault sets.
FAULTS = ('amplitude_error', 'lag_ms')
#: The Foxglove app's port for a WebSocket connection, as it suggests it.
FOXGLOVE_PORT = 8765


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
    rig = parser.add_mutually_exclusive_group()
    rig.add_argument('--rig', action='store_true',
                     help="beside a real rig: kinematics and monitor on the rig's encoder and "
                     'accelerometers (no crank_driver; remap its topics with --ros-args)')
    rig.add_argument('--rig-sim', action='store_true',
                     help='beside the simulated rig node (rig), whose faults --fault schedules')
    parser.add_argument('--material', nargs='?', const='', metavar='FILE', type=_material_file,
                        help='also run the material node: what the trays deliver (live table '
                        'and report); FILE: a parameters file for it (material, decks, feed), '
                        'over --params-file')
    parser.add_argument('--foxglove', nargs='?', const=FOXGLOVE_PORT, type=_port,
                        metavar='PORT',
                        help='also serve the twin to the Foxglove app (foxglove_server, in '
                        'the kinematics process) on '
                        f'ws://127.0.0.1:PORT (default {FOXGLOVE_PORT}; 0: a free port); the '
                        'layout is share/shaker_twin/config/shaker_twin.foxglove.json')
    parser.add_argument('--foxglove-host', metavar='HOST',
                        help='with --foxglove: the address to listen on instead of loopback '
                        '(0.0.0.0: every network; anyone who reaches it can watch)')
    parser.add_argument('--fault', action='append', default=[], type=_fault,
                        metavar='TRAY.KIND=VALUE@SECONDS',
                        help="with --rig-sim: at SECONDS into the run set the rig node's "
                        'fault.TRAY.KIND (amplitude_error, lag_ms) to VALUE; repeatable')
    return parser


def _fault(text: str) -> tuple[float, str, float]:
    """Parse ``upper.amplitude_error=0.08@10`` into (seconds, parameter, value)."""
    try:
        name, rest = text.split('=', 1)
        value, seconds = rest.split('@', 1)
        tray, kind = name.split('.', 1)
        number, at = float(value), float(seconds)
    except ValueError:
        raise argparse.ArgumentTypeError(f'{text!r} is not TRAY.KIND=VALUE@SECONDS (say '
                                         'upper.amplitude_error=0.08@10)') from None
    if tray not in TRAYS or kind not in FAULTS:
        raise argparse.ArgumentTypeError(f'{text!r}: TRAY is one of {", ".join(TRAYS)} and KIND '
                                         f'one of {", ".join(FAULTS)}')
    if not (math.isfinite(number) and math.isfinite(at) and at >= 0.0):
        raise argparse.ArgumentTypeError(f'{text!r}: VALUE and SECONDS must be finite, SECONDS '
                                         'not negative')
    problem = ALL_PARAMETERS[f'fault.{tray}.{kind}'].check(number)
    if problem:
        raise argparse.ArgumentTypeError(problem)
    return at, f'fault.{tray}.{kind}', number


def _port(text: str) -> int:
    """Argparse type: a TCP port, 0 to 65535."""
    try:
        port = int(text)
    except ValueError:
        port = -1
    if not 0 <= port <= 65535:
        raise argparse.ArgumentTypeError(f'{text!r} is no TCP port (0 to 65535)')
    return port


def _material_file(text: str) -> str:
    """Argparse type: '' (no file) or an existing parameters file."""
    return text if text == '' else existing_file(text)


def _main(argv: Sequence[str] | None) -> int:
    own, user_ros_args = split_ros_args(argv)
    args = _parser().parse_args(own)
    if args.respawn and args.single_process:
        _parser().error('--respawn restarts node processes: it does not go with '
                        '--single-process')
    if args.fault and not args.rig_sim:
        _parser().error("--fault sets the simulated rig's faults: it needs --rig-sim")
    if args.foxglove_host is not None and args.foxglove is None:
        _parser().error('--foxglove-host is where the Foxglove server listens: it needs '
                        '--foxglove')
    nodes: tuple[str, ...] = ('kinematics', 'monitor') if args.rig else \
        ('rig', 'kinematics', 'monitor') if args.rig_sim else NODES
    rig = args.rig or args.rig_sim
    faults = sorted(args.fault)
    # check the parameters here, so a bad file is one clear message before anything starts
    namespace = node_fqn(user_ros_args, 'kinematics').rpartition('/')[0]
    machine = sweep_model(args.params_file, namespace=namespace)
    material_parameters = {}
    if args.material is not None:
        nodes = (*nodes, 'material')
        if args.material:
            material_parameters = {'material': check_parameters_file(args.material, 'material')}
        # the material's model, checked here: a bad material is one clear line before any start
        material_model(args.params_file, namespace=namespace,
                       overrides=material_parameters.get('material'))
    stop_requested = StopRequest()
    screen = LiveBlock()
    table = TrayTable(topics.status_prefix(f'{namespace}/monitor'))
    table_lock = threading.Lock()
    # the run's statuses, not those of the stop (a monitor outliving its inputs goes STALE)
    running_twin = threading.Event()
    running_twin.set()

    def on_diagnostics(message: DiagnosticArray) -> None:
        with table_lock:
            if running_twin.is_set():
                table.update(message)

    deaths: list[str] = []
    problems: list[str] = []
    # the user's --ros-args after the package's files: a namespace, remaps, log levels and
    # parameters reach every child (rcl lets a file's value win over a -p of the same key)
    # the crank is held for a recording where it is the twin's own or the simulated rig's (a
    # real rig's is not ours)
    twin = Twin(nodes, namespace=namespace or '/', params_file=args.params_file,
                parameters=material_parameters,
                ros_args=user_ros_args[1:], single_process=args.single_process,
                respawn=args.respawn, preallocate=not args.no_preallocate,
                hold_crank=bool(args.record) and not args.rig, log=screen.log,
                on_diagnostics=on_diagnostics, foxglove=args.foxglove,
                foxglove_host=args.foxglove_host or FOXGLOVE_HOST,
                on_exit=lambda name, how: deaths.append(f'{name} {how}'))
    if twin.own_profiles:
        screen.log(f'{PROG}: {PROFILES_VARIABLE} is set; discovery and the stream histories '
                   'are left to it')
    recording: Recording | None = None
    elapsed = 0.0
    try:
        try:
            twin.start()
        except STARTUP_ERRORS as error:
            print(user_error_line(PROG, error), file=sys.stderr)
            return EXIT_USAGE
        if args.record:
            recorded = [*topics.TWIN, *(topics.rig_imu(tray) for tray in TRAYS)] if rig else ()
            recording = twin.record(args.record, recorded, wait=False)
        started = time.monotonic()
        next_table = started + TABLE_PERIOD_S
        while not stop_requested.is_set():
            time.sleep(0.05)
            twin.check()
            now = time.monotonic()
            if deaths:
                problems.extend(deaths)
                screen.log(f'{PROG}: {"; ".join(problems)}; stopping the others')
                break
            # with a recorder, the run (and --duration) begins when the crank is released:
            # the recorder hears every topic, and kinematics, on its side, the crank and the
            # recorder: matching is per side, and under load one side can lag by seconds
            with table_lock:
                connected = table.kinematics_connected()
            running = recording is None or args.rig or twin.release_crank(
                recording.child.ready.is_set() and connected, now - started)
            released_at = twin.crank_released_at
            if released_at is not None and running and started < released_at:
                started = released_at
                screen.log(f'{PROG}: the recorder hears every topic; crank started')
            if running and args.duration is not None and now - started >= args.duration:
                break
            while running and faults and now - started >= faults[0][0]:
                at, name, value = faults.pop(0)
                try:
                    twin.set_parameters('rig', {name: value})
                except (TimeoutError, StartupError) as error:
                    # the rig did not answer, or refused: said, and the run is a failure
                    problems.append(f'--fault {name}={value:g}@{at:g} not set: {error}')
                    screen.log(f'{PROG}: {problems[-1]}')
                    continue
                screen.log(f'{PROG}: {now - started:.1f} s: {name} set to {value:g}')
            with table_lock:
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
        running_twin.clear()
        # the data's order: source first, recorder last, each finishing what it was given
        twin.stop()
        problems.extend(twin.stop_problems)
        if recording is not None and recording.child.problems:
            problems.append('the bag is incomplete: ' + '; '.join(
                line.removeprefix('record: ') for line in recording.child.problems))
        screen.close()
    for line in report(table, machine, elapsed, problems):
        print(line)
    if twin.respawner is not None:
        for line in twin.respawner.summary():
            print(line)
    return EXIT_CHECK_FAILED if problems else EXIT_OK


def main(argv: Sequence[str] | None = None) -> int:
    """Run ``bringup``; see ``bringup --help``."""
    return run_command(PROG, _main, argv)


if __name__ == '__main__':
    sys.exit(main())
