# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Supervising the twin's processes: start, relay, respawn, stop in order, release the crank.

What :class:`~shaker_twin.startup.twin.Twin` and ``bringup`` run nodes and recorders with:
:class:`Child` (one process, its output relayed, dying with its parent), :class:`Respawner`,
:func:`stop_in_order` and :func:`stop_children`, :class:`NodeThread` (a node in this process),
:class:`FastDdsProfiles` and :class:`CrankRelease`.
"""

import collections
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from typing import Callable, Sequence

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.task import Future

from shaker_twin.nodes.qos import fast_dds_profiles, profiles_environment, PROFILES_FOLDER_PREFIX
from shaker_twin.nodes.spin import finish_node, new_executor

#: The nodes of the twin, in the order the data flows through them.
NODES = ('crank_driver', 'kinematics', 'monitor')
#: Every node the package has, in the data's order (a source first): the twin's, the
#: simulated ``rig``, which stands in for the crank driver, the ``material`` on the decks, and
#: the viewers' ``foxglove_server``, which only reads.
ALL_NODES = ('rig', *NODES, 'material', 'foxglove_server')
#: The nodes that drive the crank, which ``hold`` keeps at rest (bringup --record).
CRANK_SOURCES = ('crank_driver', 'rig')
#: How many of its last output lines a child keeps (:attr:`Child.last_lines`).
LAST_LINES = 5
#: How long the nodes get to stop after SIGINT, and then after SIGTERM [s].
STOP_GRACE_S, TERMINATE_GRACE_S = 10.0, 2.0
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
#: still importing (just respawned, say) would otherwise end in a traceback and an exit code that
#: is not the stop it was asked for: a KeyboardInterrupt raised inside a C extension's import is
#: turned into an ImportError (numpy's "could not import module datetime" was seen), so
#: whatever the interrupted start raises ends in the quiet exit of a stopped node. Before even
#: this runs, the interpreter imports ``site`` (a venv's .pth files, an editable install's
#: finder): a SIGINT then was a "Fatal Python error: init_import_site" and exit code 1, seen in
#: CI. So a child starts with SIGINT blocked (:func:`_start_with_sigint_blocked`), and the
#: launcher unblocks it once its handler is in place: a stop sent during the start waits,
#: pending, and then ends the child as above.
_CHILD_LAUNCHER = ('import signal, sys\n'
                   'interrupted = []\n'
                   'def on_interrupt(number, frame):\n'
                   '    interrupted.append(number)\n'
                   '    raise KeyboardInterrupt\n'
                   'signal.signal(signal.SIGINT, on_interrupt)\n'
                   'try:\n'
                   '    if hasattr(signal, "pthread_sigmask"):\n'
                   '        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})\n'
                   '    import ctypes, os, runpy\n'
                   '    try:\n'
                   '        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGTERM)\n'
                   '    except (OSError, AttributeError):\n'
                   '        pass\n'
                   f'    if str(os.getppid()) != os.environ.pop("{PARENT_VARIABLE}", ""):\n'
                   '        sys.exit(1)  # the parent is gone already\n'
                   '    module = sys.argv.pop(1)\n'
                   '    runpy.run_module(module, run_name="__main__", alter_sys=True)\n'
                   'except BaseException as error:\n'
                   '    if interrupted or isinstance(error, KeyboardInterrupt):\n'
                   f'        sys.exit({EXIT_INTERRUPTED})\n'
                   '    raise\n')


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
            self.folder = Path(tempfile.mkdtemp(prefix=PROFILES_FOLDER_PREFIX))
        path = self.folder / f'{"+".join(roles) or "bringup"}.xml'
        if not path.exists():
            path.write_text(fast_dds_profiles(roles, self.preallocate))
        return profiles_environment(roles, str(path), self.preallocate)

    def close(self) -> None:
        """Remove the files."""
        if self.folder is not None:
            shutil.rmtree(self.folder, ignore_errors=True)


def _start_with_sigint_blocked(argv: list[str], **options) -> subprocess.Popen:
    """Start ``argv`` as Popen does, with SIGINT blocked in it (see :data:`_CHILD_LAUNCHER`).

    A new process inherits the signal mask of the thread that starts it, through exec; the
    mask is blocked in this thread only for the start.
    """
    if not hasattr(signal, 'pthread_sigmask'):
        return subprocess.Popen(argv, **options)
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        return subprocess.Popen(argv, **options)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


class Child:
    """One process (a node, or the recorder), its output relayed line by line with a prefix."""

    def __init__(self, name: str, arguments: list[str], log: Callable[[str], None],
                 profiles: FastDdsProfiles, module: str | None = None,
                 ready_line: str | None = None, problem_prefixes: tuple[str, ...] = (),
                 hosted: Sequence[str] = ()):
        self.name = name
        #: The nodes that run in this node's process beside it (``nodes.composed``).
        self.hosted = tuple(hosted)
        #: Set once the child prints ``ready_line``.
        self.ready = threading.Event()
        self._ready_line = ready_line
        self._problem_prefixes = problem_prefixes
        #: The lines it printed that start with one of ``problem_prefixes``.
        self.problems: list[str] = []
        #: Its last lines of output, to say why it ended where nobody watched its output.
        self.last_lines: collections.deque[str] = collections.deque(maxlen=LAST_LINES)
        env = dict(os.environ, PYTHONUNBUFFERED='1',
                   **profiles.environment([name, *self.hosted]),
                   **{PARENT_VARIABLE: str(os.getpid())})
        if self.hosted:
            module, arguments = 'shaker_twin.nodes.composed', [name, *self.hosted, *arguments]
        self.process = _start_with_sigint_blocked(
            [sys.executable, '-c', _CHILD_LAUNCHER, module or f'shaker_twin.nodes.{name}',
             *arguments],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            text=True, bufsize=1, env=env, start_new_session=True)
        self.stopping = False
        self._relay = threading.Thread(target=self._relay_output, args=(log,), daemon=True)
        self._relay.start()

    def _relay_output(self, log: Callable[[str], None]) -> None:
        assert self.process.stdout is not None   # started with stdout=PIPE
        for line in self.process.stdout:
            line = line.rstrip()
            log(f'[{self.name}] {line}')
            if line:
                self.last_lines.append(line)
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
        respawned, still starting) the same SIGINT ends it with code 130 from the launcher (it
        waits, blocked, through the interpreter's own start): stopped as asked, not a fault. A
        death by SIGINT is taken as one too (a child started another way).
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
    """Restarts the nodes that die, unless one keeps dying.

    A node that dies again within :data:`CRASH_LOOP_S` of being started, :data:`CRASH_LOOP`
    times in a row, is given up on (it cannot start: restarting it would only hide that).
    """

    def __init__(self, arguments: Callable[[str], list[str]], log: Callable[[str], None],
                 profiles: FastDdsProfiles):
        #: ``arguments(name)``: the ROS arguments a restarted node ``name`` gets
        self.arguments, self.log = arguments, log
        self.profiles = profiles
        self.restarts: dict[str, list[str]] = {}
        self._started: dict[str, float] = {}
        self._quick_deaths: dict[str, int] = {}

    def started(self, child: Child) -> None:
        """Note the time of ``child``'s start: a death soon after counts towards giving up."""
        self._started[child.name] = time.monotonic()

    def restart(self, child: Child) -> Child | None:
        """Return ``child`` restarted if it is a node that may be; None to give up on it."""
        if child.name not in NODES:
            return None
        quick = time.monotonic() - self._started.get(child.name, 0.0) < CRASH_LOOP_S
        self._quick_deaths[child.name] = self._quick_deaths.get(child.name, 0) + 1 if quick \
            else 0
        if self._quick_deaths[child.name] >= CRASH_LOOP:
            self.log(f'bringup: {child.name} {child.describe_exit()} {CRASH_LOOP} times '
                     f'within {CRASH_LOOP_S:g} s of starting; not restarting it')
            return None
        how = child.describe_exit()
        child.finish()
        self.restarts.setdefault(child.name, []).append(how)
        self.log(f'bringup: {child.name} {how}; restarting it '
                 f'(restart {len(self.restarts[child.name])})')
        restarted = Child(child.name, self.arguments(child.name), self.log, self.profiles,
                          hosted=child.hosted)
        self.started(restarted)
        return restarted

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
        executor = new_executor(self.node.context)
        executor.add_node(self.node)
        while not self._stop.is_set():
            executor.spin_once(timeout_sec=0.05)
        finish_node(self.node)
        executor.remove_node(self.node)

    def stop(self) -> None:
        """Stop spinning, once the node has finished what it was given; wait for it."""
        self._stop.set()
        self._thread.join(timeout=STOP_GRACE_S)


def write_hold_file(folder: Path) -> Path:
    """Write the parameters file that starts the crank's source held; return its path."""
    path = folder / 'hold.yaml'
    # any namespace: bringup --ros-args -r __ns:=/line2 moves the driver there
    path.write_text(''.join(f'/**/{source}:\n  ros__parameters:\n    hold: true\n'
                            for source in CRANK_SOURCES))
    return path


class CrankRelease:
    """Holds the crank until the recorder hears every topic, then releases it (``--record``).

    The crank's source (``crank_driver``, or the simulated ``rig``) starts with ``hold: true``
    (a parameters file of its own, given last so that it wins over the user's); once the
    recorder prints :data:`record.READY_LINE`, ``hold`` is set false through the source's
    parameter service, or directly on the node in one process. A recorder that is not ready
    within :data:`RECORD_READY_TIMEOUT_S` is said so loudly and the crank released all the
    same: what the bag then lacks, the recorder counts.
    """

    def __init__(self, viewer: Node, log: Callable[[str], None], hold_file: Path,
                 source: str = 'crank_driver'):
        self.log = log
        self.hold_file = hold_file
        self._client = AsyncParameterClient(viewer, source)
        self._future: Future | None = None
        self._asked = 0.0
        self.released_at: float | None = None

    def poll(self, recorder_ready: bool, waited: float, node: Node | None = None) -> bool:
        """Release the crank when it is time; return whether it runs."""
        if self.released_at is not None:
            return True
        if not recorder_ready and waited < RECORD_READY_TIMEOUT_S:
            return False
        if not recorder_ready and self._future is None and node is None:
            self.log(f'bringup: the recorder and kinematics are not all connected after '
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
