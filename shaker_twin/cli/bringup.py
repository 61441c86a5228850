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
import math
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Sequence

from diagnostic_msgs.msg import DiagnosticArray
import rclpy
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.signals import SignalHandlerOptions

from shaker_twin import topics
from shaker_twin.cli.common import run_command
from shaker_twin.cli.options import CommandParser, duration, existing_file, new_path
from shaker_twin.cli.record import READY_LINE
from shaker_twin.cli.terminal import LiveBlock
from shaker_twin.model.dynamics import drive_cycle, EXAMPLE_TRAY_MASSES
from shaker_twin.model.figures import cycle_figures
from shaker_twin.model.geometry import TRAYS
from shaker_twin.model.limits import LEVEL_NAMES
from shaker_twin.model.sweep import SweepModel
from shaker_twin.nodes.qos import fast_dds_profiles, STATUS
from shaker_twin.nodes.spin import finish_node, new_executor
from shaker_twin.parameters.files import default_params_file
from shaker_twin.parameters.machine import sweep_model
from shaker_twin.process import (EXIT_CHECK_FAILED, EXIT_OK, EXIT_USAGE, StopRequest,
                                 user_error_line)

PROG = 'bringup'
NODES = ('crank_driver', 'kinematics', 'monitor')
#: The monitor's node name, which its status names start with.
MONITOR = 'monitor'
#: How long the nodes get to stop after SIGINT, and then after SIGTERM [s].
STOP_GRACE_S, TERMINATE_GRACE_S = 5.0, 2.0
TABLE_PERIOD_S = 1.0
#: Longest bringup --record holds the crank waiting for the recorder to hear every topic [s].
RECORD_READY_TIMEOUT_S = 30.0
#: --respawn gives up on a node that dies this many times in a row, each time within this many
#: seconds of being started.
CRASH_LOOP, CRASH_LOOP_S = 3, 5.0
#: The exit code of a child stopped by Ctrl-C before it could take the signal itself: 128 + 2,
#: the shell's code for "interrupted".
EXIT_INTERRUPTED = 128 + signal.SIGINT
#: The variable that tells a child which process is its parent (see :data:`_CHILD_LAUNCHER`).
PARENT_VARIABLE = 'SHAKER_TWIN_PARENT_PID'
#: Runs a child's module as ``python -m`` would, after asking the kernel for SIGTERM when the
#: parent dies (PR_SET_PDEATHSIG); a parent that died before that is caught by comparing the
#: parent's pid. It is done here, in the child, and not with Popen's ``preexec_fn``: that
#: forks a process whose DDS threads are running, which is unsafe (Python warns of it), and
#: was measured to delay the discovery between bringup and its children by up to 4 s (the
#: live table then waited). A node takes SIGINT itself only once it spins; one stopped while
#: still importing (just respawned, say) would otherwise end in a KeyboardInterrupt traceback
#: and a death by SIGINT, where it simply stopped as asked.
_CHILD_LAUNCHER = ('import sys\n'
                   'try:\n'
                   '    import ctypes, os, runpy, signal\n'
                   '    try:\n'
                   '        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)\n'
                   '    except (OSError, AttributeError):\n'
                   '        pass\n'
                   f'    if str(os.getppid()) != os.environ.pop("{PARENT_VARIABLE}", ""):\n'
                   '        sys.exit(1)  # the parent is gone already\n'
                   '    module = sys.argv.pop(1)\n'
                   '    runpy.run_module(module, run_name="__main__", alter_sys=True)\n'
                   'except KeyboardInterrupt:\n'
                   f'    sys.exit({EXIT_INTERRUPTED})\n')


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


#: The environment variable Fast DDS 2 (Jazzy's) reads its XML profiles file from.
PROFILES_VARIABLE = 'FASTRTPS_DEFAULT_PROFILES_FILE'


class FastDdsProfiles:
    """Fast DDS profiles files for bringup's processes (``qos.fast_dds_profiles``).

    One file per role, in a folder of their own that :meth:`close` removes: the discovery
    settings that let processes started together find each other at once, and (unless
    ``--no-preallocate``) the stream histories allocated up front. Off (no files) when the user
    names a profiles file of their own in ``FASTRTPS_DEFAULT_PROFILES_FILE``: theirs is left to
    rule.
    """

    def __init__(self, enabled: bool, preallocate: bool = True):
        self.enabled = enabled
        self.preallocate = preallocate
        self.folder: Path | None = None

    def environment(self, roles: list[str]) -> dict[str, str]:
        """Return the environment variables that give a process of ``roles`` its profiles."""
        if not self.enabled:
            return {}
        if self.folder is None:
            self.folder = Path(tempfile.mkdtemp(prefix='shaker_twin-fastdds-'))
        path = self.folder / f'{"+".join(roles) or "bringup"}.xml'
        if not path.exists():
            path.write_text(fast_dds_profiles(roles, self.preallocate))
        return {PROFILES_VARIABLE: str(path)}

    def close(self) -> None:
        """Remove the files."""
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


def _shown(value: float, width: int, decimals: int) -> str:
    """Return ``value`` in ``width`` columns, or a dash where it is unknown (never ``nan``)."""
    return f'{value:{width}.{decimals}f}' if math.isfinite(value) else f'{"-":>{width}s}'


class TrayTable:
    """The monitor's latest status per tray and of the drive, for the live table and report."""

    def __init__(self):
        self.statuses: dict[str, dict] = {}
        #: Set when a tray or the drive is heard of for the first time or changes its level (the
        #: table is redrawn at once then, not at its next second); the caller clears it.
        self.news = False

    def update(self, message: DiagnosticArray) -> None:
        """Take the monitor's tray statuses out of a DiagnosticArray."""
        for status in message.status:
            for tray in (*TRAYS, 'drive'):
                if status.name == (topics.tray_status(MONITOR, tray) if tray != 'drive' else
                                   topics.drive_status(MONITOR)):
                    values = {item.key: item.value for item in status.values}
                    level = ord(status.level) if isinstance(status.level, bytes) \
                        else int(status.level)
                    self.news |= self.statuses.get(tray, {}).get('level') != level
                    self.statuses[tray] = {'level': level, 'message': status.message,
                                           'values': values}

    def value(self, tray: str, key: str) -> float:
        """Return a reported value as a float (NaN when absent)."""
        try:
            return float(self.statuses[tray]['values'][key])
        except (KeyError, ValueError):
            return math.nan

    def crank_frequency(self) -> float:
        """Return the crank frequency the monitor last reported [Hz] (NaN when unknown)."""
        frequencies = [self.value(tray, 'crank_frequency_hz') for tray in self.statuses]
        return next((f for f in frequencies if math.isfinite(f)), math.nan)

    def lines(self, elapsed: float) -> list[str]:
        """Return the live table."""
        lines = [f'shaker_twin  t = {elapsed:5.1f} s  crank '
                 f'{_shown(self.crank_frequency(), 6, 2)} Hz',
                 f'{"tray":14s}{"peak x [g]":>11s}{"peak z [g]":>11s}{"throw":>8s}  level']
        for tray in TRAYS:
            if tray not in self.statuses:
                lines.append(f'{tray:14s}{"-":>11s}{"-":>11s}{"-":>8s}  waiting')
                continue
            status = self.statuses[tray]
            level = LEVEL_NAMES.get(status['level'], str(status['level']))
            note = '' if status['level'] == 0 else f' ({status["message"]})'
            lines.append(f'{tray:14s}{_shown(self.value(tray, "peak_horizontal_g"), 11, 3)}'
                         f'{_shown(self.value(tray, "peak_vertical_g"), 11, 3)}'
                         f'{_shown(self.value(tray, "throw_number"), 8, 3)}  {level}{note}')
        if 'drive' in self.statuses:
            status = self.statuses['drive']
            lines.append(f'{"drive":14s}peak torque '
                         f'{_shown(self.value("drive", "peak_crank_torque_nm"), 0, 3)} N m, power '
                         f'{_shown(self.value("drive", "peak_drive_power_w"), 0, 1)} W  '
                         f'{LEVEL_NAMES.get(status["level"], str(status["level"]))}')
        return lines


class Child:
    """One process (a node, or the recorder), its output relayed line by line with a prefix."""

    def __init__(self, name: str, arguments: list[str], screen: LiveBlock,
                 profiles: FastDdsProfiles, module: str | None = None,
                 ready_line: str | None = None, problem_prefixes: tuple[str, ...] = ()):
        self.name = name
        #: Set once the child prints ``ready_line``.
        self.ready = threading.Event()
        self._ready_line = ready_line
        self._problem_prefixes = problem_prefixes
        #: The lines it printed that start with one of ``problem_prefixes``.
        self.problems: list[str] = []
        env = dict(os.environ, PYTHONUNBUFFERED='1', **profiles.environment([name]),
                   **{PARENT_VARIABLE: str(os.getpid())})
        self.process = subprocess.Popen(
            [sys.executable, '-c', _CHILD_LAUNCHER, module or f'shaker_twin.nodes.{name}',
             *arguments],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            text=True, bufsize=1, env=env, start_new_session=True)
        self.stopping = False
        self._relay = threading.Thread(target=self._relay_output, args=(screen,), daemon=True)
        self._relay.start()

    def _relay_output(self, screen: LiveBlock) -> None:
        for line in self.process.stdout:
            line = line.rstrip()
            screen.log(f'[{self.name}] {line}')
            if self._ready_line and self._ready_line in line:
                self.ready.set()
            if self._problem_prefixes and line.startswith(self._problem_prefixes):
                self.problems.append(line)

    def describe_exit(self) -> str:
        """Return how the process ended, in words."""
        code = self.process.returncode
        if code is None:
            return 'is still running'
        if code < 0:
            return f'was killed by {signal.Signals(-code).name}'
        return f'exited with code {code}'

    def stopped_cleanly(self) -> bool:
        """Tell whether the process ended well: code 0, or stopped by the SIGINT it was sent.

        A node takes SIGINT itself, and exits 0, once it spins. Before that (a node just
        respawned, still starting) the same SIGINT ends it, with code 130 from the launcher or,
        earlier still in the interpreter's start, as a death by SIGINT: either way stopped as
        asked, not a fault.
        """
        code = self.process.returncode
        return code == 0 or (self.stopping and code in (EXIT_INTERRUPTED, -signal.SIGINT))

    def signal(self, number: int) -> None:
        """Send ``number`` to the process if it still runs."""
        if self.process.poll() is None:
            try:
                self.process.send_signal(number)
            except ProcessLookupError:
                pass

    def finish(self) -> None:
        """Wait for the relay to print the last of the output."""
        self._relay.join(timeout=2.0)


class Respawner:
    """Restarts the nodes that die, in place in ``children``, unless one keeps dying.

    A node that dies again within :data:`CRASH_LOOP_S` of being started, :data:`CRASH_LOOP`
    times in a row, is given up on (it cannot start: restarting it would only hide that).
    """

    def __init__(self, children: list[Child], arguments: list[str], screen: LiveBlock,
                 profiles: FastDdsProfiles):
        self.children, self.arguments, self.screen = children, arguments, screen
        self.profiles = profiles
        self.restarts: dict[str, list[str]] = {}
        self._started = {child.name: time.monotonic() for child in children}
        self._quick_deaths: dict[str, int] = {}

    def restart(self, child: Child) -> bool:
        """Restart ``child`` if it is a node that may be; False to give up on it."""
        if child.name not in NODES:
            return False
        quick = time.monotonic() - self._started[child.name] < CRASH_LOOP_S
        self._quick_deaths[child.name] = self._quick_deaths.get(child.name, 0) + 1 if quick \
            else 0
        if self._quick_deaths[child.name] >= CRASH_LOOP:
            self.screen.log(f'{PROG}: {child.name} {child.describe_exit()} {CRASH_LOOP} times '
                            f'within {CRASH_LOOP_S:g} s of starting; not restarting it')
            return False
        how = child.describe_exit()
        child.finish()
        self.restarts.setdefault(child.name, []).append(how)
        self.screen.log(f'{PROG}: {child.name} {how}; restarting it '
                        f'(restart {len(self.restarts[child.name])})')
        self.children[self.children.index(child)] = Child(child.name, self.arguments,
                                                          self.screen, self.profiles)
        self._started[child.name] = time.monotonic()
        return True

    def summary(self) -> list[str]:
        """Return the restarts, for the final report."""
        if not self.restarts:
            return ['respawn: no node needed restarting.']
        return [f'respawn: {name} restarted {len(hows)} time{"s" if len(hows) > 1 else ""} '
                f'({"; ".join(hows)})' for name, hows in self.restarts.items()]


def stop_in_order(children: list[Child], order: Sequence[str]) -> None:
    """Stop the children named in ``order`` one after the other, then all the rest together.

    With a recorder the order is the data's: the source first, so that each process, as it
    stops, has had everything it is to pass on, and the recorder last (see the module's
    docstring).
    """
    for name in order:
        stop_children([child for child in children if child.name == name])
    stop_children([child for child in children if child.name not in order])


def stop_children(children: list[Child]) -> None:
    """SIGINT every child, then SIGTERM and SIGKILL those still running after the graces."""
    for grace, number in ((STOP_GRACE_S, signal.SIGINT), (TERMINATE_GRACE_S, signal.SIGTERM),
                          (None, signal.SIGKILL)):
        running = [child for child in children if child.process.poll() is None]
        if not running:
            break
        for child in running:
            child.stopping = True
            child.signal(number)
        deadline = time.monotonic() + (grace or TERMINATE_GRACE_S)
        for child in running:
            try:
                child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                pass
    for child in children:
        child.finish()


class NodeThread:
    """A node spun on its own executor in a thread of its own (``--single-process``)."""

    def __init__(self, node: Node):
        self.node = node
        self.name = node.get_name()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._spin, name=self.name, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        executor = new_executor()
        executor.add_node(self.node)
        while not self._stop.is_set():
            executor.spin_once(timeout_sec=0.05)
        finish_node(self.node)
        executor.remove_node(self.node)

    def stop(self) -> None:
        """Stop spinning, once the node has finished what it was given; wait for it."""
        self._stop.set()
        self._thread.join(timeout=STOP_GRACE_S)


def _report(table: TrayTable, machine: SweepModel, elapsed: float,
            problems: list[str]) -> list[str]:
    frequency = table.crank_frequency()
    lines = ['', f'bringup: ran {elapsed:.1f} s; ' + (
        '; '.join(problems) if problems else 'all nodes stopped cleanly.')]
    if not table.statuses:
        lines.append('no tray diagnostics were received.')
        return lines
    linkage = machine.drive.linkage
    model = cycle_figures(linkage, frequency, deck_angles=machine.deck_angles) \
        if frequency > 0.0 else None
    lines.append(f'{"":14s}{"measured by the monitor":^32s}  '
                 + (f'{f"model at {frequency:.2f} Hz":^30s}' if model else ''))
    lines.append(f'{"tray":14s}{"peak x [g]":>11s}{"peak z [g]":>11s}{"throw":>8s}  '
                 + (f'{"peak x [g]":>11s}{"peak z [g]":>11s}{"throw":>8s}' if model else '')
                 + '  level')
    for tray in TRAYS:
        status = table.statuses.get(tray, {'level': -1})
        measured = ''.join(_shown(table.value(tray, key), width, 3) for key, width in (
            ('peak_horizontal_g', 11), ('peak_vertical_g', 11), ('throw_number', 8)))
        expected = ''
        if model:
            figures = model[tray]
            expected = (f'{figures.peak_acceleration_g[0]:11.3f}'
                        f'{figures.peak_acceleration_g[1]:11.3f}{figures.throw_number:8.3f}')
        lines.append(f'{tray:14s}{measured}  {expected}  '
                     f'{LEVEL_NAMES.get(status["level"], "none")}')
    lines.append('')
    conveying = machine.conveying(frequency) if model else {}
    lines.append(f'{"conveying":14s}monitor: regime, vibration angle, ideal-adhesion speed; '
                 + (f'model: point mass at friction {machine.friction:g}' if model else ''))
    for tray in TRAYS:
        values = table.statuses.get(tray, {}).get('values', {})
        predicted = conveying[tray][0] if tray in conveying else None
        lines.append(f'{tray:14s}{values.get("regime", "-")}, '
                     f'{_shown(table.value(tray, "vibration_angle_deg"), 0, 1)} deg, '
                     f'{_shown(table.value(tray, "ideal_conveying_speed_mps"), 0, 3)} m/s'
                     + (f'; model: {predicted.regime}, {predicted.particle_speed:.3f} m/s'
                        if predicted else ''))
    if 'drive' in table.statuses and model:
        cycle = drive_cycle(machine.drive, frequency)
        lines.append(f'{"drive":14s}peak torque '
                     f'{_shown(table.value("drive", "peak_crank_torque_nm"), 0, 3)}'
                     f' N m (model {cycle.peak_torque:.3f}), peak power '
                     f'{_shown(table.value("drive", "peak_drive_power_w"), 0, 1)} W (model '
                     f'{cycle.peak_power:.1f})')
        examples = machine.drive.masses.tray_masses == tuple(EXAMPLE_TRAY_MASSES[t] for t in TRAYS)
        lines.append(f'{"":14s}' + ('with the example tray masses (the paper gives none; set '
                                    'trays.<tray>.mass)' if examples else
                                    'with the tray masses of the parameters file'))
    return lines


class CrankRelease:
    """Holds the crank until the recorder hears every topic, then releases it (``--record``).

    The crank driver starts with ``hold: true`` (a parameters file of its own, given last so
    that it wins over the user's); once the recorder prints :data:`record.READY_LINE`, ``hold``
    is set false through the driver's parameter service, or directly on the node in one
    process. A recorder that is not ready within :data:`RECORD_READY_TIMEOUT_S` is said so
    loudly and the crank released all the same: what the bag then lacks, the recorder counts.
    """

    def __init__(self, viewer: Node, screen: LiveBlock, folder: Path):
        self.screen = screen
        self.hold_file = folder / 'hold.yaml'
        self.hold_file.write_text('crank_driver:\n  ros__parameters:\n    hold: true\n')
        self._client = AsyncParameterClient(viewer, 'crank_driver')
        self._future = None
        self._asked = 0.0
        self.released_at: float | None = None

    def poll(self, recorder_ready: bool, waited: float, node: Node | None = None) -> bool:
        """Release the crank when it is time; return whether it runs."""
        if self.released_at is not None:
            return True
        if not recorder_ready and waited < RECORD_READY_TIMEOUT_S:
            return False
        if not recorder_ready and self._future is None and node is None:
            self.screen.log(f'{PROG}: the recorder has not heard every topic after '
                            f'{RECORD_READY_TIMEOUT_S:g} s; starting the crank all the same '
                            '(record will say what the bag lacks)')
        release = [Parameter('hold', Parameter.Type.BOOL, False)]
        if node is not None:
            node.set_parameters(release)
            self.released_at = time.monotonic()
            return True
        if self._future is not None and self._future.done():
            result = self._future.result()
            if result is not None and all(r.successful for r in result.results):
                self.released_at = time.monotonic()
                return True
            self._future = None
        now = time.monotonic()
        if self._future is None and now - self._asked > 1.0 and \
                self._client.services_are_ready():
            self._future = self._client.set_parameters(release)
            self._asked = now
        return False


def _main(argv: Sequence[str] | None) -> int:
    args = _parser().parse_args(argv)
    if args.respawn and args.single_process:
        _parser().error('--respawn restarts node processes: it does not go with '
                        '--single-process')
    # check the parameters here, so a bad file is one clear message before anything starts
    machine = sweep_model(args.params_file)
    params_files = [str(default_params_file())] + ([args.params_file] if args.params_file
                                                   else [])
    ros_args = ['--ros-args'] + [item for path in params_files
                                 for item in ('--params-file', path)]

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
    recorder = release = None
    try:
        # read when rclpy starts: this process's participant (the table's) announces itself as
        # the children's do
        own_environment = profiles.environment(list(NODES) if args.single_process else [])
        os.environ.update(own_environment)
        rclpy.init(args=None if not args.single_process else ros_args + (
            ['--params-file', str(folder / 'hold.yaml')] if args.record else []),
            signal_handler_options=SignalHandlerOptions.NO)
        viewer = Node('bringup')
        viewer.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, table.update, STATUS)
        if args.record:
            release = CrankRelease(viewer, screen, folder)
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
            children = [Child(name, ros_args + (held if name == 'crank_driver' else []), screen,
                              profiles) for name in NODES]
            # a respawned driver is not held: the recording runs already
            respawner = Respawner(children, ros_args, screen, profiles)
        if args.record:
            recorder = Child('record', ['-o', args.record], screen, profiles,
                             module='shaker_twin.cli.record', ready_line=READY_LINE,
                             problem_prefixes=('record: lost:', 'record: not recorded:',
                                               'record: never seen:',
                                               'record: unmatched at the ends:'))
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
            running = release is None or release.poll(
                recorder.ready.is_set(), now - started,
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
    for line in _report(table, machine, elapsed, problems):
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
